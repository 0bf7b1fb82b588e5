"""mjcyl robustness: the lab set, nominal design against a true plant, the oracle as a floor, the
summary and its resumable store, the CLI."""

import json

import numpy as np
import pytest

from analytic import Plant
from mjcyl.cli import main
from mjcyl.control import Quantized, SwingUpLQR
from mjcyl.env import EllipticCylinderEnv
from mjcyl.lab import BENCH_RANGES, FRESH_LAB, LAB, NOMINAL, TARGETS
from mjcyl.metrics import SETTLE_BAND
from mjcyl.rollout import rollout
from mjcyl.study.cases import Case
from mjcyl.study.cells import load_runs
from mjcyl.study.robustness import lab_cases, run_case, sweep_case
from mjcyl.wrappers import Latency, SensorNoise


def test_the_lab_set_is_drawn_once_within_its_ranges():
    cylinders = LAB.cylinders()
    assert cylinders == LAB.cylinders() and len(cylinders) == 100
    for name, low, high in LAB.ranges:
        values = np.array([c[name] for c in cylinders])
        assert values.min() >= low and values.max() <= high
        assert len(set(values)) == 100 and values.max() - values.min() > 0.8 * (high - low)  # spread, not clumped
    case = lab_cases("su", "h2v", "analytic")[7]
    assert dict(case.plant) == {**cylinders[7], "actuator_lag": 0.005}
    assert (case.sigma_theta, case.sigma_omega, case.latency) == (0.002, 0.05, 1)
    oracle = case.oracle()
    assert "actuator_lag" not in dict(oracle.plant) and oracle.latency == 0 and oracle.sigma_theta == 0


def test_the_fresh_lab_set_and_the_random_targets_are_drawn_once_within_their_ranges():
    fresh = FRESH_LAB.cylinders()
    assert fresh == FRESH_LAB.cylinders() and len(fresh) == 100 and set(fresh[0]) == {*LAB.cylinders()[0], "b"}
    assert all(not set(c.items()) & set(lab.items()) for c, lab in zip(fresh, LAB.cylinders(), strict=True))
    triples = TARGETS.triples()
    assert triples == TARGETS.triples() and len(triples) == 200
    for name, low, high in BENCH_RANGES:
        values = np.array([t.cylinder[name] for t in triples])
        assert values.min() >= low and values.max() <= high and values.max() - values.min() > 0.8 * (high - low)
    theta0 = np.array([t.theta0 for t in triples])
    omega0 = np.array([t.omega0 for t in triples])
    quarters = np.array([t.theta_ref for t in triples]) / (np.pi / 2)
    away = np.array([t.theta_ref - t.theta0 for t in triples])
    assert theta0.min() >= 0.0 and theta0.max() < np.pi
    assert np.allclose(quarters, np.round(quarters))  # equilibria: even k stable, odd k upright; both drawn
    assert 0.3 < np.mean(np.round(quarters) % 2) < 0.7
    assert np.all(np.abs(away) >= 0.1) and np.all(np.abs(away) <= TARGETS.reach)
    assert away.min() < -1.5 * np.pi and away.max() > 1.5 * np.pi  # most of a revolution, either way
    assert 0.35 < np.mean(omega0 == 0.0) < 0.65 and np.abs(omega0).max() <= TARGETS.omega_max


def test_a_random_targets_oracle_has_the_resolution_of_h2vs():
    """The oracle's θ grid widens with the target's span, its step no coarser than h2v's."""
    from mjcyl.control.dp import default_grid

    def step(case: Case) -> float:
        theta0 = case.theta0 if case.theta0 is not None else 0.0
        theta_ref = case.theta_ref if case.theta_ref is not None else np.pi / 2
        grid = default_grid(NOMINAL, theta0, theta_ref, case.oracle_shape())
        return float(grid.theta[1] - grid.theta[0])

    h2v = Case("oracle", "h2v", "analytic")
    far = Case("su", "h2v", "analytic", theta0=0.2, theta_ref=0.2 - 2 * np.pi, omega0=3.0).oracle()
    assert h2v.oracle_shape() == (401, 201) and far.oracle_shape()[0] > 700
    assert step(far) <= step(h2v) < 1.01 * step(far)
    assert (far.theta_ref, far.omega0, far.latency) == (0.2 - 2 * np.pi, 3.0, 0)


