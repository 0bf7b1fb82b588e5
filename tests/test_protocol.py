"""The controller protocol: anyone's controller by import path gets what ours get (the design, a reading
per step, its actions played as given), and one that misbehaves fails its episode with the reason
while the run that played it goes on."""

import math
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from conftest import cli

from mjcyl.control import Controller, Design, Reading
from mjcyl.control.factory import build, load_factory, resolve
from mjcyl.env import EllipticCylinderEnv
from mjcyl.rollout import rollout
from mjcyl.tasks import TASKS
from mjcyl.timing import CONTROL_DT
from mjcyl.wrappers import AngleOnly, Latency

EXAMPLE = Path(__file__).parents[1] / "docs" / "examples" / "pd_controller.py"

RECORDER = '''
import numpy as np
from mjcyl.control import Controller

class Recorder(Controller):
    """Plays a seeded sequence of torques and keeps what it was given."""

    def __init__(self, design):
        self.design, self.readings, self.resets = design, [], 0
        self.torques = np.random.default_rng(7).uniform(-1, 1, 4096) * design.tau_max

    def reset(self):
        self.resets += 1

    def act(self, reading):
        self.readings.append(reading)
        return float(self.torques[len(self.readings) - 1])

def make(design):
    return Recorder(design)
'''


@pytest.fixture
def recorder_file(tmp_path):
    path = tmp_path / "recorder.py"
    path.write_text(RECORDER)
    return path


def test_a_factory_by_file_is_told_the_design_and_each_reading_and_its_torques_are_played(recorder_file):
    env = EllipticCylinderEnv(task="h2h", backend="analytic", action_type="continuous", mass=0.025)
    controller = build(load_factory(f"{recorder_file}:make"), Design.of(env))
    design = controller.design
    assert design.task == TASKS["h2h"] and design.plant == env.plant and design.plant.mass == 0.025
    assert design.dt == CONTROL_DT and design.action_type == "continuous" and design.tau_max == 1e-3
    traj = rollout(Latency(env, 2), controller)
    n = env.episode_steps
    assert controller.resets == 1 and len(controller.readings) == n and traj.failed is None
    np.testing.assert_allclose(traj.tau, controller.torques[:n], rtol=1e-6)  # played as given (the env's float32)
    readings = controller.readings
    assert [r.t for r in readings] == [k * CONTROL_DT for k in range(n)]
    assert {r.theta_ref for r in readings} == {math.pi}
    # two steps late: the reading at step k is the true state of step k - 2 (the start's before that)
    assert [r.theta for r in readings[:3]] == [traj.theta[0]] * 3 and readings[10].theta == traj.theta[8]
    assert readings[10].omega == traj.omega[8]
    assert traj.act_seconds.shape == (n,) and np.all(traj.act_seconds >= 0)


def test_a_module_on_the_path_and_an_angle_only_sensor(recorder_file, monkeypatch):
    monkeypatch.syspath_prepend(str(recorder_file.parent))
    env = AngleOnly(EllipticCylinderEnv(task="v2h", backend="analytic", action_type="continuous"))
    controller = build(resolve("recorder:make"), Design.of(env))
    rollout(env, controller)
    assert {r.omega for r in controller.readings} == {None}  # told there is no speed, not given a made-up one
    sys.modules.pop("recorder", None)


def test_the_documented_example_brakes_into_v2h_on_both_backends():
    for backend in ("analytic", "mujoco"):
        out = cli("evaluate", "--controller", f"{EXAMPLE}:make", "--task", "v2h", "--backend", backend, "--json")
        assert out.returncode == 0, out.stderr
        assert '"settling_time": 0.' in out.stdout and '"failed": null' in out.stdout


MISBEHAVING = """
import time
from mjcyl.control import Controller

class Misbehaving(Controller):
    def __init__(self, design, how):
        self.how, self.tau_max, self.action_type = how, design.tau_max, design.action_type

    def act(self, reading):
        if reading.t < 0.3 - 1e-9:  # well behaved for 30 steps
            return 0.0 if self.action_type == "continuous" else 1
        if self.how == "raises":
            raise RuntimeError("lost the plot")
        if self.how == "hangs":
            while True:
                time.sleep(0.001)
        if self.how == "computes forever":
            while True:
                pass
        return {"nan": float("nan"), "a string": "left", "too much": 1.5 * self.tau_max, "a float": 1.0,
                "three": 3, "an array": __import__("numpy").zeros(1)}[self.how]

def make(design, how="raises"):
    return Misbehaving(design, how)

def not_a_controller(design):
    return 5

def fails_to_build(design):
    raise KeyError("tau")

def discrete(design):
    controller = Misbehaving(design, "three")
    controller.action_type = "discrete"
    return controller
"""


