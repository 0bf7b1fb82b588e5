"""`mjcyl evaluate`: JSON and table output, plots, and clear errors for bad input."""

import functools
import json

import pytest
from conftest import cli

KEYS = {"ise", "itse", "settling_time", "error_band", "overshoot", "effort", "switches", "task", "backend"}


def test_json_and_plots(tmp_path):
    out = cli(
        "evaluate", "--controller", "su", "--task", "v2h", "--backend", "analytic", "--json", "--plot", str(tmp_path)
    )
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)  # stdout holds the one JSON object and nothing else
    assert KEYS <= set(result)
    assert result["task"] == "v2h" and result["mass"] == 0.020 and result["settling_time"] < 1.2
    assert sorted(p.name for p in tmp_path.glob("*.png")) == [
        "v2h-su-analytic-phase.png",
        "v2h-su-analytic-response.png",
    ]


@pytest.mark.slow
def test_dp_table_on_mujoco_with_a_cache(tmp_path, monkeypatch):
    import mjcyl.control
    from mjcyl.control.dp import cached_solve

    monkeypatch.setenv("MJCYL_CACHE", str(tmp_path))
    # a coarse table: the command's path to the cache is what is tested here, not the optimum (test_dp.py)
    monkeypatch.setattr(mjcyl.control, "cached_solve", functools.partial(cached_solve, shape=(201, 101)))
    out = cli("evaluate", "--controller", "dp", "--task", "v2h", "--backend", "mujoco", "--mass", "0.025")
    assert out.returncode == 0, out.stderr
    assert "DP on v2h (mujoco, discrete actions): m 25 g" in out.stdout and "settling_time" in out.stdout
    assert len(list((tmp_path / "dp").glob("*.npz"))) == 1


@pytest.fixture
def h2h_policy(tmp_path):
    from stable_baselines3 import DQN

    from mjcyl.env import EllipticCylinderEnv

    model = DQN("MlpPolicy", EllipticCylinderEnv(task="h2h", backend="analytic"), device="cpu", seed=0)
    model.mjcyl = {"task": "h2h"}  # what `mjcyl train` records; SB3 saves it in the zip
    path = tmp_path / "h2h.zip"
    model.save(path)
    return path


def test_dqn_policy_runs_on_its_task_and_warns_on_another(h2h_policy):
    out = cli(
        "evaluate",
        "--controller",
        "dqn",
        "--policy",
        str(h2h_policy),
        "--task",
        "h2h",
        "--backend",
        "analytic",
        "--json",
    )
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    # an untrained net may push one way for good: the cylinder then rolls ever faster until the
    # rolling model stops holding, where the analytic backend ends the episode
    assert result["steps"] == 2048 or (result["contact"] != "rolling" and result["steps"] == result["contact_step"])
    with pytest.warns(UserWarning, match="trained for task 'h2h', not 'h2v'"):
        out = cli("evaluate", "--controller", "dqn", "--policy", str(h2h_policy), "--task", "h2v")
    assert out.returncode == 0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--controller", "pid"], "give one of su, dp, mpc, tvlqr, dqn, sac, td3, ppo, bench, or MODULE:FACTORY"),
        (["--controller", "dqn", "--policy", "/no/such.zip"], "not found"),
        (["--controller", "dp", "--action-type", "continuous"], "three discrete actions"),
        (["--controller", "su", "--mass", "-1"], "must be a finite number > 0"),
        (["--controller", "su", "--a", "0.02"], "a (semi-major axis) must be >= b"),
    ],
)
def test_bad_input_is_a_clear_error(args, message):
    out = cli("evaluate", *args)
    assert out.returncode == 2 and message in out.stderr, out.stderr
    assert "Traceback" not in out.stderr


def test_a_file_that_is_no_policy_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.zip"
    bad.write_text("not a zip")
    out = cli("evaluate", "--controller", "dqn", "--policy", str(bad))
    assert out.returncode == 2 and "is not a stable-baselines3 policy" in out.stderr
    assert "Traceback" not in out.stderr
