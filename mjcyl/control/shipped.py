"""The policies shipped in the package, and the algorithms a trained controller can be: names and
paths only, without torch (a controller that is no trained one never imports it)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

ALGORITHMS = ("dqn", "sac", "td3", "ppo")
CONTINUOUS = ("sac", "td3", "ppo")  # actions: a torque in τ_max, Box(−1, 1)
# mjcyl/policies/bench.zip: one TD3 history policy for every task, cylinder, sensor and target (issue 31)
BENCH = "bench"
TRAINED = (*ALGORITHMS, BENCH)  # the controllers that play a policy file
# mjcyl/policies/<task>.zip (the ideal plant's DQN), <task>-robust.zip (the lab's DQN), <task>-<algo>.zip
SHIPPED = (None, "robust", *CONTINUOUS, BENCH)


def policies_folder() -> Path:
    """Where the shipped policies are: the installed package's mjcyl/policies."""
    return Path(str(resources.files("mjcyl") / "policies"))


def shipped_policy(task: str, variant: str | None = None) -> Path:
    """The policy shipped in the package for `task`: mjcyl/policies/<task>.zip, the DQN trained on
    the ideal plant; variant "robust": <task>-robust.zip, the DQN trained under the lab set's
    randomization; "sac" | "td3" | "ppo": <task>-<algo>.zip, that algorithm's continuous policy
    (shipped for the algorithm that did best on the task); "bench": bench.zip, the one policy for any
    task and target (the same file whatever `task`)."""
    if variant not in SHIPPED:
        raise ValueError(f"unknown shipped policy {variant!r}; valid: none, {', '.join(map(repr, SHIPPED[1:]))}")
    name = f"{task}.zip" if variant is None else "bench.zip" if variant == BENCH else f"{task}-{variant}.zip"
    folder = policies_folder()
    path = folder / name
    if not path.is_file():
        shipped = sorted(p.stem for p in folder.glob(f"{task}-*.zip") if p.stem.split("-", 1)[1] in CONTINUOUS)
        hint = f"; shipped continuous policies for {task}: {', '.join(shipped)}" if shipped else ""
        what = "DQN" if variant in (None, "robust") else "bench" if variant == BENCH else variant.upper()
        raise FileNotFoundError(
            f"no {variant + ' ' if variant == 'robust' else ''}{what} policy is shipped for task {task!r}{hint}; "
            "pass --policy PATH (a stable-baselines3 .zip, e.g. from `mjcyl train`)"
        )
    return path


def shipped_continuous(task: str) -> str | None:
    """The algorithm of the continuous policy shipped for `task` (the best one measured), or None."""
    folder = policies_folder()
    return next((algo for algo in CONTINUOUS if (folder / f"{task}-{algo}.zip").is_file()), None)
