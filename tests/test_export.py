"""mjcyl export: each form (ONNX, numpy alone, C compiled by the system's compiler) against mjcyl's own
playing of the policy, on states and in whole episodes, and what it refuses."""

import fractions
import io
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from mjcyl import export
from mjcyl.cli import main
from mjcyl.control import Controller, Reading
from mjcyl.control.policy_file import read_policy
from mjcyl.control.shipped import shipped_policy
from mjcyl.control.trained import load_policy, policy_actions
from mjcyl.env import EllipticCylinderEnv
from mjcyl.lab import NOMINAL
from mjcyl.rollout import rollout
from mjcyl.tasks import TASKS

TAU_MAX = NOMINAL.tau_max
# float32 alone: torch's own actions differ from float64 arithmetic's by up to 1.6e-6 τ_max on the
# TD3 actors' states (256 x 256: sums of 256 products each), so two float32 orders of summation can
# differ by about twice that
CONTINUOUS_GAP = 4e-6


def assert_forms_agree(net: export.Network, reference: np.ndarray, obs: np.ndarray, folder: Path, stem: str) -> None:
    """Each form written and played on obs: a DQN's every action, the others' torques to CONTINUOUS_GAP."""
    written = {
        "onnx": export.to_onnx(net, folder / f"{stem}.onnx"),
        "numpy": export.to_numpy(net, folder, stem)[0],
        "c": export.to_c(net, folder / f"{stem}.h"),
    }
    for form, path in written.items():
        mine = export.runner(form, net, path)(obs)
        if net.output == "argmax":
            assert np.array_equal(mine, reference), form
        else:
            assert np.max(np.abs(mine - reference)) < CONTINUOUS_GAP, form


@pytest.mark.parametrize(("task", "variant"), [("h2v", None), ("v2v", "td3"), ("h2h", "robust")])
def test_each_form_plays_a_shipped_policy_as_mjcyl_does(tmp_path, task, variant):
    model = read_policy(shipped_policy(task, variant))
    net = export.network(model, TAU_MAX)
    obs = export.check_states(net, TASKS[task].theta0, TASKS[task].theta_ref, 16.6)
    reference = policy_actions(model, obs)
    assert net.inputs == (4 if variant == "robust" else 3)  # the robust DQN takes its last action
    assert_forms_agree(net, reference, obs, tmp_path, task)
    if net.output != "argmax":  # the states reach saturation and the hold both
        assert np.max(np.abs(reference)) > 0.9 and np.min(np.abs(reference)) < 0.05
    onnx_torque = export.run_onnx(tmp_path / f"{task}.onnx", obs)[1]
    assert onnx_torque == pytest.approx(export.torques(net, reference), abs=CONTINUOUS_GAP * TAU_MAX)


def saved(tmp_path: Path, algo: str, activation) -> Path:
    """An untrained SB3 policy of `algo` with small layers of `activation`, saved as a file is."""
    import stable_baselines3

    env = EllipticCylinderEnv(task="h2v", backend="analytic", action_type="discrete" if algo == "dqn" else "continuous")
    kwargs = {"net_arch": [24, 16], "activation_fn": activation}
    cls = getattr(stable_baselines3, algo.upper())
    extra = {"learning_starts": 0, "buffer_size": 10} if algo != "ppo" else {"n_steps": 8, "batch_size": 8}
    model = cls("MlpPolicy", env, policy_kwargs=kwargs, seed=3, device="cpu", **extra)
    path = tmp_path / f"{algo}.zip"
    model.save(path, exclude=["replay_buffer"])
    return path


@pytest.mark.parametrize(
    ("algo", "activation"),
    [
        ("sac", torch.nn.SiLU),
        ("ppo", torch.nn.GELU),
        ("dqn", torch.nn.ELU),
        ("dqn", torch.nn.LeakyReLU),
        ("dqn", torch.nn.Sigmoid),
        ("td3", torch.nn.Tanh),
    ],
)
def test_every_algorithm_and_activation_exports(tmp_path, algo, activation):
    model = read_policy(saved(tmp_path, algo, activation))
    net = export.network(model, TAU_MAX)
    obs = export.check_states(net, 0.0, math.pi / 2, 16.6, n=2000)
    assert_forms_agree(net, policy_actions(model, obs), obs, tmp_path, algo)


