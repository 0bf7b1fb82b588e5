"""A trained policy for a controller board: the network as plain arrays, and from them three forms
that need neither torch nor mjcyl — ONNX, numpy alone, and one C function.

`network(model)` walks the SB3 network that the safe reader (mjcyl.control.policy_file) built and
keeps what the greedy action needs: the input features (the observation itself, or TaskScaling's
task-relative error and speed and, with its brake, the switching function), the MLP's layers
(weights, biases, activation) and the output (a DQN's argmax, TD3's and SAC's tanh, PPO's clip).
Every form computes exactly that in float32, from the reading (θ [rad], ω [rad/s], θ_ref [rad],
and the last action in τ_max for a network that takes it; a history policy's: θ_ref, its last angle
readings and its torques, mjcyl.control.features.BenchInputs) to the torque [N m]:

- ONNX (`to_onnx`): a graph of standard operators (opset 17), checked by onnx.checker, run by
  onnxruntime; outputs `action` (the DQN's index, or the torque in τ_max) and `torque` [N m];
- numpy (`to_numpy`): the arrays in an .npz and `mjcyl_policy.py`, a forward function that needs
  numpy alone (it reads the .npz with allow_pickle=False);
- C (`to_c`): a header of `static const float` arrays and `int mjcyl_policy(const float obs[],
  float *torque)` that returns the action index (a DQN; 0 otherwise) and writes the torque: no
  allocation, <math.h> only for the activations (and the switching function's tanh).

`agreement` plays each form on the same states and gives its largest difference from mjcyl's own
playing of the policy (mjcyl.control.trained.policy_actions).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mjcyl.control.features import SIGMA_FINE

ACTIVATIONS = ("relu", "tanh", "elu", "leaky_relu", "silu", "gelu", "sigmoid", "none")
_TORCH_NAMES = {
    "ReLU": "relu",
    "Tanh": "tanh",
    "ELU": "elu",
    "LeakyReLU": "leaky_relu",
    "SiLU": "silu",
    "GELU": "gelu",
    "Sigmoid": "sigmoid",
}
OUTPUTS = ("argmax", "tanh", "clip")  # DQN; TD3 and SAC (squashed); PPO (its Gaussian's mean, clipped)
LEAKY_SLOPE = 0.01  # torch's LeakyReLU default, which SB3's policy_kwargs cannot change


@dataclass(frozen=True)
class Network:
    """A policy as plain float32 arrays: `inputs` observation entries (θ, ω, θ_ref[, last action]),
    the features (`features` "raw": the observation as it is; "scaled": ((θ − center₀) / scale₀,
    ω / scale₁), with `brake` the switching function's two more, then the `extra` entries after
    θ_ref; "bench": mjcyl.control.features.BenchInputs' of the observation [θ_ref, `history` angle
    readings newest first, as many torques last first]), the layers (W (out, in), b, the activation
    after it) and the output."""

    algo: str
    inputs: int
    features: str
    center: np.ndarray  # (θ_ref, 0)
    scale: np.ndarray  # (span, ω scale)
    brake: float  # rad/s²; 0: no switching function
    extra: int
    layers: tuple[tuple[np.ndarray, np.ndarray, str], ...]
    output: str
    tau_max: float  # N m: what an action of 1 (or the DQN's +τ_max) is
    history: int = 0  # features "bench": BenchInputs' readings, and its numbers:
    bench: tuple[float, ...] = ()  # (dt [s], omega_scale [rad/s], brake_stable, brake_upright [rad/s²])

    @property
    def macs(self) -> int:
        """Multiply-accumulates of one inference (the layers'; the features add a dozen)."""
        return int(sum(w.size for w, _, _ in self.layers))

    @property
    def parameter_bytes(self) -> int:
        return int(sum(4 * (w.size + b.size) for w, b, _ in self.layers))


def network(model, tau_max: float) -> Network:
    """The Network of a policy read by mjcyl.control.policy_file.read_policy (or SB3's load)."""
    import torch
    from stable_baselines3.common.torch_layers import FlattenExtractor

    from mjcyl.control.features import BenchInputs, TaskScaling

    if hasattr(model, "q_net"):
        algo, extractor = "dqn", model.q_net.features_extractor
        layers, output = _sequential(model.q_net.q_net), "argmax"
    else:
        policy = model.policy
        name = type(policy).__name__
        if getattr(policy, "use_sde", False):
            raise ValueError("a gSDE policy (use_sde) is not exported: its action is not a plain MLP's")
        if name == "TD3Policy":
            algo, extractor, output = "td3", policy.actor.features_extractor, "tanh"
            layers = _sequential(policy.actor.mu)
            if layers[-1][2] != "tanh":
                raise ValueError("a TD3 actor ends in tanh; this one does not")
            layers[-1] = (*layers[-1][:2], "none")  # the tanh is the output's
        elif name == "SACPolicy":
            algo, extractor, output = "sac", policy.actor.features_extractor, "tanh"
            layers = _sequential(policy.actor.latent_pi) + _sequential(torch.nn.Sequential(policy.actor.mu))
        elif name == "ActorCriticPolicy":
            algo, output = "ppo", "clip"
            extractor = policy.features_extractor if policy.share_features_extractor else policy.pi_features_extractor
            layers = _sequential(policy.mlp_extractor.policy_net) + _sequential(torch.nn.Sequential(policy.action_net))
        else:
            raise ValueError(f"no export for a {name}")
    inputs = int(np.prod(extractor._observation_space.shape))
    if isinstance(extractor, TaskScaling):
        features = "scaled"
        center, scale = (extractor.center.numpy().copy(), extractor.scale.numpy().copy())
        brake, extra = float(extractor.brake or 0.0), extractor.extra
    elif isinstance(extractor, FlattenExtractor):
        features, center, scale, brake, extra = "raw", np.zeros(2, np.float32), np.ones(2, np.float32), 0.0, 0
    elif isinstance(extractor, BenchInputs):
        numbers = (extractor.dt, extractor.omega_scale, extractor.brake_stable, extractor.brake_upright)
        return Network(
            algo, inputs, "bench", np.zeros(2, np.float32), np.ones(2, np.float32), 0.0, 0, tuple(layers), output,
            float(tau_max), extractor.history, tuple(float(v) for v in numbers),
        )  # fmt: skip
    else:
        raise ValueError(f"no export for the features {type(extractor).__name__}")
    return Network(algo, inputs, features, center, scale, brake, extra, tuple(layers), output, float(tau_max))


def _sequential(module) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """(W, b, activation) of a Sequential of Linear layers, each followed by at most one activation."""
    import torch

    layers: list[tuple[np.ndarray, np.ndarray, str]] = []
    for part in module:
        if isinstance(part, torch.nn.Linear):
            bias = part.bias.detach().numpy() if part.bias is not None else np.zeros(part.out_features, np.float32)
            layers.append((part.weight.detach().numpy().astype(np.float32), bias.astype(np.float32), "none"))
        elif type(part).__name__ in _TORCH_NAMES and layers and layers[-1][2] == "none":
            if isinstance(part, torch.nn.LeakyReLU) and part.negative_slope != LEAKY_SLOPE:
                raise ValueError(f"a LeakyReLU of slope {part.negative_slope} is not exported (only {LEAKY_SLOPE})")
            layers[-1] = (*layers[-1][:2], _TORCH_NAMES[type(part).__name__])
        else:
            raise ValueError(f"no export for a {type(part).__name__} in the network")
    return layers


# -- the reference: the Network in numpy, float32 as torch computes it --------------------------------
def features(net: Network, obs: np.ndarray) -> np.ndarray:
    obs = np.asarray(obs, dtype=np.float32).reshape(-1, net.inputs)
    if net.features == "raw":
        return obs
    if net.features == "bench":
        return bench_features(obs, net.history, *net.bench)
    x = obs[:, :2] - net.center
    parts = [x / net.scale]
    if net.brake:
        e, omega = x[:, :1], x[:, 1:]
        sigma = e + omega * np.abs(omega) / np.float32(2.0 * net.brake)
        parts += [sigma / net.scale[0], np.tanh(sigma / np.float32(SIGMA_FINE))]
    if net.extra:
        parts.append(obs[:, 3 : 3 + net.extra])
    return np.concatenate(parts, axis=1) if len(parts) > 1 else parts[0]


def bench_features(
    obs: np.ndarray, history: int, dt: float, omega_scale: float, brake_stable: float, brake_upright: float
) -> np.ndarray:
    """BenchInputs' features in float32, operation for operation as torch computes them."""
    f = np.float32
    h = history
    theta_ref, theta, commands = obs[:, :1], obs[:, 1 : 1 + h], obs[:, 1 + h :]
    e = theta[:, :1] - theta_ref
    speeds = (theta[:, :-1] - theta[:, 1:]) / f(dt * omega_scale)
    kind = np.cos(f(2.0) * theta_ref)
    brake = np.where(kind > 0, f(brake_stable), f(brake_upright))
    omega = speeds[:, :1] * f(omega_scale)
    sigma = e + omega * np.abs(omega) / (f(2.0) * brake)
    parts = [
        e / f(np.pi),
        np.tanh(e / f(SIGMA_FINE)),
        np.sin(f(2.0) * theta[:, :1]),
        np.cos(f(2.0) * theta[:, :1]),
        kind,
        speeds,
        sigma / f(np.pi),
        np.tanh(sigma / f(SIGMA_FINE)),
        commands,
    ]
    return np.concatenate(parts, axis=1).astype(np.float32)


def activation(name: str, x: np.ndarray) -> np.ndarray:
    if name == "relu":
        return np.maximum(x, np.float32(0.0))
    if name == "tanh":
        return np.tanh(x)
    if name == "elu":
        return np.where(x > 0, x, np.expm1(x)).astype(np.float32)
    if name == "leaky_relu":
        return np.where(x > 0, x, np.float32(LEAKY_SLOPE) * x).astype(np.float32)
    if name == "sigmoid":
        return (np.float32(1.0) / (np.float32(1.0) + np.exp(-x))).astype(np.float32)
    if name == "silu":
        return (x / (np.float32(1.0) + np.exp(-x))).astype(np.float32)
    if name == "gelu":
        from math import erf, sqrt

        return (0.5 * x * (1.0 + np.vectorize(erf)(x / sqrt(2.0)))).astype(np.float32)
    return x


def forward(net: Network, obs: np.ndarray) -> np.ndarray:
    """The actions for a batch of observations (n, inputs): a DQN's indices 0/1/2, else the torque in
    τ_max, in [−1, 1]."""
    x = features(net, obs)
    for w, b, act in net.layers:
        x = activation(act, (x @ w.T + b).astype(np.float32))
    if net.output == "argmax":
        return np.argmax(x, axis=1)
    if net.output == "tanh":
        return np.tanh(x).reshape(-1)
    return np.clip(x, -1.0, 1.0).reshape(-1)


def torques(net: Network, actions: np.ndarray) -> np.ndarray:
    """N m: a DQN's indices as −τ_max, 0, +τ_max; the others' actions times τ_max."""
    if net.output == "argmax":
        return (np.asarray(actions) - 1.0) * net.tau_max
    return np.asarray(actions, dtype=np.float64) * net.tau_max


# -- ONNX --------------------------------------------------------------------------------------------
def to_onnx(net: Network, path: Path) -> Path:
    """The network as an ONNX model at `path` (checked by onnx.checker)."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    nodes, inits = [], []

    def const(name: str, value) -> str:
        inits.append(numpy_helper.from_array(np.asarray(value, dtype=np.float32), name))
        return name

    def node(op: str, inputs: list[str], output: str, **attrs) -> str:
        nodes.append(helper.make_node(op, inputs, [output], **attrs))
        return output

    def int64(name: str, values) -> str:
        inits.append(numpy_helper.from_array(np.asarray(values, dtype=np.int64), name))
        return name

    x = "obs"
    if net.features == "scaled":
        head = node("Slice", ["obs", int64("s0", [0]), int64("s2", [2]), int64("ax1", [1])], "head")
        centred = node("Sub", [head, const("center", net.center)], "centred")
        parts = [node("Div", [centred, const("scale", net.scale)], "scaled")]
        if net.brake:
            e = node("Slice", [centred, int64("e0", [0]), int64("e1", [1]), int64("ax1b", [1])], "e")
            speed = node("Slice", [centred, int64("w1", [1]), int64("w2", [2]), int64("ax1c", [1])], "w")
            ww = node("Mul", [speed, node("Abs", [speed], "abs_w")], "w_abs_w")
            sigma = node("Add", [e, node("Div", [ww, const("two_brake", 2.0 * net.brake)], "braking")], "sigma")
            parts.append(node("Div", [sigma, const("span", net.scale[0])], "sigma_span"))
            parts.append(node("Tanh", [node("Div", [sigma, const("fine", SIGMA_FINE)], "sigma_fine")], "switch"))
        if net.extra:
            parts.append(
                node("Slice", ["obs", int64("x3", [3]), int64("x4", [3 + net.extra]), int64("ax1d", [1])], "extra")
            )
        x = node("Concat", parts, "features", axis=1) if len(parts) > 1 else parts[0]
    elif net.features == "bench":
        x = _onnx_bench(node, const, int64, net)
    for i, (w, b, act) in enumerate(net.layers):
        x = node("Gemm", [x, const(f"W{i}", w), const(f"b{i}", b)], f"linear{i}", transB=1)
        x = _onnx_activation(node, const, act, x, f"act{i}")
    if net.output == "argmax":
        action = node("ArgMax", [x], "action", axis=1, keepdims=0)
        index = node("Cast", [action], "action_f", to=TensorProto.FLOAT)
        level = node("Sub", [index, const("one", 1.0)], "level")
        node("Mul", [level, const("tau_max", net.tau_max)], "torque")
        action_type = TensorProto.INT64
    else:
        squashed = (
            node("Tanh", [x], "squashed")
            if net.output == "tanh"
            else node("Clip", [x, const("lo", -1.0), const("hi", 1.0)], "squashed")
        )
        node("Reshape", [squashed, int64("flat", [-1])], "action")
        node("Mul", ["action", const("tau_max", net.tau_max)], "torque")
        action_type = TensorProto.FLOAT
    graph = helper.make_graph(
        nodes,
        f"mjcyl_{net.algo}",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["n", net.inputs])],
        [
            helper.make_tensor_value_info("action", action_type, ["n"]),
            helper.make_tensor_value_info("torque", TensorProto.FLOAT, ["n"]),
        ],
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="mjcyl")
    model.ir_version = 8  # what onnxruntime of the last years reads
    onnx.checker.check_model(model, full_check=True)
    from mjcyl.files import write_atomic

    return write_atomic(Path(path), lambda f: f.write(model.SerializeToString()))


def _onnx_bench(node, const, int64, net: Network) -> str:
    """BenchInputs' features as ONNX nodes on "obs" (the numpy reference's operations, in order)."""
    h = net.history
    dt, omega_scale, brake_stable, brake_upright = net.bench

    def columns(lo: int, hi: int, name: str, source: str = "obs") -> str:
        bounds = [int64(f"{name}_lo", [lo]), int64(f"{name}_hi", [hi]), int64(f"{name}_ax", [1])]
        return node("Slice", [source, *bounds], name)

    theta_ref, newest, commands = columns(0, 1, "theta_ref"), columns(1, 2, "newest"), columns(1 + h, 1 + 2 * h, "cmd")
    steps = node("Sub", [columns(1, h, "recent"), columns(2, 1 + h, "older")], "steps")
    e = node("Sub", [newest, theta_ref], "e")
    speeds = node("Div", [steps, const("dt_scale", dt * omega_scale)], "speeds")
    kind = node("Cos", [node("Mul", [const("two", 2.0), theta_ref], "two_ref")], "kind")
    stable = node("Greater", [kind, const("zero", 0.0)], "stable")
    brake = node("Where", [stable, const("brake_stable", brake_stable), const("brake_up", brake_upright)], "brake")
    omega = node("Mul", [columns(0, 1, "first_speed", speeds), const("omega_scale", omega_scale)], "omega_hat")
    swing = node("Mul", [omega, node("Abs", [omega], "abs_omega")], "omega_abs")
    braking = node("Div", [swing, node("Mul", [const("two_b", 2.0), brake], "two_brake")], "braking")
    sigma = node("Add", [e, braking], "sigma")
    double = node("Mul", [const("two_t", 2.0), newest], "two_theta")
    parts = [
        node("Div", [e, const("pi", np.pi)], "e_pi"),
        node("Tanh", [node("Div", [e, const("fine", SIGMA_FINE)], "e_fine")], "e_tanh"),
        node("Sin", [double], "sin2"),
        node("Cos", [double], "cos2"),
        kind,
        speeds,
        node("Div", [sigma, const("pi_s", np.pi)], "sigma_pi"),
        node("Tanh", [node("Div", [sigma, const("fine_s", SIGMA_FINE)], "sigma_fine")], "switch"),
        commands,
    ]
    return node("Concat", parts, "features", axis=1)


def _onnx_activation(node, const, act: str, x: str, name: str) -> str:
    if act == "none":
        return x
    simple = {"relu": "Relu", "tanh": "Tanh", "elu": "Elu", "sigmoid": "Sigmoid"}
    if act in simple:
        return node(simple[act], [x], name)
    if act == "leaky_relu":
        return node("LeakyRelu", [x], name, alpha=LEAKY_SLOPE)
    if act == "silu":
        return node("Mul", [x, node("Sigmoid", [x], f"{name}_sigmoid")], name)
    # gelu: x Φ(x) = 0.5 x (1 + erf(x / √2)), torch's exact form
    erf = node("Erf", [node("Div", [x, const(f"{name}_sqrt2", np.sqrt(2.0))], f"{name}_z")], f"{name}_erf")
    half = node("Mul", [x, const(f"{name}_half", 0.5)], f"{name}_hx")
    return node("Mul", [half, node("Add", [erf, const(f"{name}_one", 1.0)], f"{name}_1erf")], name)


def run_onnx(path: Path, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(action, torque) of the ONNX model at `path` for a batch of observations, by onnxruntime."""
    import onnxruntime

    session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    action, torque = session.run(["action", "torque"], {"obs": np.asarray(obs, dtype=np.float32)})
    return action, torque


