"""Continuous-action training (SAC, TD3, PPO through `mjcyl train`): the torque in units of τ_max,
best-model selection, the algorithm recorded and read back, resume, and the CLI's --algo."""

import csv
import json
import sys
import zipfile

import numpy as np
import pytest

from mjcyl.cli import main
from mjcyl.control import make_controller
from mjcyl.control.policy_file import UnsafePolicyError, read_policy
from mjcyl.control.trained import load_policy
from mjcyl.env import EllipticCylinderEnv
from mjcyl.rollout import rollout
from mjcyl.training import get_config, train
from mjcyl.training.train import ActionPenalty
from mjcyl.vec_env import AnalyticVecEnv


def tiny(algo: str):
    """The algorithm's fast config, shrunk so a test run takes seconds (32-wide layers: half the time of
    a gradient step at 256, and what these tests check, the bookkeeping, is the same at any width)."""
    return get_config(algo).replace(
        n_envs=4,
        net_arch=(32, 32),
        learning_starts=500,
        eval_freq=1000,
        checkpoint_freq=1000,
        buffer_size=20_000,
        patience=-1,
        rollout_steps=128,
        batch_size=128,
    )


def rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("algo", ["sac", "td3", "ppo"])
@pytest.mark.slow
def test_each_algorithm_trains_keeps_its_best_and_is_read_back_as_itself(tmp_path, algo):
    summary = train("v2h", config=tiny(algo), timesteps=2000, out=tmp_path, progress=False)
    assert summary["algo"] == algo and summary["timesteps"] >= 2000
    evals = rows(tmp_path / "eval.csv")
    assert len(evals) == summary["timesteps"] // 1000
    best = min(evals, key=lambda r: (r["beats_paper"] != "1", float(r["ise"])))
    assert summary["best"]["ise"] == pytest.approx(float(best["ise"]), rel=1e-5)
    env = EllipticCylinderEnv(task="v2h", backend="analytic", action_type="continuous")
    controller = load_policy(tmp_path / "best.zip", "v2h", np.pi, env.tau_max)  # as plain data
    replay = rollout(env, controller)
    assert replay.metrics()["ise"] == pytest.approx(summary["best"]["ise"], rel=1e-9)  # best.zip is that policy
    assert np.abs(replay.tau).max() <= env.tau_max
    assert controller.meta["algo"] == algo and controller.meta["config"] == algo
    trusted = load_policy(tmp_path / "best.zip", "v2h", np.pi, env.tau_max, trust=True)
    np.testing.assert_array_equal(rollout(env, trusted).tau, replay.tau)  # plain reading acts as SB3's load
    other = "sac" if algo != "sac" else "td3"
    with pytest.raises(ValueError, match=f"holds a {algo.upper()} policy, not a {other.upper()} one"):
        make_controller(other, env, policy=tmp_path / "best.zip")
    # what plain reading cannot describe is refused: a value that is no number, an action that is no torque
    for change, says in (
        (lambda d: d["policy_kwargs"].update(n_critics="__import__('os')"), "policy_kwargs"),
        (lambda d: d["action_space"].update(high="[2.]"), "not Box\\(-1, 1, \\(1,\\)\\)"),
    ):
        tampered = _rewrite_data(tmp_path / "best.zip", tmp_path / "tampered.zip", change)
        with pytest.raises(UnsafePolicyError, match=f"{says}.*--trust-policy"):
            read_policy(tampered)


def _rewrite_data(source, target, change):
    """A copy of the zip at `source` with change(data) applied to its `data` JSON."""
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w") as new:
        for name in old.namelist():
            content = old.read(name)
            if name == "data":
                data = json.loads(content)
                change(data)
                content = json.dumps(data).encode()
            new.writestr(name, content)
    return target


