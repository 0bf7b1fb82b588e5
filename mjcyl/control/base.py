"""What every controller is, built-in or a user's: one abstract class, told what the sensor gives.

A controller is made by a factory from a `Design`: what its designer knows (the task's start and
target, the nominal plant, not the true one, the control period and the action type the env takes).
Each episode it is `reset()`, then asked `act(reading)` once per control step, with a `Reading`:
the measured angle, the measured speed (None where the sensor gives the angle alone), the time and
the target. It returns a torque [N m] ("continuous"; with a field actuator, the field's angle [rad])
or one of the env's three actions 0/1/2 (−τ_max, 0, +τ_max; "discrete"). docs/controllers.md has
a whole example; `mjcyl evaluate --controller FILE.py:factory` plays one.
"""

from __future__ import annotations

import abc
import dataclasses
from dataclasses import dataclass

from analytic import Plant
from mjcyl.tasks import TASKS, Task
from mjcyl.timing import CONTROL_DT

ACTION_TYPES = ("continuous", "discrete")


@dataclass(frozen=True, slots=True)
class Reading:
    """What a controller is told at a control step."""

    theta: float  # rad: the measured angle (noisy and late where the sensor is)
    omega: float | None  # rad/s: the measured speed; None where the sensor gives the angle alone
    t: float  # s: the time of this step since the episode's start
    theta_ref: float  # rad: the target angle


@dataclass(frozen=True)
class Design:
    """What a controller's designer knows, and all a factory is given: the task (its start and target
    angles, rad), the nominal plant (the true one may differ), the control period [s] and the action
    type the env takes."""

    task: Task
    plant: Plant
    action_type: str = "continuous"
    dt: float = CONTROL_DT

    def __post_init__(self) -> None:
        if self.action_type not in ACTION_TYPES:
            raise ValueError(f"action_type must be one of {ACTION_TYPES}, got {self.action_type!r}")

    @property
    def tau_max(self) -> float:
        """N m: the nominal torque limit."""
        return self.plant.tau_max

    @classmethod
    def of(cls, env) -> Design:
        """The design of an EllipticCylinderEnv (wrapped or not): its task, plant and action type."""
        env = env.unwrapped
        task = TASKS[env.task]._replace(theta0=env.theta0, theta_ref=env.theta_ref, omega0=env.omega0)
        return cls(task, env.plant, env.action_type)


class Controller(abc.ABC):
    """The one controller protocol. `action_type` says what `act` returns: "continuous" → a torque
    [N m] (a field's angle with a field actuator), "discrete" → 0/1/2 (−τ_max, 0, +τ_max)."""

    action_type: str = "continuous"
    # act() reads Reading.omega: with an angle-only sensor such a controller is handed a Kalman filter's
    # estimate (mjcyl.evaluate, mjcyl robustness); False: it takes the angle as the sensor gives it
    reads_rate: bool = True

    def reset(self) -> None:  # noqa: B027 (not abstract: a controller without state need not write it)
        """At the start of each episode (the default keeps no state)."""

    @abc.abstractmethod
    def act(self, reading: Reading) -> float | int:
        """The action for this step."""


def full_state(r: Reading, who: str) -> tuple[float, float]:
    """(θ, θ̇) of the reading, for a controller that needs both: a ValueError naming `who` where the
    sensor gave the angle alone."""
    if r.omega is None:
        raise ValueError(f"{who} needs the angular speed: give it an estimator (mjcyl.control.estimator.Estimated)")
    return r.theta, r.omega


def with_state(r: Reading, theta: float, omega: float | None) -> Reading:
    """The reading with another state: what a wrapper that estimates or predicts hands on."""
    return dataclasses.replace(r, theta=theta, omega=omega)


class Quantized(Controller):
    """A torque controller made discrete for the env's three actions, by error feedback.

    Each step emits the level in {−1, 0, +1}·τ_max nearest to the requested torque plus the
    quantization error carried from the previous steps (first-order sigma-delta), so the torque
    averaged over a few steps follows the continuous law instead of a dead band around zero.
    """

    action_type = "discrete"

    def __init__(self, controller: Controller, tau_max: float) -> None:
        if controller.action_type != "continuous" or getattr(controller, "field_angle", False):
            raise ValueError("only a continuous-torque controller can be quantized (SU: field_angle=False)")
        self.controller, self.tau_max = controller, tau_max
        self.reset()

    def reset(self) -> None:
        self.controller.reset()
        self._carry = 0.0

    def act(self, reading: Reading) -> int:
        wanted = self.controller.act(reading) / self.tau_max + self._carry
        level = max(-1, min(1, round(wanted)))
        self._carry = max(-1.0, min(1.0, wanted - level))
        return level + 1
