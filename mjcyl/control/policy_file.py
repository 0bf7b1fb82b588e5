"""Reading a DQN policy file without running anything in it.

A stable-baselines3 zip holds `data` (JSON; what SB3 could not write as JSON, such as classes,
spaces and schedules, is cloudpickled into it, marked ":serialized:"), `policy.pth` (the network
weights, written by torch.save) and a few other members. `DQN.load` unpickles the serialized
entries, so code that a file's author put in one runs on the machine that loads it.

`read_policy` reads only plain data: the JSON of `data`, never its serialized payloads (beside each
of them SB3 writes readable copies of the fields, which say the network's architecture), and the
weights through `torch.load(weights_only=True)`, which loads tensors and refuses anything else. It
rebuilds the Q-network with SB3's own `QNetwork` class from an architecture it checks against what
it knows how to build (an MLP of whitelisted activations on the flat observation or on
mjcyl.training.features.TaskScaling), so the actions are those `DQN.load` would give, bit for bit.
A file it cannot read that way is refused with a message naming `--trust-policy`, which loads it
with `DQN.load` for a user who trusts its author.
"""

from __future__ import annotations

import io
import json
import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

MAX_MEMBER_BYTES = 256 * 2**20  # a policy here is ~1 MB; refuse members that would not fit in memory
ACTIVATIONS = {
    f"<class 'torch.nn.modules.activation.{name}'>": getattr(torch.nn, name)
    for name in ("ReLU", "Tanh", "ELU", "LeakyReLU", "SiLU", "GELU", "Sigmoid")
}
TASK_SCALING = "<class 'mjcyl.training.features.TaskScaling'>"
FLATTEN = "<class 'stable_baselines3.common.torch_layers.FlattenExtractor'>"
STRUCTURE_KEYS = {"net_arch", "activation_fn", "features_extractor_class", "features_extractor_kwargs"}
IGNORED_KEYS = {"normalize_images", "optimizer_class", "optimizer_kwargs"}  # none changes the greedy action
TRUST_HINT = "if you trust whoever made it, --trust-policy loads it with stable-baselines3 (which unpickles it)"


class UnsafePolicyError(ValueError):
    """The file cannot be read as plain data; the message says why and what to do."""


@dataclass(frozen=True)
class PolicyFile:
    """What a policy file says in plain data: the Q-network's shape and mjcyl's record of training."""

    net_arch: tuple[int, ...]
    activation: type[torch.nn.Module]
    features: str  # "flatten" or "task_scaling"
    features_kwargs: dict = field(default_factory=dict)
    observation_dim: int = 3
    n_actions: int = 3
    meta: dict = field(default_factory=dict)  # the `mjcyl` entry: task, backend, cylinder, config, seed


class SafePolicy:
    """What DQNController plays: `q_net` (SB3's QNetwork with the file's weights) and `mjcyl`."""

    def __init__(self, q_net: torch.nn.Module, spec: PolicyFile) -> None:
        self.q_net, self.spec, self.mjcyl = q_net, spec, dict(spec.meta)


def read_policy(path: str | Path) -> SafePolicy:
    """The DQN policy in the SB3 zip at `path`, read as plain data only (see the module's doc)."""
    path = Path(path)
    name = repr(str(path))
    try:
        archive = zipfile.ZipFile(path)
    except zipfile.BadZipFile:
        raise ValueError(f"{name} is not a stable-baselines3 DQN policy (not a zip file)") from None
    with archive:
        try:
            data = json.loads(_member(archive, "data", name))
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise ValueError(f"{name} is not a stable-baselines3 DQN policy (its `data` is not JSON)") from None
        try:
            spec = policy_spec(data)
        except UnsafePolicyError as error:
            raise UnsafePolicyError(f"{name}: {error}") from None
        weights = _member(archive, "policy.pth", name)
    try:
        state = torch.load(io.BytesIO(weights), map_location="cpu", weights_only=True)
    except Exception as error:  # weights_only refuses anything but tensors (pickle.UnpicklingError, ...)
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise UnsafePolicyError(f"{name}: policy.pth holds more than plain weights ({reason}); {TRUST_HINT}") from None
    if not (isinstance(state, dict) and all(isinstance(v, torch.Tensor) for v in state.values())):
        raise UnsafePolicyError(f"{name}: policy.pth is not a table of weights; {TRUST_HINT}")
    return SafePolicy(build_q_network(spec, state, path), spec)


