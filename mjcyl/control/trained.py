"""Trained stable-baselines3 policies as controllers: a DQN (three actions) or a continuous-torque
actor (SAC, TD3, PPO), with a check of what each was trained for.

Policies written by `mjcyl train` carry a `mjcyl` attribute (saved inside the zip by SB3, as plain
JSON, with the model's other attributes): the algorithm, task, backend, cylinder and config they were
trained with. A policy file is read as plain data (mjcyl.control.policy_file), never unpickled,
unless the caller trusts it (`trust=True`, the CLI's --trust-policy): then stable-baselines3's load.
The algorithm is read from the file (its policy class), so one loader serves all four.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from mjcyl.control.base import Controller, Reading, full_state
from mjcyl.control.dp import ACTIONS
from mjcyl.control.policy_file import UnsafePolicyError, read_policy, read_spec
from mjcyl.control.shipped import ALGORITHMS

if TYPE_CHECKING:  # stable-baselines3 is imported when a policy is loaded, not with this module
    from stable_baselines3.common.policies import BaseModel

# Loaded over what a policy zip says about training, so loading sets up no replay buffer.
INFERENCE_ONLY: dict[str, object] = {
    "replay_buffer_class": None,
    "replay_buffer_kwargs": {},
    "n_steps": 1,
    "buffer_size": 1,
}


class _Trained(Controller):
    """What both trained controllers share: the model and its `mjcyl` record, and the observation
    (θ, ω, θ_ref), or for a network trained with the previous action as an input (a 4-entry
    observation) (θ, ω, θ_ref, the torque of its own last action in τ_max, 0 at the start), which
    it follows itself; or for a network with BenchInputs (mjcyl.control.features), the reading's
    target, its last `history` angle readings and its own last `history` torques, which it keeps from
    the episode's first reading (held back over the steps before it, as the vector env's sensor does)
    and forgets at `reset()`."""

    def __init__(self, model, network: BaseModel, theta_ref: float, path: Path | None) -> None:
        self.model, self.theta_ref, self.path = model, float(theta_ref), path
        self.meta = getattr(model, "mjcyl", None) or {}
        inputs = network.observation_space.shape
        name = repr(str(path)) if path is not None else "the policy"
        from mjcyl.control.features import BenchInputs  # imports SB3, as the network's building did

        bench = [m for m in network.modules() if isinstance(m, BenchInputs)]
        self.history = bench[0].history if bench else 0
        self.reads_rate = not self.history  # a history policy differences its readings instead
        if not self.history and inputs not in ((3,), (4,)):  # another env's policy (CartPole's: 4 inputs, 2 actions)
            raise ValueError(f"{name} observes {inputs}; this env gives (θ, ω, θ_ref), and the last action with 4")
        actions = network.action_space
        if hasattr(actions, "n") and int(actions.n) != len(ACTIONS):
            raise ValueError(f"{name} has {actions.n} actions; this env has {len(ACTIONS)} (−τ_max, 0, +τ_max)")
        if not hasattr(actions, "n") and actions.shape != (1,):
            raise ValueError(f"{name} acts on {actions.shape}; this env takes one torque")
        self.previous_action = inputs == (4,)
        self.reset()

    def reset(self) -> None:
        self.last = 0.0
        self.angles: list[float] = []  # a history policy's readings, newest first
        self.commands = [0.0] * self.history  # ... and its torques in τ_max, last first

    def _act(self, reading: Reading):
        """The policy's action for the reading (θ, ω), and the network's next last-action input."""
        if self.history:
            self.angles = [reading.theta, *(self.angles or [reading.theta] * self.history)][: self.history]
            row = [reading.theta_ref, *self.angles, *self.commands]
        else:
            theta, omega = full_state(reading, "a policy")
            row = [theta, omega, self.theta_ref] + ([self.last] if self.previous_action else [])
        return policy_actions(self.model, np.array([row], dtype=np.float32))[0]

    def _commanded(self, torque: float) -> None:
        """What the network is told next of the torque just asked for (in τ_max)."""
        self.last = torque
        if self.history:
            self.commands = [torque, *self.commands[:-1]]


class DQNController(_Trained):
    """Greedy actions, argmax_a Q(obs, a), of a DQN (0/1/2: −τ_max/0/+τ_max)."""

    action_type = "discrete"

    def __init__(self, model, theta_ref: float, path: Path | None = None) -> None:
        super().__init__(model, model.q_net, theta_ref, path)

    def act(self, reading: Reading) -> int:
        action = int(self._act(reading))
        self._commanded(float(action - 1))
        return action


class ActorController(_Trained):
    """The deterministic action of a continuous-action policy (SAC, TD3, PPO) trained on torques in
    units of τ_max: the actor's output clipped to [−1, 1] (PPO's Gaussian mean is not squashed;
    SB3's predict clips it the same way), times `tau_max`, the torque limit of the env it plays on
    [N m]."""

    action_type = "continuous"

    def __init__(self, model, theta_ref: float, tau_max: float, path: Path | None = None) -> None:
        model.policy.set_training_mode(False)
        super().__init__(model, model.policy, theta_ref, path)
        self.tau_max = float(tau_max)

    def act(self, reading: Reading) -> float:
        self._commanded(float(self._act(reading)))
        return self.last * self.tau_max


def policy_actions(model, obs: np.ndarray) -> np.ndarray:
    """The greedy actions of a DQN (0/1/2) or the deterministic ones of a continuous policy (in
    τ_max, clipped to [−1, 1]) for a batch of observations: what SB3's predict(deterministic=True)
    gives, without its overhead."""
    with torch.no_grad():
        tensor = torch.as_tensor(obs)
        if hasattr(model, "q_net"):
            return model.q_net(tensor).argmax(dim=1).numpy()
        action = model.policy._predict(tensor, deterministic=True).numpy().reshape(-1)
    if model.policy.squash_output:  # SAC, TD3: tanh's [−1, 1] mapped onto the action space, as SB3 does
        low, high = np.float32(-1.0), np.float32(1.0)
        return low + (np.float32(0.5) * (action + np.float32(1.0)) * (high - low))
    return np.clip(action, -1.0, 1.0)  # PPO's Gaussian mean


def make_policy_controller(model, theta_ref: float, tau_max: float, path: Path | None = None):
    """The controller for a model of any of the four algorithms (a DQN has q_net)."""
    if hasattr(model, "q_net"):
        return DQNController(model, theta_ref, path)
    return ActorController(model, theta_ref, tau_max, path)


def load_policy(
    path: str | Path, task: str, theta_ref: float, tau_max: float = 1e-3, trust: bool = False, algo: str | None = None
) -> DQNController | ActorController:
    """The policy saved at `path` as a controller for `task` (continuous ones at `tau_max`); warns if
    it was trained for another task, and refuses one of another algorithm than `algo` (if given).
    Read as plain data (weights and JSON, nothing executable); with `trust`, by SB3's load, which
    unpickles the file's serialized entries and so runs any code in them."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"policy file {str(path)!r} not found")
    if trust:
        try:
            found = read_spec(path).algo
        except UnsafePolicyError:  # a file plain reading cannot describe: SB3's load says if it is not one
            found = algo or "dqn"
    else:
        model = read_policy(path)
        found = model.spec.algo
    if algo is not None and found != algo:
        raise ValueError(f"{str(path)!r} holds a {found.upper()} policy, not a {algo.upper()} one")
    if trust:
        model = _load_trusted(path, found)
    controller = make_policy_controller(model, theta_ref, tau_max, path)
    # One torch thread: one observation through a 256 x 256 MLP takes tens of µs on one, but
    # milliseconds when its threads wait for a core that other work holds.
    torch.set_num_threads(1)
    trained = controller.meta.get("task")
    if trained is not None and trained != task and not controller.history:  # a history policy reads the target
        warnings.warn(f"policy {str(path)!r} was trained for task {trained!r}, not {task!r}", stacklevel=2)
    return controller


def algorithm_class(algo: str):
    """stable-baselines3's class for one of ALGORITHMS."""
    import stable_baselines3

    if algo not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {algo!r}; valid: {list(ALGORITHMS)}")
    return getattr(stable_baselines3, algo.upper())


def _load_trusted(path: Path, algo: str):
    custom = INFERENCE_ONLY if algo != "ppo" else {}
    try:
        with warnings.catch_warnings():
            # Shipped policies leave out the optimizer state (it is for training on); SB3 takes
            # that for a file of SB3 < 2.4 and says so. Nothing is missing for playing them.
            warnings.filterwarnings("ignore", message="You are probably loading a .* model saved with SB3")
            return algorithm_class(algo).load(path, device="cpu", custom_objects=custom)
    except Exception as exc:  # SB3 raises many kinds for a file that is not one of its zips
        raise ValueError(f"{str(path)!r} is not a stable-baselines3 {algo.upper()} policy: {exc}") from None