# -- numpy alone ---------------------------------------------------------------------------------------
def to_numpy(net: Network, folder: Path, stem: str) -> tuple[Path, Path]:
    """`stem`.npz (the arrays, no pickle) and mjcyl_policy.py (its forward function) in `folder`."""
    from mjcyl.files import write_atomic

    arrays: dict[str, np.ndarray] = {
        "meta": np.array(
            json.dumps(
                {
                    k: getattr(net, k)
                    for k in ("algo", "inputs", "features", "brake", "extra", "output", "tau_max", "history", "bench")
                }
            )
        ),
        "center": net.center,
        "scale": net.scale,
        "activations": np.array([act for _, _, act in net.layers]),
        "sigma_fine": np.float32(SIGMA_FINE),
    }
    for i, (w, b, _) in enumerate(net.layers):
        arrays[f"W{i}"], arrays[f"b{i}"] = w, b
    folder.mkdir(parents=True, exist_ok=True)
    npz = write_atomic(folder / f"{stem}.npz", lambda f: np.savez(f, **arrays))  # type: ignore[arg-type]
    module = write_atomic(folder / "mjcyl_policy.py", lambda f: f.write(NUMPY_MODULE.encode()))
    return npz, module


NUMPY_MODULE = '''"""A policy exported by `mjcyl export --format numpy`: numpy alone plays it.

    from mjcyl_policy import Policy
    policy = Policy("h2v-td3.npz")
    torque = policy(theta, omega, theta_ref)  # N m (a DQN's: -tau_max, 0 or +tau_max)

A network that takes its last action as an input (4 inputs) takes it as `last` (in tau_max). A
history policy (features "bench") is given its whole observation, which its caller keeps:
policy.actions([[theta_ref, theta_0, ..., theta_(H-1), a_1, ..., a_H]]), the angle readings newest
first and its torques (in tau_max) last first.
"""

import json
import math

import numpy as np


class Policy:
    def __init__(self, path):
        with np.load(path, allow_pickle=False) as f:
            self.meta = json.loads(str(f["meta"]))
            self.center, self.scale, self.fine = f["center"], f["scale"], f["sigma_fine"]
            acts = [str(a) for a in f["activations"]]
            self.layers = [(f[f"W{i}"], f[f"b{i}"], a) for i, a in enumerate(acts)]

    def actions(self, obs):
        """Actions for a batch (n, inputs) of float32 observations: indices, or the torque in tau_max."""
        m = self.meta
        x = np.asarray(obs, dtype=np.float32).reshape(-1, m["inputs"])
        if m["features"] == "bench":
            x = _bench(x, self.fine, m["history"], *m["bench"])
        if m["features"] == "scaled":
            obs, d = x, x[:, :2] - self.center
            parts = [d / self.scale]
            if m["brake"]:
                sigma = d[:, :1] + d[:, 1:] * np.abs(d[:, 1:]) / np.float32(2.0 * m["brake"])
                parts += [sigma / self.scale[0], np.tanh(sigma / self.fine)]
            if m["extra"]:
                parts.append(obs[:, 3 : 3 + m["extra"]])
            x = np.concatenate(parts, axis=1)
        for w, b, act in self.layers:
            x = _activation(act, (x @ w.T + b).astype(np.float32))
        if m["output"] == "argmax":
            return np.argmax(x, axis=1)
        return (np.tanh(x) if m["output"] == "tanh" else np.clip(x, -1.0, 1.0)).reshape(-1)

    def __call__(self, theta, omega, theta_ref, last=None):
        """The torque [N m] for one reading."""
        row = [theta, omega, theta_ref] + ([] if last is None else [last])
        action = self.actions(np.array([row], dtype=np.float32))[0]
        level = action - 1.0 if self.meta["output"] == "argmax" else float(action)
        return level * self.meta["tau_max"]


def _bench(obs, fine, h, dt, omega_scale, brake_stable, brake_upright):
    """mjcyl.control.features.BenchInputs' features, in float32 as torch computes them."""
    f = np.float32
    theta_ref, theta, commands = obs[:, :1], obs[:, 1 : 1 + h], obs[:, 1 + h :]
    e = theta[:, :1] - theta_ref
    speeds = (theta[:, :-1] - theta[:, 1:]) / f(dt * omega_scale)
    kind = np.cos(f(2.0) * theta_ref)
    brake = np.where(kind > 0, f(brake_stable), f(brake_upright))
    omega = speeds[:, :1] * f(omega_scale)
    sigma = e + omega * np.abs(omega) / (f(2.0) * brake)
    double = f(2.0) * theta[:, :1]
    parts = [e / f(math.pi), np.tanh(e / fine), np.sin(double), np.cos(double), kind, speeds,
             sigma / f(math.pi), np.tanh(sigma / fine), commands]
    return np.concatenate(parts, axis=1).astype(np.float32)


def _activation(name, x):
    one, zero = np.float32(1.0), np.float32(0.0)
    if name == "relu":
        return np.maximum(x, zero)
    if name == "tanh":
        return np.tanh(x)
    if name == "elu":
        return np.where(x > 0, x, np.expm1(x)).astype(np.float32)
    if name == "leaky_relu":
        return np.where(x > 0, x, np.float32(0.01) * x).astype(np.float32)
    if name == "sigmoid":
        return (one / (one + np.exp(-x))).astype(np.float32)
    if name == "silu":
        return (x / (one + np.exp(-x))).astype(np.float32)
    if name == "gelu":
        return (0.5 * x * (1.0 + np.vectorize(math.erf)(x / math.sqrt(2.0)))).astype(np.float32)
    return x
'''


