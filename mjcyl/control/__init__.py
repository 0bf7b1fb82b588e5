"""Controllers for the env: SU (swing-up + LQR), DP (the grid optimum), a trained DQN and trained
continuous-torque policies (SAC, TD3, PPO)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from mjcyl.control.base import Controller, Design, Quantized, Reading
from mjcyl.control.dp import DPController, cached_solve
from mjcyl.control.shipped import BENCH, CONTINUOUS, shipped_policy
from mjcyl.control.swingup import SwingUpLQR
from mjcyl.controller_names import OURS

if TYPE_CHECKING:
    from mjcyl.control.trained import ActorController, DQNController, load_policy

TRAINED = ("ActorController", "DQNController", "load_policy")  # they bring torch: imported when first used


def __getattr__(name: str) -> Any:
    if name in TRAINED:
        from mjcyl.control import trained

        return getattr(trained, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


CONTROLLERS = OURS
NATIVE_ACTION_TYPE = {
    "su": "continuous",
    "dp": "discrete",
    "mpc": "continuous",
    "tvlqr": "continuous",
    "dqn": "discrete",
} | dict.fromkeys((*CONTINUOUS, BENCH), "continuous")


def make_controller(
    name: str,
    design: Design | Any,
    policy: str | Path | None = None,
    progress: bool = True,
    trust_policy: bool = False,
    levels: int = 3,
) -> Controller:
    """Our controller `name` for a design (mjcyl.control.base.Design, or an env, whose design it takes):
    its task's target, the nominal cylinder, torque limit and action type. A trained one ("dqn", "sac",
    "td3", "ppo") plays `policy`: a file, None for the one shipped for the task, "robust" for the
    shipped robust DQN, "bench" for the shipped bench policy; "bench" is TD3 playing that (or `policy`,
    another history policy). A policy file is read as plain data unless `trust_policy` (then unpickled:
    mjcyl.control.trained).
    The DP takes `levels` torques evenly spaced on [−τ_max, τ_max] (3: the env's discrete actions;
    more need action_type "continuous")."""
    if not isinstance(design, Design):
        design = Design.of(design)
    plant, task, action_type = design.plant, design.task, design.action_type
    if name == "su":
        continuous = action_type == "continuous"
        su = SwingUpLQR(plant, task.theta_ref, field_angle=continuous)  # a field's angle, or a torque to quantize
        return su if continuous else Quantized(su, plant.tau_max)
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; valid: {list(CONTROLLERS)}, or MODULE:FACTORY")
    if name == "mpc":
        from mjcyl.control.mpc import MPC  # brings CasADi

        return MPC(design)
    if name == "tvlqr":
        from mjcyl.control.tvlqr import TVLQR  # brings CasADi

        return TVLQR(design)
    if levels != 3 and name != "dp":
        raise ValueError(f"levels is the DP's; controller {name!r} has none")
    if name == "dp" and levels != 3:
        if action_type != "continuous":
            raise ValueError(f"a DP of {levels} torque levels plays continuous torques; use action_type 'continuous'")
        solution = cached_solve(plant, task.theta0, task.theta_ref, progress=progress, levels=levels)
        return DPController(solution, plant, continuous=True)
    if action_type != NATIVE_ACTION_TYPE[name]:
        raise ValueError(
            f"controller {name!r} plays {'the three discrete actions' if name in ('dp', 'dqn') else 'torques'}; "
            f"use action_type {NATIVE_ACTION_TYPE[name]!r}"
        )
    if name == "dp":
        solution = cached_solve(plant, task.theta0, task.theta_ref, progress=progress)
        return DPController(solution, plant)
    if name == BENCH:  # the bench policy is a TD3 actor on a history (mjcyl.control.features.BenchInputs)
        name, policy = "td3", BENCH if policy is None else policy
    if name in CONTINUOUS and plant.actuation != "torque":
        raise ValueError(f"controller {name!r} plays torques; with a field the continuous action is its angle")
    if policy == "robust" and name != "dqn":
        raise ValueError("the shipped robust policies are DQNs: --policy robust goes with --controller dqn")
    path: str | Path
    if policy in (None, "robust", BENCH):  # a shipped one
        path = shipped_policy(task.name, policy if name == "dqn" or policy == BENCH else name)
    else:
        path = policy
    from mjcyl.control.trained import load_policy

    return load_policy(path, task.name, task.theta_ref, plant.tau_max, trust=trust_policy, algo=name)


__all__ = [
    "CONTROLLERS",
    "NATIVE_ACTION_TYPE",
    "ActorController",
    "Controller",
    "DPController",
    "DQNController",
    "Design",
    "Quantized",
    "Reading",
    "SwingUpLQR",
    "load_policy",
    "make_controller",
]
