"""DQN training: the paper's ε schedule, best-model selection, resume after a kill, determinism, and a
short run that learns."""

import csv
import json
import os
import signal
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np
import pytest
import torch
from conftest import cli
from stable_baselines3 import DQN

from analytic import Plant
from mjcyl.control.features import TaskScaling
from mjcyl.control.trained import INFERENCE_ONLY, load_policy
from mjcyl.env import EllipticCylinderEnv
from mjcyl.rollout import rollout
from mjcyl.training import FAST, PAPER, train
from mjcyl.training.callbacks import EpisodeEpsilon, StoppingRule

# The fast config, shrunk so a test run takes seconds (32-wide layers: what these tests check, the
# bookkeeping, is the same at any width).
TINY = FAST.replace(
    net_arch=(32, 32), learning_starts=1000, eval_freq=2000, checkpoint_freq=4000, buffer_size=50_000, patience=-1
)


def rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_epsilon_decays_per_episode_as_the_paper():
    eps = EpisodeEpsilon(1.0, 0.05, 0.995)
    values = []
    for _ in range(1000):
        values.append(eps(0.5))
        eps.episodes += 1
    assert values[0] == 1.0 and values[1] == pytest.approx(0.995) and values[100] == pytest.approx(0.995**100)
    assert min(values) == 0.05 and values.index(0.05) == int(np.ceil(np.log(0.05) / np.log(0.995)))
    with pytest.raises(ValueError):
        EpisodeEpsilon(1.0, 0.05, 1.5)


def test_switching_input_is_zero_on_the_braking_curve():
    """σ = 0 exactly where full braking (a double integrator decelerating at `brake`, integrated here
    step by step) comes to rest on the target; σ < 0 before the curve (push on), σ > 0 past it."""
    space = gym.spaces.Box(-np.inf, np.inf, (3,), np.float32)
    brake, theta_ref = 31.0, np.pi / 2
    features = TaskScaling(space, theta_ref=theta_ref, span=np.pi / 2, omega_scale=16.0, brake=brake)
    for omega0 in (0.5, 2.0, 4.0):
        e, omega, dt = 0.0, omega0, 1e-6  # brake from the target backwards in time: where must it start?
        while omega > 0:
            omega -= brake * dt
            e -= omega * dt
        obs = torch.tensor(
            [
                [theta_ref + e, omega0, theta_ref],
                [theta_ref + e - 0.01, omega0, theta_ref],
                [theta_ref + e + 0.01, omega0, theta_ref],
            ],
            dtype=torch.float32,
        )
        sigma = features(obs)[:, 3].numpy()
        assert abs(sigma[0]) < 2e-3 and sigma[1] < 0 < sigma[2]
    with pytest.raises(ValueError, match="unknown inputs"):
        TINY.replace(inputs="fine")


def test_paper_config_runs_its_schedule_and_keeps_the_best_training_episode(tmp_path):
    """The paper's config on 12 short episodes: ε per episode in the log and in the model, and best.zip
    is the model at the end of the episode with the highest mean reward."""
    config = PAPER.replace(episode_steps=64, learning_starts=64, checkpoint_freq=10_000)
    summary = train("h2v", config=config, timesteps=12 * 64, out=tmp_path, progress=False)
    log = rows(tmp_path / "log.csv")
    assert [int(r["episode"]) for r in log] == list(range(1, 13))
    np.testing.assert_allclose([float(r["epsilon"]) for r in log], 0.995 ** np.arange(1, 13), rtol=1e-4)
    final = DQN.load(tmp_path / "final.zip", device="cpu")
    assert final.exploration_rate == pytest.approx(0.995**12)
    best_row = max(log, key=lambda r: float(r["mean_reward"]))
    best = DQN.load(tmp_path / "best.zip", device="cpu")
    assert best.num_timesteps == int(best_row["timesteps"])
    assert summary["best_mean_reward"] == pytest.approx(float(best_row["mean_reward"]), rel=1e-5)
    config_used = json.loads((tmp_path / "config.json").read_text())
    assert config_used["config"]["batch_size"] == 1024 and config_used["config"]["net_arch"] == [64, 64, 64]
    assert (tmp_path / "curve.png").stat().st_size > 10_000 and any((tmp_path / "tb").rglob("events.*"))


