"""LQR about an equilibrium, designed on the exact 10 ms zero-order-hold map of the analytic model.

The controller acts at 100 Hz with the torque held, so the plant it sees is the sampled map
(θ, ω) ↦ advance(θ, ω, τ), not the ODE; we linearize that map (the analytic model's own
integrator, by central differences) and solve the discrete algebraic Riccati equation.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from analytic import EllipticCylinder


def linearize(
    cylinder: EllipticCylinder, theta_ref: float, dt: float, substeps: int = 10
) -> tuple[np.ndarray, np.ndarray, float]:
    """(A, B, τ_eq) of x[k+1] = A x[k] + B (τ − τ_eq), x = (θ − θ_ref, ω), about (θ_ref, 0, τ_eq).

    τ_eq = τ_p(θ_ref) is the torque that holds θ_ref at rest.
    """
    tau_eq = float(cylinder.potential_torque(theta_ref))
    scale = np.array([1e-6, 1e-6, 1e-6 * max(abs(tau_eq), 1e-3)])  # step per input: θ, ω, τ

    def step(z: np.ndarray) -> np.ndarray:
        theta, omega, _ = cylinder.advance(theta_ref + z[0], z[1], 0.0, tau_eq + z[2], dt, substeps)
        return np.array([theta - theta_ref, omega])

    jac = np.empty((2, 3))
    for i in range(3):
        dz = np.zeros(3)
        dz[i] = scale[i]
        jac[:, i] = (step(dz) - step(-dz)) / (2 * scale[i])
    return jac[:, :2], jac[:, 2:], tau_eq


def lqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Discrete-time LQR: the gain K (u = −K x) and the cost-to-go matrix S (cost xᵀ S x)."""
    S = scipy.linalg.solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)
    return K, S
