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
from analytic.cylinder import ArrayLike
from mjcyl.control.base import Controller, Reading, with_state
from mjcyl.timing import ANALYTIC_SUBSTEPS, CONTROL_DT

SIGMA_TORQUE = 2e-4  # N m: the unmodelled torque per step the filter allows for (a fifth of τ_max)


class KalmanEstimator:
    """(θ̂, θ̂̇) from angle measurements with noise `sigma_theta` [rad] and the commanded torques."""

    def __init__(self, plant: Plant, sigma_theta: float, sigma_torque: float = SIGMA_TORQUE, dt: float = CONTROL_DT):
        if not sigma_theta > 0:
            raise ValueError(
                f"sigma_theta must be > 0 rad (the filter weighs the measurement by it), got {sigma_theta}"
            )
        # the torque is the input
        self.plant = plant.replace(actuation="torque", magnet_angle=0.0, actuator_lag=0.0, tau_rate_max=0.0)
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
        if x is None:
            raise RuntimeError("predict() needs an estimate: call update() with the first measurement before it")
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


class Estimated(Controller):
    """A controller fed the state now, estimated from what the sensor gives: it takes the sensor's
    (θ, θ̇ or None), `latency` control steps old, and acts on (θ̂, θ̂̇) of this step.

    - θ̇ not measured (`AngleOnly`): the Kalman filter `estimator` estimates the state at the
      measurement's time (it advances only when the measured time does: the first reading is held).
    - latency k: the state at the measurement's time is carried to now through the plant's map
      under the k torques commanded since (the controller knows them), as a Smith predictor does.

    `torque_of(action, θ)` is the torque an action commands [N m]."""

    def __init__(
        self,
        controller: Controller,
        torque_of,
        plant: Plant,
        estimator: KalmanEstimator | None = None,
        latency: int = 0,
    ):
        if not (isinstance(latency, int) and latency >= 0):
            raise ValueError(f"latency must be an int >= 0 control steps, got {latency!r}")
        self.controller, self.torque_of, self.estimator, self.latency = controller, torque_of, estimator, latency
        # the torque is the input
        self.plant = plant.replace(actuation="torque", magnet_angle=0.0, actuator_lag=0.0, tau_rate_max=0.0)
        self.action_type = controller.action_type
        self.reset()

    def reset(self) -> None:
        self.controller.reset()
        if self.estimator is not None:
            self.estimator.reset()
        self.pending: list[float] = []  # the torques commanded since the measured state, oldest first
        self.steps = 0

    def act(self, reading: Reading):
        theta, omega = reading.theta, reading.omega
        state: tuple[ArrayLike, ArrayLike | None] = (theta, omega)
        if self.estimator is not None:
            if self.steps == 0 or self.steps >= self.latency:  # a new measurement time, not the held first reading
                self.estimator.update(theta)
            assert self.estimator.x is not None  # the first call after reset() (steps == 0) updated it
            theta_hat, omega_hat = self.estimator.x
            state = (float(theta_hat), float(omega_hat) if omega is None else omega)
        for tau in self.pending:  # carry the measured state to now
            angle, rate = state
            assert rate is not None  # θ̇ is measured or estimated: evaluate() gives an angle-only sensor an estimator
            theta_p, omega_p, _, _ = self.plant.advance(angle, rate, 0.0, (tau,), None, CONTROL_DT, ANALYTIC_SUBSTEPS)
            state = (theta_p, omega_p)
        angle, rate = state
        action = self.controller.act(with_state(reading, float(angle), None if rate is None else float(rate)))
        tau = self.torque_of(action, state[0])
        if len(self.pending) == self.latency:  # the oldest command moves the filter's state one step on
            if self.estimator is not None:
                self.estimator.predict(self.pending[0] if self.latency else tau)
            if self.latency:
                self.pending.pop(0)
        if self.latency:
            self.pending.append(tau)
        self.steps += 1
        return action


def for_sensor(
    controller: Controller, plant: Plant, action_type: str, angle_only: bool, sigma_theta: float, carry: int
) -> Controller:
    """`controller` fed as its sensor needs: the Kalman filter of `plant` gives an angle-only sensor's θ̇
    to a controller that reads it, and to the predictor, which needs it to carry a reading `carry` control
    steps to now (0: none). The controller itself where it needs neither."""
    estimator = None
    if angle_only and (controller.reads_rate or carry):
        estimator = KalmanEstimator(plant, sigma_theta if sigma_theta > 0 else 1e-4)
    if estimator is None and not carry:
        return controller
    return Estimated(controller, torque_of(plant, action_type), plant, estimator, carry)


def torque_of(plant: Plant, action_type: str):
    """The torque [N m] an action of the env asks for at the (estimated) angle θ."""
    if action_type == "discrete":
        return lambda action, theta: (int(action) - 1) * plant.tau_max
    if plant.actuation == "field":
        return lambda psi, theta: plant.tau_max * np.sin(psi - theta - plant.magnet_angle)
    return lambda tau, theta: float(np.clip(tau, -plant.tau_max, plant.tau_max))