# -- C ---------------------------------------------------------------------------------------------------
def to_c(net: Network, path: Path) -> Path:
    """A C header at `path`: the weights as static const float arrays and mjcyl_policy()."""
    from mjcyl.files import write_atomic

    n_features = net.layers[0][0].shape[1]
    width = max(n_features, *(w.shape[0] for w, _, _ in net.layers))
    if net.features == "bench":
        h = net.history
        reading = f"theta_ref [rad], the last {h} angle readings [rad] newest first, the last {h} torques [tau_max]"
    else:
        reading = "theta [rad], omega [rad/s], theta_ref [rad]" + (", last action [tau_max]" if net.inputs == 4 else "")
    lines = [
        f"/* mjcyl policy ({net.algo}), exported by mjcyl export --format c: {net.macs} multiply-accumulates,",
        f"   {net.parameter_bytes} bytes of weights. obs = {{{reading}}}. */",
        "#ifndef MJCYL_POLICY_H",
        "#define MJCYL_POLICY_H",
        "#include <math.h>",
        "",
        f"#define MJCYL_POLICY_INPUTS {net.inputs}",
        f"#define MJCYL_POLICY_TAU_MAX {_float(net.tau_max)}",
        "",
    ]
    for i, (w, b, _) in enumerate(net.layers):
        rows = ",\n  ".join("{" + ", ".join(_float(v) for v in row) + "}" for row in w)
        lines.append(f"static const float mjcyl_W{i}[{w.shape[0]}][{w.shape[1]}] = {{\n  {rows}\n}};")
        lines.append(f"static const float mjcyl_b{i}[{b.size}] = {{{', '.join(_float(v) for v in b)}}};")
    lines += [
        "",
        "static float mjcyl_act(int kind, float x) {",
        "  switch (kind) {",
        "    case 1: return x > 0.0f ? x : 0.0f;",
        "    case 2: return tanhf(x);",
        "    case 3: return x > 0.0f ? x : expm1f(x);",
        f"    case 4: return x > 0.0f ? x : {_float(LEAKY_SLOPE)} * x;",
        "    case 5: return x / (1.0f + expf(-x));",
        "    case 6: return 0.5f * x * (1.0f + erff(x / 1.41421356f));",
        "    case 7: return 1.0f / (1.0f + expf(-x));",
        "    default: return x;",
        "  }",
        "}",
        "",
        "/* The action index (a DQN: 0, 1, 2 for -tau_max, 0, +tau_max; 0 otherwise); *torque in N m. */",
        "static int mjcyl_policy(const float obs[MJCYL_POLICY_INPUTS], float *torque) {",
        f"  float a[{width}], b[{width}];",
        "  int i, j, n;",
    ]
    if net.features == "scaled":
        c, s = net.center, net.scale
        lines += [
            f"  float e = obs[0] - {_float(c[0])}, w = obs[1] - {_float(c[1])};",
            f"  a[0] = e / {_float(s[0])};",
            f"  a[1] = w / {_float(s[1])};",
        ]
        k = 2
        if net.brake:
            lines += [
                f"  float sigma = e + w * fabsf(w) / {_float(2.0 * net.brake)};",
                f"  a[2] = sigma / {_float(s[0])};",
                f"  a[3] = tanhf(sigma / {_float(SIGMA_FINE)});",
            ]
            k = 4
        for j in range(net.extra):
            lines.append(f"  a[{k + j}] = obs[{3 + j}];")
    elif net.features == "bench":
        lines += _c_bench(net)
    else:
        lines.append(f"  for (i = 0; i < {n_features}; i++) a[i] = obs[i];")
    kinds = {name: i for i, name in enumerate(("none", "relu", "tanh", "elu", "leaky_relu", "silu", "gelu", "sigmoid"))}
    source, target = "a", "b"
    for i, (w, _, act) in enumerate(net.layers):
        lines += [
            f"  n = {w.shape[0]};",
            "  for (i = 0; i < n; i++) {",
            f"    float sum = mjcyl_b{i}[i];",
            f"    for (j = 0; j < {w.shape[1]}; j++) sum += mjcyl_W{i}[i][j] * {source}[j];",
            f"    {target}[i] = mjcyl_act({kinds[act]}, sum);",
            "  }",
        ]
        source, target = target, source
    if net.output == "argmax":
        lines += [
            "  j = 0;",
            f"  for (i = 1; i < {net.layers[-1][0].shape[0]}; i++) if ({source}[i] > {source}[j]) j = i;",
            "  *torque = (float)(j - 1) * MJCYL_POLICY_TAU_MAX;",
            "  return j;",
        ]
    else:
        squash = f"tanhf({source}[0])" if net.output == "tanh" else f"fminf(1.0f, fmaxf(-1.0f, {source}[0]))"
        lines += [f"  *torque = {squash} * MJCYL_POLICY_TAU_MAX;", "  return 0;"]
    lines += ["}", "", "#endif", ""]
    return write_atomic(Path(path), lambda f: f.write("\n".join(lines).encode()))