@pytest.mark.parametrize(
    "how, action_type, reason",
    [
        ("raises", "continuous", "raised RuntimeError: lost the plot"),
        ("nan", "continuous", "returned nan"),
        ("a string", "continuous", "returned str 'left', not a number"),
        ("an array", "continuous", "returned ndarray"),
        ("too much", "continuous", "returned 0.0015 N m, beyond the torque limit ±0.001 N m"),
        ("a float", "discrete", "a discrete action is 0, 1 or 2"),
        ("three", "discrete", "returned 3: a discrete action is 0, 1 or 2"),
        ("hangs", "continuous", "gave no action within 0.5 s: hung"),  # asleep: the wall clock's guard
        ("computes forever", "continuous", "used over its budget of 0.05 s of CPU for one step"),
    ],
)
def test_a_controller_that_misbehaves_fails_its_episode_at_that_step_with_the_reason(
    tmp_path, how, action_type, reason
):
    if how in ("hangs", "computes forever") and threading.current_thread() is not threading.main_thread():
        pytest.skip("the alarm that stops a hung step needs the main thread")  # pytest-xdist runs tests there
    (tmp_path / "bad.py").write_text(MISBEHAVING)
    env = EllipticCylinderEnv(task="h2v", backend="analytic", action_type=action_type)
    factory = load_factory(f"{tmp_path / 'bad.py'}:make")
    controller = build(lambda design: factory(design, how), Design.of(env))
    traj = rollout(env, controller, budget=0.05)
    assert traj.failed is not None and traj.failed.startswith("at step 30 (t = 0.30 s): ") and reason in traj.failed
    assert len(traj.tau) == 30 and len(traj.theta) == 31
    metrics = traj.metrics()  # charged as an episode cut short: standing at the start the whole episode
    assert metrics["settling_time"] is None and metrics["ise"] >= (env.episode_steps + 1) * (math.pi / 2) ** 2 * 0.01


def test_the_cli_says_in_one_line_what_is_wrong_with_a_factory_and_exits_1_when_the_controller_fails(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text(MISBEHAVING)
    cases = {
        "not_a_controller": "the factory gave 5 (int), not an mjcyl.control.Controller",
        "fails_to_build": "the controller's factory raised KeyError: 'tau'",
        "nothing_here": "has no callable 'nothing_here'",
        "discrete": "the factory gave a discrete controller for continuous actions",
    }
    for name, words in cases.items():
        out = cli("evaluate", "--controller", f"{bad}:{name}", "--task", "h2v", "--backend", "analytic")
        assert out.returncode == 2 and words in out.stderr and len(out.stderr.splitlines()) == 1, (name, out.stderr)
    for spec, words in [(f"{tmp_path}/none.py:make", "no file"), ("no_such_module_here:make", "no module")]:
        out = cli("evaluate", "--controller", spec, "--task", "h2v")
        assert out.returncode == 2 and words in out.stderr, out.stderr
    out = cli("evaluate", "--controller", "sux", "--task", "h2v")
    ours = "su, dp, mpc, tvlqr, dqn, sac, td3, ppo, bench"
    assert out.returncode == 2 and f"give one of {ours}, or MODULE:FACTORY" in out.stderr
    out = cli("evaluate", "--controller", f"{bad}:make", "--task", "h2v", "--backend", "analytic")
    assert out.returncode == 1, out.stderr
    assert "the controller failed at step 30 (t = 0.30 s): raised RuntimeError: lost the plot" in out.stdout


def test_a_controller_is_a_subclass_that_acts():
    class Silent(Controller):
        pass

    with pytest.raises(TypeError, match="abstract"):
        Silent()
    design = Design(TASKS["h2v"], EllipticCylinderEnv(task="h2v").plant)
    assert design.action_type == "continuous"
    with pytest.raises(ValueError, match="action_type must be one of"):
        Design(TASKS["h2v"], design.plant, action_type="torque")
    reading = Reading(0.1, None, 0.0, 1.5)
    with pytest.raises(AttributeError):
        reading.theta = 0.2  # type: ignore[misc]  # frozen: a controller cannot change what the next one is told


@pytest.mark.slow
def test_a_study_of_a_misbehaving_controller_finishes_and_scores_its_cases_failed(tmp_path):
    from mjcyl.study.robustness import robustness

    bad = tmp_path / "bad.py"
    bad.write_text(MISBEHAVING)
    summary = robustness(
        f"{bad}:make", "v2h", "analytic", tmp_path / "out", lab_size=0, sweeps={"latency": (0, 1)}, progress=False
    )
    assert [row["success"] for row in summary["sweeps"]] == [False, False]
    for row in summary["sweeps"]:
        assert "raised RuntimeError: lost the plot" in row["failed"] and row["oracle_ise"] < row["ise"]
    bad.write_text(MISBEHAVING.replace("lost the plot", "lost it again"))  # edited: its case is played again
    again = robustness(
        f"{bad}:make", "v2h", "analytic", tmp_path / "out", lab_size=0, sweeps={"latency": (0,)}, progress=False
    )
    assert "lost it again" in again["sweeps"][0]["failed"]
    assert len(list((tmp_path / "out" / "cells").glob("bad-make-v2h-analytic-*.json"))) == 3
