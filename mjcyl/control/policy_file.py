"""Reading a policy file (DQN, SAC, TD3 or PPO) without running anything in it.

A stable-baselines3 zip holds `data` (JSON; what SB3 could not write as JSON, such as classes,
spaces and schedules, is cloudpickled into it, marked ":serialized:"), `policy.pth` (the network
weights, written by torch.save) and a few other members. `DQN.load` unpickles the serialized
entries, so code that a file's author put in one runs on the machine that loads it.

`read_policy` reads only plain data: the JSON of `data`, never its serialized payloads (beside each
of them SB3 writes readable copies of the fields, which say the network's architecture), and the
weights through `torch.load(weights_only=True)`, which loads tensors and refuses anything else. It
rebuilds the network with SB3's own classes (a DQN's `QNetwork`; SAC's, TD3's or PPO's whole
policy) from an architecture it checks against what it knows how to build (MLPs of whitelisted
activations on the flat observation or on mjcyl.control.features.TaskScaling or BenchInputs, plain
numbers and flags), so the actions are those SB3's load would give, bit for bit. The algorithm is the policy
class's (PPO's is SB3's ActorCriticPolicy). A file it cannot read that way is refused with a
message naming `--trust-policy`, which loads it with SB3 for a user who trusts its author.
"""

from __future__ import annotations

import io
import itertools
import json
import math
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from mjcyl.timing import MAX_HISTORY

# A shipped policy is at most ~3 MB inflated (TD3's actor, critics and their targets); these bounds are
# ten times what any policy here has, and keep a hostile file's reading under ~300 MB of memory.
MAX_MEMBER_BYTES = 32 * 2**20  # what one member may inflate to (read in chunks: a zip's sizes can lie)
MAX_LAYERS = 16  # hidden layers in one network
MAX_WIDTH = 4096  # units in one hidden layer
MAX_CRITICS = 10  # SAC's and TD3's Q-networks (2 by default)
ACTIVATIONS = {
    f"<class 'torch.nn.modules.activation.{name}'>": getattr(torch.nn, name)
    for name in ("ReLU", "Tanh", "ELU", "LeakyReLU", "SiLU", "GELU", "Sigmoid")
}
# TaskScaling as SB3 records it: at mjcyl.control.features, or where it was before (older files)
TASK_SCALING = ("<class 'mjcyl.control.features.TaskScaling'>", "<class 'mjcyl.training.features.TaskScaling'>")
FLATTEN = "<class 'stable_baselines3.common.torch_layers.FlattenExtractor'>"
BENCH_INPUTS = "<class 'mjcyl.control.features.BenchInputs'>"
BENCH_SCALES = ("dt", "omega_scale", "brake_stable", "brake_upright")  # BenchInputs' numbers, each > 0
STRUCTURE_KEYS = {"net_arch", "activation_fn", "features_extractor_class", "features_extractor_kwargs"}
IGNORED_KEYS = {"normalize_images", "optimizer_class", "optimizer_kwargs"}  # none changes the greedy action
# policy class (module, __init__) -> algorithm, and the plain (number or flag) policy_kwargs each takes
POLICY_CLASSES = {
    ("stable_baselines3.dqn.policies", "DQNPolicy"): "dqn",
    ("stable_baselines3.sac.policies", "SACPolicy"): "sac",
    ("stable_baselines3.td3.policies", "TD3Policy"): "td3",
    ("stable_baselines3.common.policies", "ActorCriticPolicy"): "ppo",
}
PLAIN_KEYS = {
    "dqn": set(),
    "sac": {"use_sde", "log_std_init", "use_expln", "clip_mean", "n_critics", "share_features_extractor"},
    "td3": {"n_critics", "share_features_extractor"},
    "ppo": {
        "ortho_init",
        "use_sde",
        "log_std_init",
        "full_std",
        "use_expln",
        "squash_output",
        "share_features_extractor",
    },
}
TRUST_HINT = "if you trust whoever made it, --trust-policy loads it with stable-baselines3 (which unpickles it)"


class UnsafePolicyError(ValueError):
    """The file cannot be read as plain data; the message says why and what to do."""


@dataclass(frozen=True)
class PolicyFile:
    """What a policy file says in plain data: the algorithm, the network's shape and mjcyl's record
    of training."""

    net_arch: tuple[int, ...] | dict
    activation: type[torch.nn.Module]
    features: str  # "flatten", "task_scaling" or "bench"
    features_kwargs: dict = field(default_factory=dict)
    observation_dim: int = 3
    n_actions: int = 3  # DQN: the discrete actions; continuous: the action's size
    meta: dict = field(default_factory=dict)  # the `mjcyl` entry: task, backend, cylinder, config, seed
    algo: str = "dqn"
    plain: dict = field(default_factory=dict)  # the continuous policies' plain policy_kwargs