def _c_bench(net: Network) -> list[str]:
    """BenchInputs' features into a[], in the numpy reference's float32 operations."""
    h = net.history
    dt, omega_scale, brake_stable, brake_upright = net.bench
    per_step, pi, fine = _float(dt * omega_scale), _float(np.pi), _float(SIGMA_FINE)
    return [
        "  float e = obs[1] - obs[0];",
        "  float kind = cosf(2.0f * obs[0]);",
        f"  float brake = kind > 0.0f ? {_float(brake_stable)} : {_float(brake_upright)};",
        f"  float w = ((obs[1] - obs[2]) / {per_step}) * {_float(omega_scale)};",
        "  float sigma = e + w * fabsf(w) / (2.0f * brake);",
        f"  a[0] = e / {pi};",
        f"  a[1] = tanhf(e / {fine});",
        "  a[2] = sinf(2.0f * obs[1]);",
        "  a[3] = cosf(2.0f * obs[1]);",
        "  a[4] = kind;",
        f"  for (i = 0; i < {h - 1}; i++) a[5 + i] = (obs[1 + i] - obs[2 + i]) / {per_step};",
        f"  a[{4 + h}] = sigma / {pi};",
        f"  a[{5 + h}] = tanhf(sigma / {fine});",
        f"  for (i = 0; i < {h}; i++) a[{6 + h} + i] = obs[{1 + h} + i];",
    ]


