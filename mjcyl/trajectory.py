"""An episode's states at the control rate, as rollouts record them and renders and plots read them."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mjcyl.metrics import episode_metrics
from mjcyl.timing import CONTROL_DT


@dataclass
class Trajectory:
    """States at the control rate, n = 0 … N; tau[n] is the torque held over step n (N values);
    x, z the center [m]."""

    t: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    tau: np.ndarray
    x: np.ndarray
    z: np.ndarray
    theta_ref: float
    theta0: float
    tau_max: float  # N m: the episode's torque limit (torque_variation is in its units)
    diverged: bool = False
    info: list[dict] = field(default_factory=list, repr=False)
    broke: str | None = None  # how the contact broke where it ended the episode: "slipping" | "airborne"
    episode_steps: int | None = None  # the steps of a whole episode: fewer were cut short
    failed: str | None = None  # why the controller failed, where that ended the episode (mjcyl.control.guard)
    act_seconds: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)  # s: the controller's, per step

    def metrics(self) -> dict:
        """The paper's metrics; an episode cut short (the contact broke, it diverged, or the controller
        failed) is charged (mjcyl.metrics) and never counts as settled."""
        metrics = episode_metrics(
            self.theta, self.tau, self.theta_ref, self.theta0, CONTROL_DT, self.tau_max, self.episode_steps
        )
        if self.broke or self.diverged or self.failed:
            metrics["settling_time"] = None
        return metrics

    def manoeuvre_end(self) -> float:
        """The span worth showing [s]: twice the settling time, at least 3 s (all of it if it
        never settles) — the manoeuvre and a hold, not 20 s of holding."""
        settle = self.metrics()["settling_time"]
        end = self.t[-1] if settle is None else max(3.0, 2.0 * settle)
        return float(min(end, self.t[-1]))

    def replay_span(self) -> float:
        """The span a slow-motion replay shows [s]: until it settles and a quarter second more
        (the first 3 s if it never settles)."""
        settle = self.metrics()["settling_time"]
        return float(min(3.0 if settle is None else settle + 0.25, self.t[-1]))
