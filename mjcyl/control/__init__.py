"""Controllers for the env: SU (swing-up + LQR), DP (the grid optimum) and a trained DQN."""

from __future__ import annotations

from pathlib import Path

from mjcyl.control.base import Controller, Quantized
from mjcyl.control.dp import DPController, cached_solve
from mjcyl.control.dqn import DQNController, load_policy, shipped_policy
from mjcyl.control.swingup import SwingUpLQR

CONTROLLERS = ("su", "dp", "dqn")
NATIVE_ACTION_TYPE = {"su": "continuous", "dp": "discrete", "dqn": "discrete"}


def make_controller(
    name: str, env, policy: str | Path | None = None, progress: bool = True, trust_policy: bool = False
) -> Controller:
    """The controller `name` for the env's cylinder, torque limit, target and action type. A DQN
    policy file is read as plain data unless `trust_policy` (then unpickled: mjcyl.control.dqn)."""
    env = env.unwrapped
    if name == "su":
        continuous = env.action_type == "continuous"
        su = SwingUpLQR(env.plant, env.theta_ref, field_angle=continuous)  # a field's angle, or a torque to quantize
        return su if continuous else Quantized(su, env.tau_max)
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; valid: {list(CONTROLLERS)}")
    if env.action_type != "discrete":
        raise ValueError(f"controller {name!r} plays the three discrete actions; use action_type 'discrete'")
    if name == "dp":
        solution = cached_solve(env.plant, env.theta0, env.theta_ref, progress=progress)
        return DPController(solution, env.plant)
    path = shipped_policy(env.task, policy) if policy in (None, "robust") else policy  # "robust": the shipped one
    return load_policy(path, env.task, env.theta_ref, trust=trust_policy)


__all__ = [
    "CONTROLLERS",
    "NATIVE_ACTION_TYPE",
    "Controller",
    "DPController",
    "DQNController",
    "Quantized",
    "SwingUpLQR",
    "load_policy",
    "make_controller",
]
