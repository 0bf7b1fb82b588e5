"""Loading a policy file never runs code from it: a policy with a payload in each place SB3 would
unpickle is refused or loaded without running it, by every entry point that loads policies; the
shipped policies act exactly as through DQN.load; a checkpoint from elsewhere is not resumed unasked."""

from __future__ import annotations

import base64
import io
import json
import os
import pickle
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import cli
from stable_baselines3 import DQN

from mjcyl.control.policy_file import UnsafePolicyError, read_policy
from mjcyl.control.shipped import policies_folder, shipped_policy
from mjcyl.control.trained import INFERENCE_ONLY, load_policy
from mjcyl.env import EllipticCylinderEnv
from mjcyl.evaluate import evaluate
from mjcyl.rollout import rollout
from mjcyl.tasks import TASKS
from mjcyl.training import FAST, train
from mjcyl.training.callbacks import UntrustedFileError

POLICIES = policies_folder()  # the installed package's


class Payload:
    """Unpickling this runs a shell command: what a hostile policy file would carry."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def payload_bytes(marker: Path) -> bytes:
    return pickle.dumps(Payload(marker))


def rewrite(source: Path, target: Path, change) -> Path:
    """A copy of the zip at `source` with change(name, bytes) -> bytes applied to each member."""
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w") as new:
        for name in old.namelist():
            new.writestr(name, change(name, old.read(name)))
    return target


def with_payload(where: str, marker: Path, folder: Path) -> Path:
    """The shipped h2v policy with a payload: in an extra `data` entry (as the issue tried), in the
    serialized policy_kwargs (which DQN.load always unpickles), or as policy.pth itself."""
    encoded = base64.b64encode(payload_bytes(marker)).decode()

    def change(name: str, content: bytes) -> bytes:
        if name == "data" and where in ("extra", "policy_kwargs"):
            data = json.loads(content)
            if where == "extra":
                data["evil"] = {":type:": "<class 'Payload'>", ":serialized:": encoded}
            else:
                data["policy_kwargs"][":serialized:"] = encoded
            return json.dumps(data).encode()
        if name == "policy.pth" and where == "weights":
            buffer = io.BytesIO()
            torch.save({"q_net.q_net.0.weight": Payload(marker)}, buffer)
            return buffer.getvalue()
        return content

    return rewrite(shipped_policy("h2v"), folder / f"evil-{where}.zip", change)


PLACES = ("extra", "policy_kwargs", "weights")


@pytest.mark.parametrize("where", PLACES)
@pytest.mark.filterwarnings("ignore:You are probably loading a DQN model saved with SB3")
def test_the_payloads_are_real(tmp_path, where):
    """Unpickled, each file runs its payload: the other tests would see it if the loaders did."""
    marker = tmp_path / "ran"
    evil = with_payload(where, marker, tmp_path)
    if where == "weights":
        with zipfile.ZipFile(evil) as archive:
            torch.load(io.BytesIO(archive.read("policy.pth")), weights_only=False)
    else:
        try:
            DQN.load(evil, device="cpu", custom_objects=INFERENCE_ONLY)
        except Exception:  # the payload ran before SB3 found its result no policy_kwargs
            pass
    assert marker.exists()


@pytest.mark.parametrize("where", PLACES)
def test_the_library_never_runs_a_payload(tmp_path, where):
    marker = tmp_path / "ran"
    evil = with_payload(where, marker, tmp_path)
    if where == "weights":
        with pytest.raises(UnsafePolicyError, match="--trust-policy"):
            load_policy(evil, "h2v", np.pi / 2)
        with pytest.raises(UnsafePolicyError):
            evaluate("dqn", policy=evil, task="h2v", backend="analytic")
    else:  # the payload is ignored, the policy plays as the shipped one
        controller = load_policy(evil, "h2v", np.pi / 2)
        result, _ = evaluate("dqn", policy=evil, task="h2v", backend="analytic")
        shipped, _ = evaluate("dqn", task="h2v", backend="analytic")
        assert result["ise"] == shipped["ise"] and controller.meta["task"] == "h2v"
    assert not marker.exists()


@pytest.mark.parametrize("command", ["evaluate", "render"])
def test_the_cli_never_runs_a_payload_unless_told_to(tmp_path, command):
    marker = tmp_path / "ran"
    base = [command, "--controller", "dqn", "--task", "h2v", "--backend", "analytic"]
    if command == "render":
        base += ["--seconds", "0.2", "--width", "64", "--height", "48", "--out", str(tmp_path / "r.mp4")]
    for where in PLACES:
        evil = with_payload(where, marker, tmp_path)
        out = cli(*base, "--policy", str(evil))
        if where == "weights":
            assert out.returncode == 2 and "--trust-policy" in out.stderr and "Traceback" not in out.stderr
        else:
            assert out.returncode == 0, out.stderr
        assert not marker.exists(), where
    if command == "evaluate":  # the flag does what its help says: it unpickles
        evil = with_payload("extra", marker, tmp_path)
        cli(*base, "--policy", str(evil), "--trust-policy")
        assert marker.exists()


@pytest.mark.filterwarnings("ignore:You are probably loading a DQN model saved with SB3")  # no optimizer state
@pytest.mark.slow
def test_shipped_policies_act_as_through_dqn_load():
    """Bit for bit: the Q-values of 4000 states, and whole episodes (on the analytic backend: what
    is read does not depend on the plant)."""
    rng = np.random.default_rng(0)
    for task, spec in TASKS.items():
        path = shipped_policy(task)
        safe, trusted = read_policy(path), DQN.load(path, device="cpu", custom_objects=INFERENCE_ONLY)
        states = np.stack(
            [rng.uniform(-1.0, 6.0, 4000), rng.uniform(-20.0, 20.0, 4000), np.full(4000, spec.theta_ref)], axis=1
        )
        obs = torch.as_tensor(states, dtype=torch.float32)
        with torch.no_grad():
            assert torch.equal(safe.q_net(obs), trusted.q_net(obs))
        assert safe.mjcyl == trusted.mjcyl
        episodes = []
        for trust in (False, True):
            env = EllipticCylinderEnv(task=task, backend="analytic")
            episodes.append(rollout(env, load_policy(path, task, env.theta_ref, trust=trust)))
        assert np.array_equal(episodes[0].theta, episodes[1].theta), task


def test_shipped_smooth_policies_act_as_through_their_algorithms_load():
    """Bit for bit: the actions of 4000 states, plain reading against SB3's own load."""
    from mjcyl.control.shipped import CONTINUOUS
    from mjcyl.control.trained import algorithm_class, policy_actions

    rng = np.random.default_rng(1)
    shipped = [(task, algo) for task in TASKS for algo in CONTINUOUS if (POLICIES / f"{task}-{algo}.zip").is_file()]
    assert shipped  # at least one is shipped (docs/training.md)
    for task, algo in shipped:
        path = POLICIES / f"{task}-{algo}.zip"
        safe = read_policy(path)
        trusted = algorithm_class(algo).load(path, device="cpu", custom_objects=INFERENCE_ONLY)
        states = np.stack(
            [rng.uniform(-1.0, 6.0, 4000), rng.uniform(-20.0, 20.0, 4000), np.full(4000, TASKS[task].theta_ref)], axis=1
        ).astype(np.float32)
        assert safe.spec.algo == algo and safe.mjcyl == trusted.mjcyl
        wanted = trusted.predict(states, deterministic=True)[0][:, 0]
        np.testing.assert_array_equal(policy_actions(safe, states), wanted)


