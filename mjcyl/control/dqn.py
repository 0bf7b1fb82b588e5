"""A trained stable-baselines3 DQN policy as a controller, with a check of what it was trained for.

Policies written by `mjcyl train` carry a `mjcyl` attribute (saved inside the zip by SB3 with the
model's other attributes): the task, backend and cylinder they were trained on.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np


def shipped_policy(task: str) -> Path:
    """The policy shipped in the package for `task` (mjcyl/policies/<task>.zip)."""
    path = Path(str(resources.files("mjcyl") / "policies" / f"{task}.zip"))
    if not path.is_file():
        raise FileNotFoundError(
            f"no DQN policy is shipped for task {task!r} yet; pass --policy PATH "
            "(a stable-baselines3 DQN .zip, e.g. from `mjcyl train`)"
        )
    return path


class DQNController:
    """Greedy actions of a DQN on the observation (θ, ω, θ_ref)."""

    action_type = "discrete"

    def __init__(self, path: str | Path, task: str, theta_ref: float) -> None:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"policy file {str(path)!r} not found")
        from stable_baselines3 import DQN

        try:
            self.model = DQN.load(path, device="cpu")
        except Exception as exc:  # SB3 raises many kinds for a file that is not one of its zips
            raise ValueError(f"{str(path)!r} is not a stable-baselines3 DQN policy: {exc}") from None
        meta = getattr(self.model, "mjcyl", None) or {}
        if meta.get("task", task) != task:
            raise ValueError(f"policy {str(path)!r} was trained for task {meta['task']!r}, not {task!r}")
        self.meta, self.theta_ref, self.path = meta, float(theta_ref), path

    def reset(self) -> None:
        pass

    def __call__(self, theta: float, omega: float) -> int:
        obs = np.array([theta, omega, self.theta_ref], dtype=np.float32)
        action, _ = self.model.predict(obs, deterministic=True)
        return int(action)
