"""A state estimator for the angle-only sensor: an extended Kalman filter on the plant's 10 ms map.

The state is x = (θ, θ̇). Each step the filter predicts with the nominal plant's exact step under
the torque the controller commanded (`Plant.advance`, the analytic model the DP and SU also use),
its Jacobian A by central differences, and corrects with the measured angle:

    x⁻ = f(x, τ),  P⁻ = A P Aᵀ + Q,   K = P⁻ Hᵀ / (H P⁻ Hᵀ + σθ²),  x = x⁻ + K (θ_meas − θ⁻),

with H = [1, 0] and Q the process noise of an unmodelled torque of `sigma_torque` N m held over the
step (white from step to step), which is what covers the plant's mismatch with the nominal model.
`Estimated` puts it in front of any controller: the controller then sees (θ̂, θ̂̇).
"""

from __future__ import annotations

import numpy as np

from analytic import Plant
from mjcyl.timing import ANALYTIC_SUBSTEPS, CONTROL_DT

SIGMA_TORQUE = 2e-4  # N m: the unmodelled torque per step the filter allows for (a fifth of τ_max)


class KalmanEstimator:
    """(θ̂, θ̂̇) from angle measurements with noise `sigma_theta` [rad] and the commanded torques."""

    def __init__(self, plant: Plant, sigma_theta: float, sigma_torque: float = SIGMA_TORQUE, dt: float = CONTROL_DT):
        if not sigma_theta > 0:
            raise ValueError(
                f"sigma_theta must be > 0 rad (the filter weighs the measurement by it), got {sigma_theta}"
            )
        self.plant = plant.replace(actuation="torque", magnet_angle=0.0, actuator_lag=0.0)  # the torque is the input
        self.r, self.dt = sigma_theta**2, dt
        inertia = float(plant.cylinder.inertia(0.0))
        g = np.array([0.5 * dt * dt, dt]) / inertia  # a held torque's effect on (θ, θ̇) over the step
        self.q = np.outer(g, g) * sigma_torque**2
        self.x: np.ndarray | None = None
        self.p = np.zeros((2, 2))

    def reset(self) -> None:
        self.x = None

    def update(self, theta: float) -> tuple[float, float]:
        """Correct with a measured angle; the first one starts the filter at rest there."""
        if self.x is None:
            self.x = np.array([theta, 0.0])
            self.p = np.diag([self.r, 1.0])  # at rest, give or take 1 rad/s
        else:
            s = self.p[0, 0] + self.r
            k = self.p[:, 0] / s
            self.x = self.x + k * (theta - self.x[0])
            self.p = self.p - np.outer(k, self.p[0])
        return float(self.x[0]), float(self.x[1])

    def predict(self, tau: float) -> None:
        """Step the estimate through the plant's map under the torque commanded for this step."""
        f = self._step
        x = self.x
        eps = np.array([1e-6, 1e-5])
        a = np.empty((2, 2))
        for i in range(2):
            d = np.zeros(2)
            d[i] = eps[i]
            a[:, i] = (f(x + d, tau) - f(x - d, tau)) / (2 * eps[i])
        self.x = f(x, tau)
        self.p = a @ self.p @ a.T + self.q

    def _step(self, x: np.ndarray, tau: float) -> np.ndarray:
        theta, omega, _, _ = self.plant.advance(float(x[0]), float(x[1]), 0.0, (float(tau),), None, self.dt,
                                                ANALYTIC_SUBSTEPS)  # fmt: skip
        return np.array([theta, omega])


class Estimated:
    """A controller fed by the estimator: it takes the sensor's (θ, θ̇ or None) and acts on (θ̂, θ̂̇)
    where θ̇ is not measured. `torque_of(action)` is the torque the action commands [N m]."""

    estimates = True  # the rollout may hand it no θ̇

    def __init__(self, controller, estimator: KalmanEstimator, torque_of) -> None:
        self.controller, self.estimator, self.torque_of = controller, estimator, torque_of
        self.action_type = controller.action_type

    def reset(self) -> None:
        self.controller.reset()
        self.estimator.reset()

    def __call__(self, theta: float, omega: float | None):
        theta_hat, omega_hat = self.estimator.update(theta)
        action = self.controller(theta_hat, omega_hat if omega is None else omega)
        self.estimator.predict(self.torque_of(action, theta_hat))
        return action


def torque_of(plant: Plant, action_type: str):
    """The torque [N m] an action of the env asks for at the (estimated) angle θ."""
    if action_type == "discrete":
        return lambda action, theta: (int(action) - 1) * plant.tau_max
    if plant.actuation == "field":
        return lambda psi, theta: plant.tau_max * np.sin(psi - theta - plant.magnet_angle)
    return lambda tau, theta: float(np.clip(tau, -plant.tau_max, plant.tau_max))