def _float(value: float) -> str:
    """A float32 as a C literal that reads back to the same float."""
    text = f"{float(np.float32(value)):.9g}"
    return (text if any(c in text for c in ".e") else f"{text}.0") + "f"


# -- agreement -------------------------------------------------------------------------------------------
STATES = 10_000  # states each form is checked on


def check_states(net: Network, theta0: float, theta_ref: float, speed: float, n: int = STATES, seed: int = 0):
    """n observations a policy meets on its task: θ over the span and a quarter turn either side, ω
    within ±speed [rad/s], θ_ref the task's, and a last action of −1, 0 or +1 where it takes one; a
    history policy's readings are those of that θ and ω over its history (with the lab's 2 mrad of
    noise each), its torques anywhere in [−1, 1]."""
    rng = np.random.default_rng(seed)
    low, high = min(theta0, theta_ref) - np.pi / 2, max(theta0, theta_ref) + np.pi / 2
    if net.features == "bench":
        h, dt = net.history, net.bench[0]
        theta, omega = rng.uniform(low, high, (n, 1)), rng.uniform(-speed, speed, (n, 1))
        readings = theta - omega * dt * np.arange(h) + rng.normal(0.0, 2e-3, (n, h))
        return np.hstack([np.full((n, 1), theta_ref), readings, rng.uniform(-1, 1, (n, h))]).astype(np.float32)
    columns = [rng.uniform(low, high, n), rng.uniform(-speed, speed, n), np.full(n, theta_ref)]
    if net.inputs == 4:
        columns.append(rng.choice([-1.0, 0.0, 1.0], n))
    return np.column_stack(columns).astype(np.float32)


