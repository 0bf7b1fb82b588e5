"""The CLI: the demo, clear errors, output locations checked first, and help that gives the defaults."""

import argparse
import math

import pytest
from conftest import cli


@pytest.mark.slow
def test_demo_writes_the_video_and_phase_portrait_and_prints_the_comparison(tmp_path):
    """On v2h, where a smooth policy is shipped beside the DQN: its row and the bench policy's next to
    the DQN's; on the analytic backend, for time. (CI runs the README's `mjcyl demo`, h2v on MuJoCo,
    on its own.)"""
    from mjcyl.control.shipped import shipped_continuous

    out = cli("demo", "--task", "v2h", "--backend", "analytic", "--out-dir", str(tmp_path))
    assert out.returncode == 0, out.stderr
    smooth = f"{shipped_continuous('v2h').upper()} (shipped policy)"
    rows = ("DQN (shipped policy)", smooth, "bench policy (any task)", "DP optimum (analytic)", "paper's RL (DQN)")
    for row in (*rows, "paper's SU (swing-up"):
        assert row in out.stdout
    assert (tmp_path / "demo.mp4").stat().st_size > 10_000
    assert (tmp_path / "demo_phase.png").stat().st_size > 10_000
    assert f"wrote {tmp_path / 'demo.mp4'}" in out.stdout and "frames at 30 fps, 640 x 480" in out.stdout


def test_bad_cli_input_is_a_clear_error():
    out = cli("demo", "--task", "x")
    assert out.returncode == 2 and "invalid choice" in out.stderr and "Traceback" not in out.stderr


@pytest.mark.parametrize(
    "args",
    [
        ["render", "--controller", "su", "--out", "{blocked}/x.mp4"],
        ["demo", "--out-dir", "{blocked}/demo"],
        ["train", "--task", "v2h", "--out", "{blocked}/run"],
        ["evaluate", "--controller", "su", "--task", "v2h", "--plot", "{blocked}/plots"],
        ["reproduce", "--grid", "quick", "--out", "{blocked}/study"],
    ],
    ids=lambda args: args[0],
)
def test_every_writing_command_checks_its_output_before_the_work(tmp_path, monkeypatch, args):
    blocked = tmp_path / "a-file"
    blocked.write_text("not a folder")
    monkeypatch.chdir(tmp_path)
    out = cli(*(arg.format(blocked=blocked) for arg in args))
    assert out.returncode == 2 and out.stdout == "", out
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "is a file, not a folder" in lines[0], out.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]  # nothing was written or created


def test_render_wants_an_mp4_name_and_not_a_folder(tmp_path):
    for target, message in ((tmp_path / "x.avi", "must end in .mp4"), (tmp_path, "must end in .mp4")):
        out = cli("render", "--controller", "su", "--out", str(target))
        assert out.returncode == 2 and message in out.stderr and "Traceback" not in out.stderr


def test_help_gives_every_default():
    from mjcyl.cli import build_parser

    subcommands = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for name, parser in subcommands.choices.items():
        for action in parser._actions:
            if action.option_strings and action.default not in (None, False, [], argparse.SUPPRESS):
                assert "default" in (action.help or ""), (name, action.option_strings)
    help_text = subcommands.choices["evaluate"].format_help()
    for phrase in ("dqn: a trained DQN", "su: the paper's swing-up + LQR", "dp: the dynamic-programming optimum"):
        assert phrase in " ".join(help_text.split())


def test_the_cli_grids_are_the_studys():
    from mjcyl import study
    from mjcyl.commands.options import EXECUTORS
    from mjcyl.commands.reproduce import GRIDS

    assert GRIDS == study.GRIDS and EXECUTORS == study.EXECUTORS


def test_the_cli_configs_are_the_trainings():
    """mjcyl train --config lists its choices by hand (the CLI imports torch only when it trains)."""
    from mjcyl.cli import build_parser
    from mjcyl.training.config import CONFIGS

    subcommands = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    (config,) = (a for a in subcommands.choices["train"]._actions if "--config" in a.option_strings)
    assert sorted(config.choices) == sorted(CONFIGS)


