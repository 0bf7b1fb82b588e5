"""Controllers for the env: SU (swing-up + LQR), DP (the grid optimum), a trained DQN and trained
continuous-torque policies (SAC, TD3, PPO)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from mjcyl.control.base import Controller, Quantized
from mjcyl.control.dp import DPController, cached_solve
from mjcyl.control.shipped import CONTINUOUS, shipped_policy
from mjcyl.control.swingup import SwingUpLQR

if TYPE_CHECKING:
    from mjcyl.control.trained import ActorController, DQNController, load_policy

TRAINED = ("ActorController", "DQNController", "load_policy")  # they bring torch: imported when first used


def __getattr__(name: str) -> Any:
    if name in TRAINED:
        from mjcyl.control import trained

        return getattr(trained, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


CONTROLLERS = ("su", "dp", "dqn", *CONTINUOUS)
NATIVE_ACTION_TYPE = {"su": "continuous", "dp": "discrete", "dqn": "discrete"} | {a: "continuous" for a in CONTINUOUS}


def make_controller(
    name: str,
    env,
    policy: str | Path | None = None,
    progress: bool = True,
    trust_policy: bool = False,
    levels: int = 3,
) -> Controller:
    """The controller `name` for the env's cylinder, torque limit, target and action type. A trained
    one ("dqn", "sac", "td3", "ppo") plays `policy`: a file, None for the one shipped for the task,
    "robust" for the shipped robust DQN; a policy file is read as plain data unless `trust_policy`
    (then unpickled: mjcyl.control.trained).
    The DP takes `levels` torques evenly spaced on [−τ_max, τ_max] (3: the env's discrete actions;
    more need action_type "continuous")."""
    env = env.unwrapped
    if name == "su":
        continuous = env.action_type == "continuous"
        su = SwingUpLQR(env.plant, env.theta_ref, field_angle=continuous)  # a field's angle, or a torque to quantize
        return su if continuous else Quantized(su, env.tau_max)
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; valid: {list(CONTROLLERS)}")
    if levels != 3 and name != "dp":
        raise ValueError(f"levels is the DP's; controller {name!r} has none")
    if name == "dp" and levels != 3:
        if env.action_type != "continuous":
            raise ValueError(f"a DP of {levels} torque levels plays continuous torques; use action_type 'continuous'")
        solution = cached_solve(env.plant, env.theta0, env.theta_ref, progress=progress, levels=levels)
        return DPController(solution, env.plant, continuous=True)
    if env.action_type != NATIVE_ACTION_TYPE[name]:
        raise ValueError(
            f"controller {name!r} plays {'the three discrete actions' if name in ('dp', 'dqn') else 'torques'}; "
            f"use action_type {NATIVE_ACTION_TYPE[name]!r}"
        )
    if name == "dp":
        solution = cached_solve(env.plant, env.theta0, env.theta_ref, progress=progress)
        return DPController(solution, env.plant)
    if name in CONTINUOUS and env.plant.actuation != "torque":
        raise ValueError(f"controller {name!r} plays torques; with a field the continuous action is its angle")
    if policy == "robust" and name != "dqn":
        raise ValueError("the shipped robust policies are DQNs: --policy robust goes with --controller dqn")
    path: str | Path
    if policy in (None, "robust"):  # the shipped one
        path = shipped_policy(env.task, policy if name == "dqn" else name)
    else:
        path = policy
    from mjcyl.control.trained import load_policy

    return load_policy(path, env.task, env.theta_ref, env.tau_max, trust=trust_policy, algo=name)


__all__ = [
    "CONTROLLERS",
    "NATIVE_ACTION_TYPE",
    "ActorController",
    "Controller",
    "DPController",
    "DQNController",
    "Quantized",
    "SwingUpLQR",
    "load_policy",
    "make_controller",
]