class SafePolicy:
    """What DQNController plays (`q_net`: SB3's QNetwork with the file's weights) or ActorController
    (`policy`: SB3's SAC/TD3/PPO policy with them), and `mjcyl`."""

    def __init__(self, network: torch.nn.Module, spec: PolicyFile) -> None:
        if spec.algo == "dqn":
            self.q_net = network
        else:
            self.policy = network
        self.spec, self.mjcyl = spec, dict(spec.meta)


def read_spec(path: str | Path) -> PolicyFile:
    """What the SB3 zip at `path` says of itself, read as plain data (its algorithm, network, record)."""
    return _read(Path(path), weights=False)[0]


def read_policy(path: str | Path) -> SafePolicy:
    """The policy in the SB3 zip at `path`, read as plain data only (see the module's doc), in bounded
    memory: every member is read up to a bound, and the network is built only once the file is seen
    to hold as many weights as it has."""
    path = Path(path)
    name = repr(str(path))
    spec, weights = _read(path)
    assert weights is not None  # _read(weights=True) returns policy.pth's bytes
    _check_weight_records(weights, name)
    try:
        state = torch.load(io.BytesIO(weights), map_location="cpu", weights_only=True)
    except Exception as error:  # weights_only refuses anything but tensors (pickle.UnpicklingError, ...)
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise UnsafePolicyError(f"{name}: policy.pth holds more than plain weights ({reason}); {TRUST_HINT}") from None
    if not (isinstance(state, dict) and all(isinstance(v, torch.Tensor) for v in state.values())):
        raise UnsafePolicyError(f"{name}: policy.pth is not a table of weights; {TRUST_HINT}")
    held = sum(value.numel() for value in (_online(state) if spec.algo == "dqn" else state).values())
    needed = parameter_count(spec)
    if needed > held:  # checked before building: the file's bytes bound the network's
        raise ValueError(f"{name}: its weights do not fit the network it describes ({held:,} numbers for {needed:,})")
    if not all(torch.isfinite(value).all() for value in state.values() if value.is_floating_point()):
        raise ValueError(f"{name}: its weights hold NaN or infinite values; it is no policy to play")
    build = build_q_network if spec.algo == "dqn" else build_policy
    return SafePolicy(build(spec, state, path), spec)


def parameter_count(spec: PolicyFile) -> int:
    """How many numbers the network the spec describes has, at least (the networks SB3 builds for it:
    the Q-network; an actor and its critics, with TD3's and SAC's target critics and TD3's target
    actor; PPO's actor and value heads), counted from the widths without building anything."""
    features = spec.observation_dim
    if spec.features == "task_scaling":
        features = (2 if spec.features_kwargs.get("brake") is None else 4) + int(spec.features_kwargs.get("extra", 0))
    elif spec.features == "bench":
        features = 6 + 2 * int(spec.features_kwargs["history"])

    def mlp(inputs: int, widths: list[int] | tuple[int, ...], outputs: int) -> int:
        sizes = [inputs, *widths, *([outputs] if outputs else [])]
        return sum((a + 1) * b for a, b in itertools.pairwise(sizes))

    arch = spec.net_arch
    if spec.algo == "dqn":
        assert isinstance(arch, tuple)  # policy_spec: a DQN's net_arch is one list of widths
        return mlp(features, arch, spec.n_actions)
    pi, other = (arch, arch) if isinstance(arch, tuple) else (arch["pi"], arch["qf" if "qf" in arch else "vf"])
    last_pi = pi[-1] if pi else features
    if spec.algo == "ppo":
        last_vf = other[-1] if other else features
        return mlp(features, pi, 0) + mlp(features, other, 0) + (last_pi + 1) + (last_vf + 1) + 1
    critics = 2 * spec.plain.get("n_critics", 2) * mlp(features + 1, other, 1)  # with their targets
    actor = mlp(features, pi, 1) * 2 if spec.algo == "td3" else mlp(features, pi, 0) + 2 * (last_pi + 1)
    return actor + critics