@pytest.mark.slow
def test_a_case_plays_the_controller_designed_for_the_nominal_cylinder_on_the_true_one():
    """SU built for the nominal 20 g cylinder, in an env of a 25 g one with the lab's sensor: the case is
    that episode, and not the one of SU designed for 25 g. (With viscous 2e-5 added it would stall
    below the top: its energy target knows no losses.)"""
    true = NOMINAL.replace(mass=0.025)
    case = Case(
        "su", "h2h", "analytic", plant=(("mass", 0.025),), sigma_theta=2e-3, sigma_omega=0.05, latency=1, seed=3
    )
    result = run_case(case)

    def episode(design: Plant) -> float:
        env = EllipticCylinderEnv(task="h2h", backend="analytic", plant=true, action_type="continuous")
        controller = SwingUpLQR(design, env.theta_ref, field_angle=True)
        return rollout(Latency(SensorNoise(env, 2e-3, 0.05), 1), controller, seed=3).metrics()["ise"]

    assert result["ise"] == episode(NOMINAL)
    assert result["ise"] != episode(true)
    assert result["success"] is True and result["settling_time"] <= 3.0


@pytest.mark.slow
def test_failing_to_hold_is_no_success_and_the_oracle_is_a_floor():
    """Three steps of latency: SU's hold on v2h chatters out of the band (its ISE barely moves, which
    is why ISE alone is no verdict); the oracle for the nominal cylinder is the DP's, below both."""
    late = run_case(sweep_case("su", "v2h", "analytic", "latency", 3))
    on_time = run_case(sweep_case("su", "v2h", "analytic", "latency", 0))
    oracle = run_case(sweep_case("su", "v2h", "analytic", "latency", 3).oracle())
    assert on_time["success"] and not late["success"]
    assert late["ise"] < 1.1 * on_time["ise"]
    assert oracle["ise"] < on_time["ise"] < late["ise"]
    env = EllipticCylinderEnv(task="v2h", backend="analytic", action_type="discrete")
    su_levels = rollout(env, Quantized(SwingUpLQR(NOMINAL, env.theta_ref), env.tau_max)).metrics()["ise"]
    assert oracle["ise"] < su_levels  # the optimum over the same three torques


@pytest.mark.slow
def test_cli_robustness_json_summary_and_a_rerun_that_skips(tmp_path, capsys):
    argv = [
        "robustness",
        "--controller",
        "su",
        "--task",
        "v2h",
        "--axes",
        "latency",
        "--lab-size",
        "1",
        "--targets",
        "1",
    ]
    argv += ["--out", str(tmp_path), "--workers", "1", "--json"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert (summary["controller"], summary["task"], summary["backend"]) == ("su", "v2h", "analytic")
    assert [row["value"] for row in summary["sweeps"]] == [0, 1, 2, 3, 4]
    for row in summary["sweeps"]:
        assert set(row) == {
            "axis",
            "value",
            "success",
            "ise",
            "settling_time",
            "error_band",
            "torque_variation",
            "torque_step_std",
            "oracle_ise",
            "failed",
            "broke",
            "oracle_broke",
        }
        assert row["failed"] is None and row["broke"] is None and row["oracle_broke"] is None
        assert row["oracle_ise"] < row["ise"] and row["torque_variation"] > 0 and 0 < row["torque_step_std"] < 2
        assert row["error_band"] <= SETTLE_BAND or not row["success"]  # a success holds the band to the end
    lab = summary["lab_set"]
    assert lab["n"] == 1 and 0.0 <= lab["success_rate"] <= 1.0 and lab["ise_ratio_median"] > 1.0
    (case,) = lab["cases"]  # per cylinder: its values and its episode's scores
    assert case["cylinder"] == {**LAB.cylinders()[0], "actuator_lag": LAB.actuator_lag}
    assert case["success"] == (lab["success_rate"] == 1.0)
    assert case["ise"] / case["oracle_ise"] == lab["ise_ratio_median"]
    targets = summary["targets"]
    (case,) = targets["cases"]  # the triple's cylinder, start and target, and the episode's scores from there
    triple = TARGETS.triples()[0]
    assert case["cylinder"] == triple.cylinder
    assert (case["theta0"], case["omega0"], case["theta_ref"]) == triple[1:]
    assert case["oracle_ise"] < case["ise"] and case["oracle_broke"] is None
    assert targets["n"] == 1 and targets["broke"] == (case["broke"] is not None)
    assert json.loads((tmp_path / "su-v2h-analytic.json").read_text()) == summary
    cells = list((tmp_path / "cells").glob("*.json"))
    assert len(cells) == 5 + 1 + 1 + 3  # the sweep's, the lab's and the target's episodes, and their 3 oracles
    assert main(argv) == 0 and json.loads(capsys.readouterr().out) == summary
    assert len(load_runs(tmp_path)) == 1  # the rerun found every case stored


def test_cli_robustness_says_what_is_wrong(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["robustness", "--controller", "su", "--policy", "robust", "--out", str(tmp_path)])
    assert "--policy is for the trained controllers" in capsys.readouterr().err
    assert (
        main(["robustness", "--controller", "dqn", "--policy", str(tmp_path / "none.zip"), "--out", str(tmp_path)]) == 2
    )
    assert "not found" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["robustness", "--controller", "su", "--axes", "colour"])