def policy_spec(data: dict) -> PolicyFile:
    """The architecture and metadata in the plain fields of an SB3 zip's `data`."""
    policy_class = data.get("policy_class")
    if not (isinstance(policy_class, dict) and policy_class.get("__module__") == "stable_baselines3.dqn.policies"):
        raise UnsafePolicyError(
            f"not a stable-baselines3 DQN policy (policy_class {_brief(policy_class)}); {TRUST_HINT}"
        )
    if not str(policy_class.get("__init__", "")).startswith("<function DQNPolicy.__init__"):
        raise UnsafePolicyError(f"a DQN policy class other than MlpPolicy; {TRUST_HINT}")
    observation, action = data.get("observation_space") or {}, data.get("action_space") or {}
    if observation.get(":type:") != "<class 'gymnasium.spaces.box.Box'>" or len(observation.get("_shape", [])) != 1:
        raise UnsafePolicyError(f"the observation space is not a flat Box ({_brief(observation)}); {TRUST_HINT}")
    if action.get(":type:") != "<class 'gymnasium.spaces.discrete.Discrete'>":
        raise UnsafePolicyError(f"the action space is not Discrete ({_brief(action)}); {TRUST_HINT}")
    kwargs = {k: v for k, v in (data.get("policy_kwargs") or {}).items() if not k.startswith(":")}
    unknown = set(kwargs) - STRUCTURE_KEYS - IGNORED_KEYS
    if unknown:
        raise UnsafePolicyError(f"policy_kwargs {sorted(unknown)} are not read safely here; {TRUST_HINT}")
    net_arch = kwargs.get("net_arch", [64, 64])
    if not (isinstance(net_arch, list) and all(isinstance(n, int) and 0 < n <= 65536 for n in net_arch)):
        raise UnsafePolicyError(f"net_arch {net_arch!r} is not a list of layer widths; {TRUST_HINT}")
    activation = ACTIVATIONS.get(kwargs.get("activation_fn", "<class 'torch.nn.modules.activation.ReLU'>"))
    if activation is None:
        raise UnsafePolicyError(f"activation {kwargs.get('activation_fn')!r} is not one of {_names()}; {TRUST_HINT}")
    extractor = kwargs.get("features_extractor_class", FLATTEN)
    features_kwargs = kwargs.get("features_extractor_kwargs") or {}
    if extractor == TASK_SCALING:
        features = "task_scaling"
        numbers = {"theta_ref", "span", "omega_scale", "brake", "extra"}
        ok = set(features_kwargs) <= numbers and {"theta_ref", "span", "omega_scale"} <= set(features_kwargs)
        if not ok or not all(v is None or _finite(v) for v in features_kwargs.values()):
            raise UnsafePolicyError(f"TaskScaling's arguments {features_kwargs!r} are not numbers; {TRUST_HINT}")
        extra = features_kwargs.get("extra", 0)
        if not (isinstance(extra, int) and 0 <= extra <= 1 and int(observation["_shape"][0]) == 3 + extra):
            raise UnsafePolicyError(f"TaskScaling's extra inputs {extra!r} do not fit the observation; {TRUST_HINT}")
    elif extractor == FLATTEN and not features_kwargs:
        features = "flatten"
    else:
        raise UnsafePolicyError(f"features extractor {extractor!r} is not one read safely here; {TRUST_HINT}")
    meta = data.get("mjcyl")
    return PolicyFile(
        net_arch=tuple(net_arch),
        activation=activation,
        features=features,
        features_kwargs=dict(features_kwargs),
        observation_dim=int(observation["_shape"][0]),
        n_actions=_int(action.get("n")),
        meta=meta if isinstance(meta, dict) else {},
    )


def build_q_network(spec: PolicyFile, weights: dict, path: Path) -> torch.nn.Module:
    """SB3's QNetwork of that shape with the file's online-network weights, for inference."""
    from stable_baselines3.common.torch_layers import FlattenExtractor
    from stable_baselines3.dqn.policies import QNetwork

    from mjcyl.training.features import TaskScaling

    space = gym.spaces.Box(-np.inf, np.inf, (spec.observation_dim,), np.float32)
    if spec.features == "task_scaling":
        extractor = TaskScaling(space, **spec.features_kwargs)
    else:
        extractor = FlattenExtractor(space)
    q_net = QNetwork(
        space,
        gym.spaces.Discrete(spec.n_actions),
        features_extractor=extractor,
        features_dim=extractor.features_dim,
        net_arch=list(spec.net_arch),
        activation_fn=spec.activation,
    )
    online = {key.removeprefix("q_net."): value for key, value in weights.items() if key.startswith("q_net.")}
    try:
        q_net.load_state_dict(online, strict=True)
    except RuntimeError as error:
        raise ValueError(f"{str(path)!r}: its weights do not fit the network it describes ({error})") from None
    q_net.eval()
    q_net.requires_grad_(False)
    return q_net


def _member(archive: zipfile.ZipFile, member: str, name: str) -> bytes:
    try:
        info = archive.getinfo(member)
    except KeyError:
        raise ValueError(f"{name} is not a stable-baselines3 DQN policy (no {member!r} in the zip)") from None
    if info.file_size > MAX_MEMBER_BYTES:
        raise ValueError(f"{name}: its {member!r} is {info.file_size / 2**20:.0f} MB, more than a policy can be")
    return archive.read(member)


def _int(text) -> int:
    try:
        value = int(text)
    except (TypeError, ValueError):
        raise UnsafePolicyError(f"the number of actions {text!r} is not an integer; {TRUST_HINT}") from None
    if not 0 < value <= 4096:
        raise UnsafePolicyError(f"{value} actions is not a policy for this env")
    return value


def _finite(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _brief(value) -> str:
    return repr(value)[:80]


def _names() -> str:
    return ", ".join(cls.__name__ for cls in ACTIVATIONS.values())
