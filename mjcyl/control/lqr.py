"""LQR about an equilibrium, designed on the exact 10 ms zero-order-hold map of the analytic model.

The controller acts at 100 Hz with the torque held, so the plant it sees is the sampled map
(θ, ω) ↦ advance(θ, ω, τ), not the ODE; we linearize that map (the analytic model's own
integrator, by central differences) and solve the discrete algebraic Riccati equation.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from analytic import Plant


def linearize(plant: Plant, theta_ref: float, dt: float, substeps: int = 10) -> tuple[np.ndarray, np.ndarray, float]:
    """(A, B, τ_eq) of x[k+1] = A x[k] + B (τ − τ_eq) about (θ_ref, 0, τ_eq), with x = (θ − θ_ref, ω)
    and, with actuator lag, the actuator's torque at the start of the step: x = (θ − θ_ref, ω, q − τ_eq).
    The input is the commanded torque (with a field: the torque it gives at the start of the step).

    τ_eq = τ_p(θ_ref) is the torque that holds θ_ref at rest. Viscous damping enters A; rolling
    resistance, a dead zone at rest, has no linearization and is left out (its couple is bounded
    by μ_r m g: the LQR's integral-free hold then stops within the band where it sticks).
    """
    linear = plant.replace(rolling_resistance=0.0, actuation="torque", magnet_angle=0.0)
    tau_eq = float(plant.cylinder.potential_torque(theta_ref))
    lag = plant.actuator_lag > 0.0
    n = 3 if lag else 2
    scale = np.array([1e-6, 1e-6, 1e-6 * max(abs(tau_eq), 1e-3), 1e-6 * max(abs(tau_eq), 1e-3)])[
        [0, 1, 2, 3] if lag else [0, 1, 3]
    ]  # step per input: θ, ω, (q,) τ

    def step(z: np.ndarray) -> np.ndarray:
        state = (tau_eq + z[2],) if lag else None
        theta, omega, _, act = linear.advance(theta_ref + z[0], z[1], 0.0, (tau_eq + z[-1],), state, dt, substeps)
        return np.array([theta - theta_ref, omega] + ([act[0] - tau_eq] if lag else []))

    jac = np.empty((n, n + 1))
    for i in range(n + 1):
        dz = np.zeros(n + 1)
        dz[i] = scale[i]
        jac[:, i] = (step(dz) - step(-dz)) / (2 * scale[i])
    return jac[:, :n], jac[:, n:], tau_eq


def lqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Discrete-time LQR: the gain K (u = −K x) and the cost-to-go matrix S (cost xᵀ S x)."""
    S = scipy.linalg.solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)
    return K, S