@pytest.mark.slow
def test_evaluation_keeps_the_best_policy_by_the_metrics(tmp_path):
    summary = train("v2h", config=TINY, timesteps=10_000, out=tmp_path, progress=False)
    evals = rows(tmp_path / "eval.csv")
    assert [int(r["timesteps"]) for r in evals] == list(range(2000, 10_001, 2000))
    best = summary["best"]
    ranked = sorted(evals, key=lambda r: (r["beats_paper"] != "1", float(r["ise"])))
    assert best["ise"] == pytest.approx(float(ranked[0]["ise"]), rel=1e-5)
    replay = rollout(
        EllipticCylinderEnv(task="v2h", backend="analytic"), load_policy(tmp_path / "best.zip", "v2h", np.pi)
    )
    assert replay.metrics()["ise"] == pytest.approx(best["ise"], rel=1e-9)  # best.zip is that policy
    meta = load_policy(tmp_path / "best.zip", "v2h", np.pi).meta
    assert meta["task"] == "v2h" and meta["backend"] == "analytic" and meta["config"] == "fast"
    assert meta["plant"] == Plant().to_dict()


def test_the_stopping_rule():
    """best.zip: beating the paper first, then the lower ISE; the stop: once the paper is beaten,
    after `patience` evaluations in a row that lower the best ISE by no more than min_gain."""
    rule = StoppingRule(patience=2, min_gain=0.01)
    evals = [
        (3.0, False),
        (2.0, False),
        (2.5, True),
        (2.49, True),
        (2.0, True),
        (1.99, True),
        (2.2, True),
        (1.999, True),
    ]
    new_best, stopped_at = [], None
    for k, (ise, beats) in enumerate(evals):
        new_best.append(rule.update({"ise": ise, "beats_paper": beats, "timesteps": 1000 * k, "wall_s": k}))
        if rule.stopped and stopped_at is None:
            stopped_at = k
    # 2.5 beats the paper, so it is better than 2.0 that does not; 2.49 and 1.99 are better but
    # by less than 1 %: kept, yet no gain; 2.0 is the gain the patience counts from
    assert new_best == [True, True, True, True, True, True, False, False]
    assert rule.criterion == {"timesteps": 2000, "wall_s": 2} and rule.best["ise"] == 1.99
    assert stopped_at == 7 and "beaten at 2,000 steps" in rule.stopped
    never = StoppingRule(patience=-1, min_gain=0.0)
    for k in range(99):
        never.update({"ise": 1.0, "beats_paper": True, "timesteps": k, "wall_s": k})
    assert never.stopped is None and never.stale == 98
    with pytest.raises(ValueError, match="min_gain"):
        StoppingRule(patience=3, min_gain=1.5)


@pytest.mark.slow
def test_a_short_run_learns_beats_the_paper_says_so_and_stops(tmp_path):
    """From scratch, the fast config on v2h beats the paper's DQN within 100 k env steps (5 of 5
    seeds did by 50 k), with an ISE several times below the untrained network's; `mjcyl train`
    says when it beat the paper and why it stopped (here after a patience of 2 evaluations)."""
    out = cli("train", "--task", "v2h", "--timesteps", "100000", "--set", "patience=2", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr[-2000:]
    lines = out.stdout.splitlines()
    beat = next(line for line in lines if line.startswith("beat the paper's DQN after"))
    stop = next(line for line in lines if line.startswith("stopped after"))
    summary = json.loads(out.stdout[out.stdout.index("{") :])
    steps = summary["criterion"]["timesteps"]
    assert f"after {steps:,} env steps" in beat and f"beaten at {steps:,} steps" in stop
    assert summary["timesteps"] < 100_000 and summary["stopped"] in stop
    evals = [float(r["ise"]) for r in rows(tmp_path / "eval.csv")]
    untrained = DQN("MlpPolicy", EllipticCylinderEnv(task="v2h", backend="analytic"), seed=0, device="cpu")
    from mjcyl.control.trained import DQNController

    start = rollout(EllipticCylinderEnv(task="v2h", backend="analytic"), DQNController(untrained, np.pi)).metrics()
    assert summary["best"]["ise"] < 0.25 * min(start["ise"], evals[0]), (start["ise"], evals)


@pytest.mark.slow
def test_same_seed_same_policy(tmp_path):
    runs = [train("h2v", config=TINY, timesteps=3000, out=tmp_path / str(i), progress=False, seed=7) for i in (0, 1)]
    other = train("h2v", config=TINY, timesteps=3000, out=tmp_path / "other", progress=False, seed=8)
    load = [
        DQN.load(tmp_path / name / "final.zip", device="cpu", custom_objects=INFERENCE_ONLY)
        for name in ("0", "1", "other")
    ]
    params = [model.q_net.state_dict() for model in load]
    for key in params[0]:
        assert torch.equal(params[0][key], params[1][key])
    assert any(not torch.equal(params[0][k], params[2][k]) for k in params[0])
    assert runs[0]["timesteps"] == runs[1]["timesteps"] == other["timesteps"] == 3008  # 16 envs: whole vector steps


@pytest.mark.slow
def test_resume_after_a_kill(tmp_path):
    """Kill a run after its first checkpoint; --resume goes on from there, with its replay buffer, and
    the log holds each episode once."""
    code = (
        "from mjcyl.training import TrainConfig, train;"
        f"train('h2v', config={TINY!r}, timesteps=400_000, out={str(tmp_path)!r}, progress=False)"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stderr=subprocess.DEVNULL)
    index = tmp_path / "checkpoint" / "checkpoint.json"
    deadline = time.time() + 120
    while time.time() < deadline and not (index.is_file() and json.loads(index.read_text())["timesteps"] >= 8000):
        time.sleep(0.2)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    saved = json.loads(index.read_text())
    assert saved["timesteps"] >= 8000
    killed_rows = len(rows(tmp_path / "log.csv"))

    summary = train("h2v", config=TINY, timesteps=saved["timesteps"] + 8192, out=tmp_path, resume=True, progress=False)
    log = rows(tmp_path / "log.csv")
    episodes = [int(r["episode"]) for r in log]
    assert episodes == list(range(1, len(log) + 1))  # rows after the checkpoint were dropped, then continued
    assert [int(r["timesteps"]) for r in log] == sorted(int(r["timesteps"]) for r in log)
    assert int(log[-1]["timesteps"]) > saved["timesteps"] and killed_rows > 0
    final = DQN.load(tmp_path / "final.zip", device="cpu", custom_objects={"replay_buffer_class": None})
    assert final.num_timesteps == summary["timesteps"] >= saved["timesteps"] + 8192
    final.load_replay_buffer(next((tmp_path / "checkpoint").glob("ckpt-*")) / "replay.pkl")
    # the whole run's transitions but the one of the step each checkpoint was taken at (a callback
    # runs before SB3 stores its step): the buffer came back with the resumed run
    assert final.replay_buffer.size() >= final.num_timesteps // 16 - 2
    assert final.replay_buffer.n_steps == 3


def test_cli_train_refuses_to_overwrite_and_to_resume_nothing(tmp_path):
    cmd = ["train", "--task", "h2v", "--out", str(tmp_path / "run")]
    out = cli(*cmd, "--resume")
    assert out.returncode == 2 and "no checkpoint" in out.stderr and "Traceback" not in out.stderr
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "log.csv").write_text("episode\n")
    out = cli(*cmd)
    assert out.returncode == 2 and "already holds a run" in out.stderr


