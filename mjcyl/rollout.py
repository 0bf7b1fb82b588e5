"""Run a controller in the env for one episode and score it with the paper's metrics."""

from __future__ import annotations

from typing import cast

import gymnasium as gym
import numpy as np

from mjcyl.control.base import Controller
from mjcyl.env import EllipticCylinderEnv
from mjcyl.timing import CONTROL_DT
from mjcyl.trajectory import Trajectory
from mjcyl.wrappers import measured

__all__ = ["Trajectory", "rollout"]


def rollout(env: gym.Env, controller: Controller, seed: int | None = 0) -> Trajectory:
    """One whole episode (env.episode_steps steps, or until it diverges or its contact breaks) from the
    env's start state.
    The controller acts on what the sensor measured (`mjcyl.wrappers`: noise, latency; the true
    state where the env has no sensor wrapper); the trajectory is the true one."""
    base = env.unwrapped
    if not isinstance(base, EllipticCylinderEnv):
        raise TypeError(f"rollout plays an EllipticCylinderEnv (wrapped or not), got {type(base).__name__}")
    if controller.action_type != base.action_type:
        raise ValueError(f"controller gives {controller.action_type} actions but the env takes {base.action_type} ones")
    _, info = env.reset(seed=seed)
    controller.reset()
    theta, omega, tau, infos = [info["theta"]], [info["omega"]], [], []
    x, z = [info["x"]], [info["z"]]
    ended = False
    while not ended:
        theta_read, omega_read = measured(info)
        if omega_read is None and not getattr(controller, "estimates", False):
            raise ValueError(
                "the sensor gives no angular speed (AngleOnly): the controllers need an estimator of it "
                "(mjcyl.control.estimator.Estimated)"
            )
        # None only for a controller that estimates the speed (checked above)
        action: float | int | np.ndarray = controller(theta_read, cast(float, omega_read))
        if base.action_type == "continuous":  # the controller's SI torque (or field angle) in the env's units
            action = np.array([action / base.action_scale], dtype=np.float32)
        _, _, terminated, truncated, info = env.step(action)
        ended = terminated or truncated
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
        theta_ref=base.theta_ref,
        theta0=base.theta0,
        tau_max=base.tau_max,
        diverged=bool(infos and infos[-1]["diverged"]),
        info=infos,
        broke=base.broken,
        episode_steps=base.episode_steps,
    )