def _check_weight_records(weights: bytes, name: str) -> None:
    """policy.pth must be torch's zip format with stored records: torch.load would inflate a compressed
    record to whatever size it declares, and a legacy file declares its storages' sizes in a pickle."""
    try:
        records = zipfile.ZipFile(io.BytesIO(weights)).infolist()
    except (zipfile.BadZipFile, ValueError, OSError):
        raise UnsafePolicyError(f"{name}: policy.pth is not in torch's zip format; {TRUST_HINT}") from None
    stored = all(r.compress_type == zipfile.ZIP_STORED and r.file_size == r.compress_size for r in records)
    if not stored or sum(r.file_size for r in records) > len(weights):
        raise UnsafePolicyError(f"{name}: policy.pth holds compressed or oversized records (torch writes neither)")


def _online(weights: dict) -> dict:
    """A DQN's online Q-network weights (q_net.*, without the prefix): what it plays."""
    return {key.removeprefix("q_net."): value for key, value in weights.items() if key.startswith("q_net.")}


def _read(path: Path, weights: bool = True) -> tuple[PolicyFile, bytes | None]:
    name = repr(str(path))
    try:
        archive = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, ValueError, EOFError):
        raise ValueError(f"{name} is not a stable-baselines3 policy (not a zip file)") from None
    with archive:
        try:
            data = json.loads(_member(archive, "data", name))
        except (json.JSONDecodeError, UnicodeDecodeError, RecursionError):
            raise ValueError(f"{name} is not a stable-baselines3 policy (its `data` is not JSON)") from None
        if not isinstance(data, dict):
            raise ValueError(f"{name} is not a stable-baselines3 policy (its `data` is not a JSON object)")
        try:
            spec = policy_spec(data)
        except UnsafePolicyError as error:
            raise UnsafePolicyError(f"{name}: {error}") from None
        except (AttributeError, TypeError, KeyError, ValueError, IndexError):  # fields of other types than SB3 writes
            raise UnsafePolicyError(f"{name}: its `data` has fields of the wrong type; {TRUST_HINT}") from None
        return spec, _member(archive, "policy.pth", name) if weights else None