def runner(form: str, net: Network, path: Path):
    """The written form, ready to play: a function from a batch of observations to its actions (a
    DQN's indices, else the torque in τ_max)."""
    if form == "onnx":
        import onnxruntime

        session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        return lambda obs: session.run(["action"], {"obs": np.asarray(obs, dtype=np.float32)})[0]
    if form == "numpy":
        return _numpy_module(path.parent).Policy(path).actions
    return CLibrary(path, net).actions


def latency(play, obs: np.ndarray, calls: int = 2000) -> float:
    """µs per inference of one observation at a time, the median of `calls` timed calls."""
    import time

    rows = [obs[i : i + 1] for i in range(min(calls, len(obs)))]
    times = []
    for row in rows:
        start = time.perf_counter()
        play(row)
        times.append(time.perf_counter() - start)
    return 1e6 * float(np.median(times))


def _numpy_module(folder: Path):
    import importlib.util

    spec = importlib.util.spec_from_file_location("mjcyl_policy", folder / "mjcyl_policy.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class NoCompiler(RuntimeError):
    """No C compiler on the path: the C form is written but cannot be checked here."""


class CLibrary:
    """The C header compiled by the system's compiler into a shared library, called through ctypes."""

    def __init__(self, header: Path, net: Network) -> None:
        import ctypes
        import shutil
        import subprocess
        import tempfile

        compiler = shutil.which("cc") or shutil.which("gcc")
        if compiler is None:
            raise NoCompiler("no C compiler (cc or gcc) on the path to check the C form with")
        self.folder = Path(tempfile.mkdtemp(prefix="mjcyl-c-"))
        source = self.folder / "call.c"
        source.write_text(
            f'#include "{Path(header).resolve()}"\n'
            "int mjcyl_call(const float *obs, float *torque) { return mjcyl_policy(obs, torque); }\n"
        )
        library = self.folder / "policy.so"  # a fresh name: ctypes keeps a loaded library by its path
        subprocess.run([compiler, "-O2", "-shared", "-fPIC", "-o", str(library), str(source), "-lm"], check=True)
        self.lib = ctypes.CDLL(str(library))
        self.lib.mjcyl_call.restype = ctypes.c_int
        self.net, self.ctypes = net, ctypes

    def __call__(self, obs: np.ndarray) -> tuple[int, float]:
        row = (self.ctypes.c_float * self.net.inputs)(*np.asarray(obs, dtype=np.float32).reshape(-1))
        torque = self.ctypes.c_float()
        action = self.lib.mjcyl_call(row, self.ctypes.byref(torque))
        return int(action), float(torque.value)

    def actions(self, obs: np.ndarray) -> np.ndarray:
        calls = [self(row) for row in np.asarray(obs, dtype=np.float32)]
        if self.net.output == "argmax":
            return np.array([action for action, _ in calls])
        return np.array([torque / self.net.tau_max for _, torque in calls], dtype=np.float32)

    def close(self) -> None:
        import shutil

        shutil.rmtree(self.folder, ignore_errors=True)


def difference(net: Network, mine: np.ndarray, reference: np.ndarray) -> float:
    """A DQN's: how many actions differ; the others': the largest |Δ| in τ_max."""
    if net.output == "argmax":
        return float(np.count_nonzero(np.asarray(mine) != np.asarray(reference)))
    return float(np.max(np.abs(np.asarray(mine, dtype=np.float64) - np.asarray(reference, dtype=np.float64))))