class Exported(Controller):
    """A controller from outside mjcyl that plays an exported form: the reading in, the action out."""

    action_type = "discrete"

    def __init__(self, play, theta_ref: float) -> None:
        self.play, self.theta_ref = play, theta_ref

    def act(self, r: Reading) -> int:
        return int(self.play(np.array([[r.theta, r.omega, self.theta_ref]], dtype=np.float32))[0])


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_the_c_form_in_the_loop_plays_the_episode_mjcyl_plays(tmp_path, backend):
    """The same episode, to the step where two of the DQN's Q-values tie within float32's rounding
    (another order of summation picks the other one): from there its bang-bang hold chatters in
    another pattern, and the episode's ISE, settling and band stay what they were."""
    model = read_policy(shipped_policy("h2v"))
    net = export.network(model, TAU_MAX)
    play = export.runner("c", net, export.to_c(net, tmp_path / "h2v.h"))
    env = EllipticCylinderEnv(task="h2v", backend=backend, action_type="discrete")
    ours = rollout(env, load_policy(shipped_policy("h2v"), "h2v", env.theta_ref))
    exported = rollout(env, Exported(play, env.theta_ref))
    differ = np.flatnonzero(ours.tau != exported.tau)
    if differ.size:
        k = differ[0]
        state = np.array([[ours.theta[k], ours.omega[k], env.theta_ref]], dtype=np.float32)
        with torch.no_grad():
            q = np.sort(model.q_net(torch.as_tensor(state)).numpy()[0])
        assert q[-1] - q[-2] < 1e-6 * abs(q[-1]) + 1e-6  # a tie in float32, and only that
        assert np.array_equal(ours.theta[: k + 1], exported.theta[: k + 1])
    a, b = ours.metrics(), exported.metrics()
    assert b["ise"] == pytest.approx(a["ise"], rel=1e-5) and b["itse"] == pytest.approx(a["itse"], rel=1e-3)
    assert b["settling_time"] == a["settling_time"] and abs(b["error_band"] - a["error_band"]) < 5e-4


def test_export_from_the_cli_and_what_it_refuses(tmp_path, capsys):
    assert (
        main(["export", "--controller", "td3", "--task", "v2h", "--format", "c", "numpy", "--out", str(tmp_path)]) == 0
    )
    out = capsys.readouterr().out
    assert "v2h-td3.h" in out and "v2h-td3.npz" in out and "multiply-accumulates" in out
    assert (tmp_path / "mjcyl_policy.py").is_file() and not (tmp_path / "v2h-td3.onnx").exists()
    header = (tmp_path / "v2h-td3.h").read_text()
    assert "static int mjcyl_policy(const float obs[MJCYL_POLICY_INPUTS], float *torque)" in header
    assert "malloc" not in header

    unsafe = tmp_path / "unsafe.zip"  # weights that hold an object, not only tensors: the safe reader refuses
    with zipfile.ZipFile(shipped_policy("h2v")) as old, zipfile.ZipFile(unsafe, "w") as new:
        for name in old.namelist():
            content = old.read(name)
            if name == "policy.pth":
                state = torch.load(io.BytesIO(content), weights_only=True)
                state["note"] = fractions.Fraction(1, 3)
                buffer = io.BytesIO()
                torch.save(state, buffer)
                content = buffer.getvalue()
            new.writestr(name, content)
    assert main(["export", "--controller", "dqn", "--policy", str(unsafe), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "policy.pth holds more than plain weights" in err and "--trust-policy" not in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "x").exists()  # refused before any folder
    assert main(["export", "--controller", "td3", "--policy", str(shipped_policy("h2v")), "--out", str(tmp_path)]) == 2
    assert "holds a DQN policy, not a TD3 one" in capsys.readouterr().err


def test_without_a_compiler_the_c_form_is_written_and_said_unchecked(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))  # no cc, no gcc
    assert main(["export", "--controller", "dqn", "--task", "h2v", "--format", "c", "--out", str(tmp_path)]) == 0
    assert "not checked: no C compiler (cc or gcc) on the path" in capsys.readouterr().out
    assert "int mjcyl_policy(" in (tmp_path / "h2v-dqn.h").read_text()
