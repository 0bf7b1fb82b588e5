"""Run a controller in the env for one episode and score it with the paper's metrics."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from mjcyl.control.base import Controller, Reading
from mjcyl.control.guard import STEP_BUDGET, ControllerFailure, checked_action, timed_calls
from mjcyl.env import EllipticCylinderEnv
from mjcyl.timing import CONTROL_DT
from mjcyl.trajectory import Trajectory
from mjcyl.wrappers import measured

__all__ = ["Trajectory", "rollout"]


def rollout(
    env: gym.Env,
    controller: Controller,
    seed: int | None = 0,
    budget: float = STEP_BUDGET,
    tau_limit: float | None = None,
) -> Trajectory:
    """One whole episode (env.episode_steps steps, or until it diverges, its contact breaks or the
    controller fails) from the env's start state.
    The controller acts on what the sensor measured (`mjcyl.wrappers`: noise, latency; the true
    state where the env has no sensor wrapper); the trajectory is the true one. A controller that
    raises, returns an action that is no action of the env's or takes over `budget` seconds for a step
    (mjcyl.control.guard) ends the episode there, with the reason in the trajectory's `failed`.
    `tau_limit` [N m] is the torque the controller may ask for: its design's τ_max (default the env's). A
    controller designed for another cylinder than the env's is held to its own limit, and the env
    saturates what it asks at the true one."""
    base = env.unwrapped
    if not isinstance(base, EllipticCylinderEnv):
        raise TypeError(f"rollout plays an EllipticCylinderEnv (wrapped or not), got {type(base).__name__}")
    if controller.action_type != base.action_type:
        raise ValueError(f"controller gives {controller.action_type} actions but the env takes {base.action_type} ones")
    _, info = env.reset(seed=seed)
    theta, omega = [info["theta"]], [info["omega"]]
    tau: list[float] = []
    infos: list[dict] = []
    seconds: list[float] = []
    x, z = [info["x"]], [info["z"]]
    torque = base.plant.actuation == "torque"
    limit = base.tau_max if tau_limit is None else tau_limit
    failed = None
    with timed_calls(budget) as call:
        try:
            call(controller.reset)
        except ControllerFailure as failure:
            failed = f"at its reset: {failure}"
        ended = failed is not None
        while not ended:
            theta_read, omega_read = measured(info)
            speed = None if omega_read is None else float(omega_read)
            now = Reading(float(theta_read), speed, CONTROL_DT * len(tau), base.theta_ref)
            try:
                chosen, spent = call(controller.act, now)
                action: float | int | np.ndarray = checked_action(chosen, base.action_type, limit, torque)
            except ControllerFailure as failure:
                failed = f"at step {len(tau)} (t = {now.t:.2f} s): {failure}"
                break
            seconds.append(spent)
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
        failed=failed,
        act_seconds=np.array(seconds),
    )