def policy_spec(data: dict) -> PolicyFile:
    """The algorithm, architecture and metadata in the plain fields of an SB3 zip's `data`."""
    policy_class = data.get("policy_class")
    module = policy_class.get("__module__") if isinstance(policy_class, dict) else None
    init = str(policy_class.get("__init__", "")) if isinstance(policy_class, dict) else ""
    known = [algo for (m, cls), algo in POLICY_CLASSES.items() if m == module]
    if not known:
        raise UnsafePolicyError(
            f"not a stable-baselines3 DQN, SAC, TD3 or PPO policy (policy_class {_brief(policy_class)}); {TRUST_HINT}"
        )
    classes = POLICY_CLASSES.items()
    algo = next((a for (m, cls), a in classes if m == module and init.startswith(f"<function {cls}.")), None)
    if algo is None:
        raise UnsafePolicyError(f"a {known[0].upper()} policy class other than MlpPolicy; {TRUST_HINT}")
    observation, action = data.get("observation_space") or {}, data.get("action_space") or {}
    shape = observation.get("_shape")
    flat = isinstance(shape, list) and len(shape) == 1 and isinstance(shape[0], int) and 0 < shape[0] <= MAX_WIDTH
    if observation.get(":type:") != "<class 'gymnasium.spaces.box.Box'>" or not flat:
        raise UnsafePolicyError(f"the observation space is not a flat Box ({_brief(observation)}); {TRUST_HINT}")
    if algo == "dqn" and action.get(":type:") != "<class 'gymnasium.spaces.discrete.Discrete'>":
        raise UnsafePolicyError(f"the action space is not Discrete ({_brief(action)}); {TRUST_HINT}")
    if algo != "dqn" and not _unit_box(action):
        raise UnsafePolicyError(f"the action space is not Box(-1, 1, (1,)) ({_brief(action)}); {TRUST_HINT}")
    kwargs = {k: v for k, v in (data.get("policy_kwargs") or {}).items() if not k.startswith(":")}
    unknown = set(kwargs) - STRUCTURE_KEYS - IGNORED_KEYS - PLAIN_KEYS[algo]
    if unknown:
        raise UnsafePolicyError(f"policy_kwargs {sorted(unknown)} are not read safely here; {TRUST_HINT}")
    plain = {k: v for k, v in kwargs.items() if k in PLAIN_KEYS[algo]}
    if not all(isinstance(v, bool) or _finite(v) for v in plain.values()):
        raise UnsafePolicyError(f"policy_kwargs {plain!r} are not plain numbers and flags; {TRUST_HINT}")
    net_arch = kwargs.get("net_arch", {"sac": [256, 256], "td3": [400, 300]}.get(algo, [64, 64]))  # SB3 defaults
    parts = net_arch.values() if isinstance(net_arch, dict) and algo != "dqn" else [net_arch]
    heads = {"sac": {"pi", "qf"}, "td3": {"pi", "qf"}, "ppo": {"pi", "vf"}}.get(algo, set())
    widths = all(isinstance(p, list) and all(isinstance(n, int) and not isinstance(n, bool) for n in p) for p in parts)
    if not widths or (isinstance(net_arch, dict) and set(net_arch) != heads):
        raise UnsafePolicyError(f"net_arch {_brief(net_arch)} is not a list of layer widths; {TRUST_HINT}")
    if not all(len(p) <= MAX_LAYERS and all(0 < n <= MAX_WIDTH for n in p) for p in parts):
        raise UnsafePolicyError(
            f"net_arch {_brief(net_arch)} is beyond what is read here (at most {MAX_LAYERS} layers of "
            f"{MAX_WIDTH} units); {TRUST_HINT}"
        )
    critics = plain.get("n_critics", 2)
    if not (isinstance(critics, int) and 0 < critics <= MAX_CRITICS):
        raise UnsafePolicyError(f"n_critics {critics!r} is not 1 to {MAX_CRITICS}; {TRUST_HINT}")
    if algo == "ppo" and not {"n_epochs", "clip_range"} <= set(data):  # A2C's files share PPO's policy class
        raise UnsafePolicyError(f"an actor-critic policy of another algorithm than PPO (A2C?); {TRUST_HINT}")
    activation = ACTIVATIONS.get(kwargs.get("activation_fn", "<class 'torch.nn.modules.activation.ReLU'>"))
    if activation is None:
        raise UnsafePolicyError(f"activation {kwargs.get('activation_fn')!r} is not one of {_names()}; {TRUST_HINT}")
    extractor = kwargs.get("features_extractor_class", FLATTEN)
    features_kwargs = kwargs.get("features_extractor_kwargs") or {}
    if extractor in TASK_SCALING:
        features = "task_scaling"
        numbers = {"theta_ref", "span", "omega_scale", "brake", "extra"}
        ok = set(features_kwargs) <= numbers and {"theta_ref", "span", "omega_scale"} <= set(features_kwargs)
        if not ok or not all(v is None or _finite(v) for v in features_kwargs.values()):
            raise UnsafePolicyError(f"TaskScaling's arguments {features_kwargs!r} are not numbers; {TRUST_HINT}")
        scales = [features_kwargs["span"], features_kwargs["omega_scale"], features_kwargs.get("brake", 1.0)]
        if not all(v is None or v != 0 for v in scales[:1]) or not all(v is None or v > 0 for v in scales[1:]):
            # a zero span divides every error by zero: the network then sees inf and plays one action
            raise UnsafePolicyError(f"TaskScaling's scales {features_kwargs!r} are zero or negative; no policy")
        extra = features_kwargs.get("extra", 0)
        if not (isinstance(extra, int) and 0 <= extra <= 1 and int(observation["_shape"][0]) == 3 + extra):
            raise UnsafePolicyError(f"TaskScaling's extra inputs {extra!r} do not fit the observation; {TRUST_HINT}")
    elif extractor == BENCH_INPUTS:
        features = "bench"
        history = features_kwargs.get("history")
        if set(features_kwargs) != {"history", *BENCH_SCALES} or not (
            isinstance(history, int) and 2 <= history <= MAX_HISTORY
        ):
            raise UnsafePolicyError(f"BenchInputs' arguments {features_kwargs!r} are not its own; {TRUST_HINT}")
        if not all(_finite(features_kwargs[k]) and features_kwargs[k] > 0 for k in BENCH_SCALES):
            raise UnsafePolicyError(f"BenchInputs' scales {features_kwargs!r} are not all > 0; no policy")
        if int(observation["_shape"][0]) != 1 + 2 * history:
            raise UnsafePolicyError(f"BenchInputs' history {history} does not fit the observation; {TRUST_HINT}")
    elif extractor == FLATTEN and not features_kwargs:
        features = "flatten"
    else:
        raise UnsafePolicyError(f"features extractor {extractor!r} is not one read safely here; {TRUST_HINT}")
    meta = data.get("mjcyl")
    return PolicyFile(
        net_arch=tuple(net_arch) if isinstance(net_arch, list) else dict(net_arch),
        activation=activation,
        features=features,
        features_kwargs=dict(features_kwargs),
        observation_dim=int(observation["_shape"][0]),
        n_actions=_int(action.get("n")) if algo == "dqn" else 1,
        meta=meta if isinstance(meta, dict) else {},
        algo=algo,
        plain=plain,
    )