def test_what_plain_reading_refuses_it_says_and_names_the_flag(tmp_path):
    def change_kwargs(name: str, content: bytes) -> bytes:
        if name == "data":
            data = json.loads(content)
            data["policy_kwargs"]["activation_fn"] = "<class 'evil.Activation'>"
            return json.dumps(data).encode()
        return content

    odd = rewrite(shipped_policy("h2v"), tmp_path / "odd.zip", change_kwargs)
    with pytest.raises(UnsafePolicyError, match=r"activation .*evil.*--trust-policy"):
        read_policy(odd)
    with pytest.raises(UnsafePolicyError, match=r"activation .*evil.*--trust-policy"):
        load_policy(odd, "h2v", np.pi / 2)
    assert load_policy(odd, "h2v", np.pi / 2, trust=True).meta["task"] == "h2v"  # the flag loads it
    (tmp_path / "junk.zip").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a zip"):
        read_policy(tmp_path / "junk.zip")


@pytest.mark.slow
def test_a_checkpoint_from_elsewhere_is_not_resumed_unasked(tmp_path):
    config = FAST.replace(learning_starts=500, eval_freq=1000, checkpoint_freq=1000, buffer_size=10_000, patience=-1)
    run = tmp_path / "run"
    train("v2h", config=config, timesteps=2000, out=run, progress=False)
    train("v2h", config=config, timesteps=3000, out=run, resume=True, progress=False)  # its own: resumes
    (replay,) = (run / "checkpoint").glob("ckpt-*/replay.pkl")
    marker = tmp_path / "ran"
    replay.write_bytes(payload_bytes(marker))  # a run folder someone hands over, with a payload
    with pytest.raises(UntrustedFileError, match="--trust-checkpoint"):
        train("v2h", config=config, timesteps=4000, out=run, resume=True, progress=False)
    args = ["train", "--task", "v2h", "--out", str(run), "--resume", "--timesteps", "4000"]
    args += [f"--set={k}={getattr(config, k)}" for k in ("learning_starts", "eval_freq", "checkpoint_freq")]
    args += [f"--set=buffer_size={config.buffer_size}", "--set=patience=-1"]
    out = cli(*args)
    assert out.returncode == 2 and "--trust-checkpoint" in out.stderr and "Traceback" not in out.stderr
    assert not marker.exists()
    out = cli(*args, "--trust-checkpoint")
    assert marker.exists()  # told to trust it, --resume unpickles it, as its help says


def test_processes_that_make_the_signing_key_at_once_all_read_the_same_whole_key(tmp_path):
    """pytest-xdist's workers, or two trainings started together, each sign with the one key."""
    script = "import sys; from mjcyl.files import _key; sys.stdout.write(_key().hex())"
    env = {**os.environ, "XDG_STATE_HOME": str(tmp_path)}
    procs = [subprocess.Popen([sys.executable, "-c", script], env=env, stdout=subprocess.PIPE) for _ in range(8)]
    keys = {proc.communicate()[0] for proc in procs}
    assert len(keys) == 1 and len(bytes.fromhex(keys.pop().decode())) == 32
    folder = tmp_path / "mjcyl"
    assert [p.name for p in folder.iterdir()] == ["signing.key"]  # no temporary file left behind
    assert (folder / "signing.key").stat().st_mode & 0o777 == 0o600 and folder.stat().st_mode & 0o777 == 0o700
