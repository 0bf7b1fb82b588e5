"""Run a controller in the env for one episode and score it with the paper's metrics."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mjcyl.control.base import Controller
from mjcyl.env import CONTROL_DT, EllipticCylinderEnv
from mjcyl.metrics import episode_metrics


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
    diverged: bool = False
    info: list[dict] = field(default_factory=list, repr=False)

    def metrics(self) -> dict:
        return episode_metrics(self.theta, self.tau, self.theta_ref, self.theta0, CONTROL_DT)

    def manoeuvre_end(self) -> float:
        """The span worth showing [s]: twice the settling time, at least 3 s (all of it if it
        never settles) — the manoeuvre and a hold, not 20 s of holding."""
        settle = self.metrics()["settling_time"]
        end = self.t[-1] if settle is None else max(3.0, 2.0 * settle)
        return float(min(end, self.t[-1]))


def rollout(env: EllipticCylinderEnv, controller: Controller, seed: int | None = 0) -> Trajectory:
    """One whole episode (env.episode_steps steps, or until it diverges) from the env's start state."""
    env = env.unwrapped
    if controller.action_type != env.action_type:
        raise ValueError(f"controller gives {controller.action_type} actions but the env takes {env.action_type} ones")
    _, info = env.reset(seed=seed)
    controller.reset()
    theta, omega, tau, infos = [info["theta"]], [info["omega"]], [], []
    x, z = [info["x"]], [info["z"]]
    truncated = False
    while not truncated:
        action = controller(theta[-1], omega[-1])
        if env.action_type == "continuous":
            action = np.array([action], dtype=np.float32)
        _, _, _, truncated, info = env.step(action)
        tau.append(info["tau"])
        infos.append(info)
        if info["diverged"]:
            break
        theta.append(info["theta"])
        omega.append(info["omega"])
        x.append(info["x"])
        z.append(info["z"])
    n = len(theta)
    return Trajectory(
        t=CONTROL_DT * np.arange(n),
        theta=np.array(theta),
        omega=np.array(omega),
        tau=np.array(tau[: n - 1]),
        x=np.array(x),
        z=np.array(z),
        theta_ref=env.theta_ref,
        theta0=env.theta0,
        diverged=bool(infos and infos[-1]["diverged"]),
        info=infos,
    )