def test_the_torque_is_in_units_of_each_envs_tau_max_and_the_penalty_charges_changes():
    venv = AnalyticVecEnv(3, "h2v", action_type="continuous", ranges={"tau_max": (0.5e-3, 1.5e-3)})
    units = ActionPenalty(venv, penalty=2.0, reward_scale=0.1)
    plain = AnalyticVecEnv(3, "h2v", action_type="continuous", ranges={"tau_max": (0.5e-3, 1.5e-3)})
    for v in (units, plain):
        v.seed(3)
        v.reset()
    assert units.action_space.low[0] == -1.0 and units.action_space.high[0] == 1.0
    tau_max = venv.env.plant.tau_max.copy()
    for step, action in enumerate(([0.5, -1.0, 2.0], [0.5, 1.0, -0.25])):
        actions = np.array(action).reshape(3, 1)
        units.step_async(actions)
        plain.step_async(actions)
        (_, charged, _, _), (_, reward, _, _) = units.step_wait(), plain.step_wait()
        wanted = np.clip(action, -1, 1)
        np.testing.assert_allclose(venv.env.last_command, wanted)  # the torque asked for, in each env's τ_max
        np.testing.assert_allclose(venv.env.plant.tau_max * wanted, venv.env._command(actions)[1])
        previous = np.zeros(3) if step == 0 else np.clip([0.5, -1.0, 2.0], -1, 1)
        np.testing.assert_allclose(charged, reward - 0.1 * 2.0 * np.abs(wanted - previous), rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(venv.env.plant.tau_max, tau_max)  # no episode ended: the same cylinders


@pytest.mark.slow
def test_resume_goes_on_from_the_checkpoint(tmp_path):
    """SAC (with its replay buffer) and PPO (without one) resume a run that ended."""
    for algo in ("sac", "ppo"):
        out = tmp_path / algo
        first = train("v2h", config=tiny(algo), timesteps=1000, out=out, progress=False)
        summary = train("v2h", config=tiny(algo), timesteps=2000, out=out, resume=True, progress=False)
        log = rows(out / "log.csv")
        assert [int(r["episode"]) for r in log] == list(range(1, len(log) + 1))
        assert summary["timesteps"] >= 2000 > first["timesteps"] and summary["episodes"] == len(log)
        assert [int(r["timesteps"]) for r in rows(out / "eval.csv")][-1] == summary["timesteps"] // 1000 * 1000


@pytest.mark.slow
def test_cli_algo_picks_its_config_and_refuses_another_algorithms(tmp_path, capsys):
    base = ["train", "--task", "v2h", "--timesteps", "600"]
    sets = ["n_envs=4", "learning_starts=200", "eval_freq=600", "checkpoint_freq=600"]
    assert main([*base, "--algo", "td3", "--out", str(tmp_path / "run"), *(a for s in sets for a in ("--set", s))]) == 0
    used = json.loads((tmp_path / "run" / "config.json").read_text())["config"]
    assert used["name"] == "td3-es" and used["algo"] == "td3" and used["n_envs"] == 4  # v2h's TD3 recipe
    capsys.readouterr()
    assert main([*base, "--algo", "td3", "--config", "fast", "--out", str(tmp_path / "other")]) == 2
    assert "trains DQN, not --algo td3" in capsys.readouterr().err


def test_robustness_plays_the_shipped_smooth_policy_designed_for_the_nominal_cylinder():
    """mjcyl robustness --controller td3: the policy shipped for v2h, nominal design, on a sweep point."""
    from mjcyl.control.shipped import shipped_continuous
    from mjcyl.study.robustness import run_case, sweep_case

    algo = shipped_continuous("v2h")
    nominal = run_case(sweep_case(algo, "v2h", "analytic", "mass", 0.020))
    assert nominal["success"] and 0 < nominal["torque_variation"] < 100, nominal
    heavy = run_case(sweep_case(algo, "v2h", "analytic", "mass", 0.025))
    assert heavy["ise"] != nominal["ise"] and heavy["torque_variation"] > 0


@pytest.mark.slow
def test_td3_latency_trains_on_episodes_zero_or_one_step_late(tmp_path):
    summary = train("v2v", config=tiny("td3-latency"), timesteps=1000, out=tmp_path, progress=False)
    used = json.loads((tmp_path / "config.json").read_text())["config"]
    assert summary["algo"] == "td3" and used["latency"] == 1 and used["latency_mix"] and used["reward"] == "graded"
    mujoco = train(
        "v2v", backend="mujoco", config=tiny("td3-latency"), timesteps=1000, out=tmp_path / "m", progress=False
    )
    assert mujoco["timesteps"] >= 1000  # MuJoCo's vector env has the sensor and its mix too (mjcyl.vec_mujoco)
    with pytest.raises(ValueError, match="train on a vector env only"):  # one analytic env is the scalar env
        train("v2v", config=tiny("td3-latency").replace(n_envs=1), timesteps=1000, out=tmp_path / "1", progress=False)


@pytest.mark.slow
def test_a_history_policy_trains_on_random_targets_and_is_read_back_with_its_history(tmp_path):
    """TD3 on BenchInputs (8 readings), each episode a drawn cylinder, start and target, 0-4 steps late
    and 0-1 x the lab's noise: it trains, evaluates on held-out cylinders from the task's start, hands
    over to ES when its budget is spent (no evaluation holds every cylinder: the bench's case; a kill
    there resumes into ES), and its best.zip plays through the safe reader with its history, as SB3's
    own load plays it."""
    from mjcyl.lab import BENCH_RANGES, LAB

    config = tiny("td3").replace(
        inputs="bench",
        history=8,
        targets=True,
        explore_fraction=0.0,
        ranges=BENCH_RANGES,
        sensor_noise=LAB.sensor_noise,
        noise_mix=True,
        latency=4,
        latency_mix=True,
        eval_cylinders=2,
        es_directions=2, es_generations=2, es_eval_every=2, es_scenarios=3, es_horizon=0.2,
    )  # fmt: skip
    train_module = sys.modules["mjcyl.training.train"]  # the package's `train` is the function

    def killed(*args, **kwargs):
        raise KeyboardInterrupt  # at the handover: the last checkpoint is TD3's, at the budget

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(train_module, "polish", killed)
        with pytest.raises(KeyboardInterrupt):
            train("h2v", config=config, timesteps=1000, out=tmp_path, progress=False)
    summary = train("h2v", config=config, timesteps=1000, out=tmp_path, resume=True, progress=False)
    evals = rows(tmp_path / "eval.csv")
    assert len(evals) == 2 and not float(evals[0]["beats_paper"])  # TD3's one; then ES's, after its 2 generations
    per_generation = (2 * 2 + 1) * 3 * 60  # (2N + 1) policies on 3 draws, 0.2 x 3 s of steps
    assert summary["stopped"] == "ES's 2 generations were run"
    assert summary["timesteps"] == int(evals[0]["timesteps"]) + 2 * per_generation == int(evals[1]["timesteps"])
    env = EllipticCylinderEnv(task="h2v", backend="analytic", action_type="continuous", episode_steps=200)
    controller = load_policy(tmp_path / "best.zip", "h2v", np.pi / 2, env.tau_max)
    trusted = load_policy(tmp_path / "best.zip", "h2v", np.pi / 2, env.tau_max, trust=True)
    assert controller.history == trusted.history == 8
    np.testing.assert_array_equal(rollout(env, trusted).tau, rollout(env, controller).tau)
    for wrong in ({"history": 8}, {"inputs": "bench"}, {"targets": True}):
        with pytest.raises(ValueError, match=r"go together|explore_fraction"):
            get_config("td3").replace(**wrong)