def build_q_network(spec: PolicyFile, weights: dict | None, path: Path) -> torch.nn.Module:
    """SB3's QNetwork of that shape with the file's online-network weights, for inference (without
    `weights`, as initialized)."""
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, FlattenExtractor
    from stable_baselines3.dqn.policies import QNetwork

    from mjcyl.control.features import BenchInputs, TaskScaling

    space = gym.spaces.Box(-np.inf, np.inf, (spec.observation_dim,), np.float32)
    extractor: BaseFeaturesExtractor
    if spec.features == "task_scaling":
        extractor = TaskScaling(space, **spec.features_kwargs)
    elif spec.features == "bench":
        extractor = BenchInputs(space, **spec.features_kwargs)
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
    if weights is None:
        return q_net
    try:
        q_net.load_state_dict(_online(weights), strict=True)
    except RuntimeError as error:
        raise ValueError(f"{str(path)!r}: its weights do not fit the network it describes ({error})") from None
    q_net.eval()
    q_net.requires_grad_(False)
    return q_net


def build_policy(spec: PolicyFile, weights: dict | None, path: Path) -> torch.nn.Module:
    """SB3's SAC, TD3 or PPO policy of that shape with the file's weights, for inference (without
    `weights`, as initialized)."""
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.sac.policies import SACPolicy
    from stable_baselines3.td3.policies import TD3Policy

    from mjcyl.control.features import BenchInputs, TaskScaling

    space = gym.spaces.Box(-np.inf, np.inf, (spec.observation_dim,), np.float32)
    actions = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    cls = {"sac": SACPolicy, "td3": TD3Policy, "ppo": ActorCriticPolicy}[spec.algo]
    arch = spec.net_arch
    net_arch = list(arch) if isinstance(arch, tuple) else {k: list(v) for k, v in arch.items()}
    extractor = {}
    if spec.features in ("task_scaling", "bench"):
        extractor = {
            "features_extractor_class": TaskScaling if spec.features == "task_scaling" else BenchInputs,
            "features_extractor_kwargs": dict(spec.features_kwargs),
        }
    policy = cls(
        space, actions, lambda _: 0.0, net_arch=net_arch, activation_fn=spec.activation, **extractor, **spec.plain
    )
    if weights is None:
        return policy
    try:
        policy.load_state_dict(weights, strict=True)
    except RuntimeError as error:
        raise ValueError(f"{str(path)!r}: its weights do not fit the network it describes ({error})") from None
    policy.set_training_mode(False)
    policy.requires_grad_(False)
    return policy


def _unit_box(space: dict) -> bool:
    """An SB3 `data` entry that describes Box(−1, 1, (1,)): the continuous policies' torque in τ_max."""
    box = space.get(":type:") == "<class 'gymnasium.spaces.box.Box'>" and space.get("_shape") == [1]
    return box and str(space.get("low")).strip() == "[-1.]" and str(space.get("high")).strip() == "[1.]"


def _member(archive: zipfile.ZipFile, member: str, name: str) -> bytes:
    """The member's bytes, inflated in chunks up to MAX_MEMBER_BYTES (a zip's declared sizes can lie)."""
    try:
        info = archive.getinfo(member)
    except KeyError:
        raise ValueError(f"{name} is not a stable-baselines3 policy (no {member!r} in the zip)") from None
    limit = f"{name}: its {member!r} is over {MAX_MEMBER_BYTES // 2**20} MB inflated, more than a policy can be"
    if info.file_size > MAX_MEMBER_BYTES:
        raise ValueError(limit)
    chunks, size = [], 0
    try:
        with archive.open(info) as f:
            while chunk := f.read(2**20):
                size += len(chunk)
                if size > MAX_MEMBER_BYTES:
                    raise ValueError(limit)
                chunks.append(chunk)
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, NotImplementedError, RuntimeError) as error:
        # a damaged member (CRC, inflation), or a compression or encryption zipfile cannot read
        raise ValueError(f"{name}: its {member!r} cannot be read ({type(error).__name__}: {error})") from None
    return b"".join(chunks)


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
