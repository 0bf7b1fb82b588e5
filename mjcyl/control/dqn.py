"""A trained stable-baselines3 DQN policy as a controller, with a check of what it was trained for.

Policies written by `mjcyl train` carry a `mjcyl` attribute (saved inside the zip by SB3, as plain
JSON, with the model's other attributes): the task, backend, cylinder and config they were trained
with. A policy file is read as plain data (mjcyl.control.policy_file), never unpickled, unless the
caller trusts it (`trust=True`, the CLI's --trust-policy): then stable-baselines3's DQN.load.
"""

from __future__ import annotations

import warnings
from importlib import resources
from pathlib import Path

import numpy as np
import torch

from mjcyl.control.policy_file import read_policy

# Loaded over what a policy zip says about training, so loading sets up no replay buffer.
INFERENCE_ONLY = {"replay_buffer_class": None, "replay_buffer_kwargs": {}, "n_steps": 1, "buffer_size": 1}


SHIPPED = (None, "robust")  # mjcyl/policies/<task>.zip (the ideal plant's), <task>-robust.zip (the lab's)


def shipped_policy(task: str, variant: str | None = None) -> Path:
    """The policy shipped in the package for `task`: mjcyl/policies/<task>.zip, trained on the ideal
    plant, or with variant "robust" <task>-robust.zip, trained under the lab set's randomization."""
    if variant not in SHIPPED:
        raise ValueError(f"unknown shipped policy {variant!r}; valid: 'robust' or none")
    name = f"{task}.zip" if variant is None else f"{task}-{variant}.zip"
    path = Path(str(resources.files("mjcyl") / "policies" / name))
    if not path.is_file():
        raise FileNotFoundError(
            f"no {variant + ' ' if variant else ''}DQN policy is shipped for task {task!r}; pass --policy PATH "
            "(a stable-baselines3 DQN .zip, e.g. from `mjcyl train`)"
        )
    return path


class DQNController:
    """Greedy actions, argmax_a Q(obs, a), of a DQN on the observation (θ, ω, θ_ref), or, for a
    network trained with the previous action as an input (a 4-entry observation), (θ, ω, θ_ref, the
    torque of its own last action in τ_max: −1/0/+1, 0 at the start), which it follows itself."""

    action_type = "discrete"

    def __init__(self, model, theta_ref: float, path: Path | None = None) -> None:
        self.model, self.theta_ref, self.path = model, float(theta_ref), path
        self.meta = getattr(model, "mjcyl", None) or {}
        self.previous_action = int(model.q_net.observation_space.shape[0]) == 4
        self.reset()

    def reset(self) -> None:
        self.last = 0.0

    def __call__(self, theta: float, omega: float) -> int:
        row = [theta, omega, self.theta_ref] + ([self.last] if self.previous_action else [])
        obs = torch.as_tensor(np.array([row], dtype=np.float32))
        with torch.no_grad():  # what model.predict(deterministic=True) does, without its overhead
            action = int(self.model.q_net(obs).argmax())
        self.last = float(action - 1)
        return action


def load_policy(path: str | Path, task: str, theta_ref: float, trust: bool = False) -> DQNController:
    """The DQN saved at `path` as a controller for `task`; warns if it was trained for another task.
    Read as plain data (weights and JSON, nothing executable); with `trust`, by DQN.load, which
    unpickles the file's serialized entries and so runs any code in them."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"policy file {str(path)!r} not found")
    model = _load_trusted(path) if trust else read_policy(path)
    controller = DQNController(model, theta_ref, path)
    # One torch thread: one observation through a 256 x 256 MLP takes tens of µs on one, but
    # milliseconds when its threads wait for a core that other work holds.
    torch.set_num_threads(1)
    trained = controller.meta.get("task")
    if trained is not None and trained != task:
        warnings.warn(f"policy {str(path)!r} was trained for task {trained!r}, not {task!r}", stacklevel=2)
    return controller


def _load_trusted(path: Path):
    from stable_baselines3 import DQN

    try:
        with warnings.catch_warnings():
            # Shipped policies leave out the optimizer state (it is for training on); SB3 takes
            # that for a file of SB3 < 2.4 and says so. Nothing is missing for playing them.
            warnings.filterwarnings("ignore", message="You are probably loading a DQN model saved with SB3")
            return DQN.load(path, device="cpu", custom_objects=INFERENCE_ONLY)
    except Exception as exc:  # SB3 raises many kinds for a file that is not one of its zips
        raise ValueError(f"{str(path)!r} is not a stable-baselines3 DQN policy: {exc}") from None