def test_the_cli_plant_options_are_the_plants():
    from analytic import Plant
    from mjcyl.commands.options import PLANT_OPTIONS

    assert set(PLANT_OPTIONS) == set(Plant.names()) - {"g"}


def test_evaluate_takes_the_realism_options():
    import json

    out = cli(
        "evaluate", "--controller", "su", "--task", "v2h", "--backend", "analytic", "--json",
        "--viscous", "3e-5", "--rolling-resistance", "1e-4", "--actuator-lag", "0.005", "--friction", "0.8",
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert (result["viscous"], result["rolling_resistance"], result["actuator_lag"], result["friction"]) == (
        3e-5, 1e-4, 0.005, 0.8
    )  # fmt: skip
    assert result["settling_time"] is not None and result["contact"] == "rolling"
    from mjcyl.evaluate import table

    text = table({**result, "actuation": "field", "magnet_angle": 0.5})
    assert "plant: actuation field, viscous 3e-05 N m s/rad, rolling_resistance 0.0001 m, friction 0.8" in text
    assert "actuator_lag 0.005 s, magnet_angle 0.5 rad" in text


def test_evaluate_takes_any_start_and_target():
    """SU from the h2v start to a target a revolution on (π/2 + 2π, the major axis: unstable), and from
    another start back to rest on the minor axis, at rest and rolling toward it: each settles where it
    was told, the truth says, and the head start toward the target lowers the ISE."""
    import json

    ise = []
    for start, speed, target in ((None, None, math.pi / 2 + 2 * math.pi), (0.4, None, -math.pi), (0.4, -2.0, -math.pi)):
        given = [*(["--theta0", str(start)] if start is not None else []), "--theta-ref", str(target)]
        given += ["--omega0", str(speed)] if speed is not None else []
        out = cli("evaluate", "--controller", "su", "--task", "h2v", "--backend", "analytic", "--json", *given)
        assert out.returncode == 0, out.stderr
        result = json.loads(out.stdout)
        assert result["theta_ref"] == target and result["theta0"] == (start if start is not None else 0.0)
        assert result["omega0"] == (speed or 0.0)
        assert result["settling_time"] is not None and result["error_band"] < 0.02, result
        ise.append(result["ise"])
    assert ise[2] < ise[1]
    assert cli("evaluate", "--controller", "su", "--theta-ref", "1e9").returncode == 2  # past |θ| ≤ 32π


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--viscous=-1e-5"], "must be a finite number >= 0"),
        (["--friction", "0"], "must be a finite number > 0"),
        (["--actuation", "magnetic"], "invalid choice"),
        (["--magnet-angle", "0.5"], "magnet_angle is for actuation='field'"),
        (["--tau-rate-max", "0.1", "--actuator-lag", "0.005"], "one actuator model at a time"),
        (["--levels", "5"], "--levels is for --controller dp"),
    ],
)
def test_bad_realism_options_are_one_line_errors(args, message):
    out = cli("evaluate", "--controller", "su", "--task", "v2h", "--backend", "analytic", *args)
    assert out.returncode == 2 and message in out.stderr and "Traceback" not in out.stderr, out.stderr


def test_dp_levels_must_be_odd_and_the_slew_limit_is_no_dp_model():
    for args, message in (
        (["--levels", "4"], "levels must be an odd integer >= 3"),
        (["--tau-rate-max", "0.1"], "the DP does not model a slew limit"),
    ):
        out = cli("evaluate", "--controller", "dp", "--task", "v2h", "--backend", "analytic", *args)
        assert out.returncode == 2 and message in out.stderr and "Traceback" not in out.stderr, out.stderr


def test_evaluate_takes_the_sensor_options():
    import json

    out = cli("evaluate", "--controller", "su", "--task", "v2h", "--backend", "analytic", "--json",
               "--sensor-noise", "0.002,0.05", "--latency", "1", "--seed", "4")  # fmt: skip
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert (result["sensor_noise"], result["latency"], result["seed"]) == ([0.002, 0.05], 1, 4)
    bad = cli("evaluate", "--controller", "su", "--task", "v2h", "--sensor-noise", "0.002")
    assert bad.returncode == 2 and "SIGMA_THETA,SIGMA_OMEGA" in bad.stderr and "Traceback" not in bad.stderr
