"""The Linden model of an elliptical cylinder rolling without slip on a plane (numpy only).

Conventions: θ = 0 rests on the semi-minor axis (center at height b, stable), θ = π/2 stands on the
semi-major axis (height a, unstable), positive torque increases θ, and the center moves by
dx/dθ = +h(θ) (positive θ rolls towards +x).
"""

from analytic.cylinder import EllipticCylinder
from analytic.plant import ACTUATIONS, CONTACTS, Plant

__all__ = ["ACTUATIONS", "CONTACTS", "EllipticCylinder", "Plant"]