def test_cli_train_set_overrides_the_config_and_records_it(tmp_path):
    base = ["train", "--task", "v2h", "--timesteps", "1600"]
    base += ["--out", str(tmp_path / "run")]
    sets = ["inputs=scaled", "net_arch=32,32", "learning_starts=400", "eval_freq=800", "checkpoint_freq=800"]
    out = cli(*base, *(a for s in sets for a in ("--set", s)))
    assert out.returncode == 0, out.stderr
    used = json.loads((tmp_path / "run" / "config.json").read_text())["config"]
    assert used["inputs"] == "scaled" and used["net_arch"] == [32, 32] and used["learning_starts"] == 400
    assert used["gamma"] == FAST.gamma  # the rest is fast's
    model = DQN.load(tmp_path / "run" / "final.zip", device="cpu", custom_objects=INFERENCE_ONLY)
    assert model.policy.q_net.features_extractor.features_dim == 2  # scaled: no switching input
    for bad, says in (("gamma=fast", "is not a float"), ("speed=1", "NAME one of")):
        out = cli(*base, "--set", bad)
        assert out.returncode == 2 and says in out.stderr and "Traceback" not in out.stderr


@pytest.mark.slow
def test_the_mujoco_backend_trains_on_the_same_problem(tmp_path):
    """The MuJoCo envs train on threads (mjcyl.vec_mujoco) with the analytic vector env's exploring starts,
    floor and scale: every step at the floor or above, but for the charge where an episode's contact
    broke (one of these starts slips the cylinder at step 235: its episode ends there, charged)."""
    summary = train("v2h", backend="mujoco", config=TINY, timesteps=4096, out=tmp_path, progress=False)
    log = rows(tmp_path / "log.csv")
    assert summary["timesteps"] == 4096 and len(log) == 16  # 16 envs: one 256-step episode each, or less
    whole = [r for r in log if int(r["length"]) == TINY.episode_steps]
    assert len(whole) >= 12 and all(float(r["mean_reward"]) >= TINY.reward_floor for r in whole)
    assert len({r["return"] for r in log}) > 1  # the exploring starts differ
    assert rows(tmp_path / "eval.csv")[0]["ise"]
    assert DQN.load(tmp_path / "best.zip", device="cpu", custom_objects=INFERENCE_ONLY).mjcyl["backend"] == "mujoco"
