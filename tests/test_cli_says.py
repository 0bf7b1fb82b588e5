"""What the CLI says (issue 28 §5): a bad output path at once, the cost of long runs before they start,
progress bars that name the work and are honest about when it ends, a training's unmet criterion,
"never" for an episode that did not settle, the policy played, and help that matches the options."""

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time

import pytest

from mjcyl.cli import main


def _unwritable(tmp_path):
    """A folder no write gets into: root writes through chmod, but not into /proc."""
    if os.geteuid() == 0:
        return "/proc"
    folder = tmp_path / "read-only"
    folder.mkdir()
    folder.chmod(0o500)
    return str(folder)


@pytest.mark.parametrize("command", ["render", "demo"])
def test_an_unwritable_output_fails_at_once_before_any_episode(tmp_path, monkeypatch, capsys, command):
    import mjcyl.evaluate
    import mjcyl.render

    def never(*args, **kwargs):
        pytest.fail("an episode or a frame came before the output was checked")

    monkeypatch.setattr(mjcyl.evaluate, "evaluate", never)
    monkeypatch.setattr(mjcyl.render, "render_video", never)
    folder = _unwritable(tmp_path)
    argv = {
        "render": ["render", "--controller", "su", "--backend", "analytic", "--out", f"{folder}/x.mp4"],
        "demo": ["demo", "--backend", "analytic", "--out-dir", folder],
    }[command]
    start = time.perf_counter()
    assert main(argv) == 2
    assert time.perf_counter() - start < 2.0  # an episode and its video take tens of seconds
    out = capsys.readouterr()
    lines = out.err.strip().splitlines()
    assert out.out == "" and len(lines) == 1 and f"cannot write into '{folder}'" in lines[0], out.err
    assert not [p for p in os.listdir(folder) if p.startswith(".mjcyl-write-check")]


def _stop_at(monkeypatch, capsys, module, name: str) -> dict:
    """Replace module.name (the runner) by one that records what was said before it and the arguments
    it got, then stops the command (as Ctrl-C would): nothing runs."""
    seen = {}

    def runner(*args, **kwargs):
        seen.update(err=capsys.readouterr().err, args=args, kwargs=kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(module, name, runner)
    return seen


def test_a_bare_reproduce_says_its_cost_before_it_starts(tmp_path, monkeypatch, capsys):
    import mjcyl.study

    seen = _stop_at(monkeypatch, capsys, mjcyl.study, "run_cells")
    assert main(["reproduce", "--out", str(tmp_path)]) == 130
    (line,) = [line for line in seen["err"].splitlines() if "cells to run" in line]
    assert line.startswith("mjcyl reproduce: 128 cells to run (full grid, 3 seeds)")
    assert re.search(rf"about [\d.]+ (h|min) on {os.cpu_count()} worker", line), line
    assert "for a smaller run: --seeds 1 (" in line and "--grid tables (" in line and "--grid quick (" in line
    assert main(["reproduce", "--out", str(tmp_path), "--workers", "2"]) == 130
    assert "about 6.0 h on 2 worker(s)" in seen["err"]  # the --grid help's measured 6 h on 2 cores


def test_a_bare_robustness_says_its_cost_and_what_each_case_is(tmp_path, monkeypatch, capsys):
    import mjcyl.study.executors

    seen = _stop_at(monkeypatch, capsys, mjcyl.study.executors, "run_cells")
    assert main(["robustness", "--controller", "su", "--out", str(tmp_path), "--workers", "2"]) == 130
    (line,) = [line for line in seen["err"].splitlines() if "cases to run" in line]
    # 43 sweep episodes (the axes' nominal points are one, latency 0 with the lab's noise is sigma_theta's 2 mrad)
    assert line.startswith("robustness: 264 cases to run (143 episodes, 121 oracles)")
    assert re.search(r"about \d+ min on 2 worker", line) and "for a smaller run: --lab-size" in line, line
    cases = seen["args"][0]
    assert seen["kwargs"]["desc"] == "robustness su h2v analytic"
    labels = {seen["kwargs"]["describe"](case) for case in cases}
    assert {"nominal", "mass 0.015 kg", "latency 4 steps", "latency_noisy 4 steps", "lab cylinder 99"} <= labels
    assert "oracle, nominal" in labels
    assert "oracle, lab cylinder 0" in labels and not labels & {case.key for case in cases}  # no hash


STORED = {"success": True, "ise": 1.0, "settling_time": 0.5, "error_band": 0.01}  # a robustness case's record


def test_an_interrupted_robustness_run_records_what_ran_and_its_bar_names_the_cases(tmp_path, monkeypatch, capsys):
    """The runs are recorded as cells are stored (mjcyl.study.cells.record_run): 5 of 12 ran, not 12."""
    import mjcyl.study.executors
    from mjcyl.study.cells import load_runs

    def five_then_ctrl_c(cells, workers, address, work, scratch):
        for i, case in enumerate(cells):
            if i == 5:
                raise KeyboardInterrupt
            yield case, {"key": case.key, "cell": case.to_dict(), "trajectories": {}, **STORED}

    monkeypatch.setattr(mjcyl.study.executors, "_local", five_then_ctrl_c)
    argv = ["robustness", "--controller", "su", "--axes", "mass", "--lab-size", "1", "--out", str(tmp_path)]
    assert main([*argv, "--workers", "1"]) == 130
    (run,) = load_runs(tmp_path)
    assert (run["status"], run["cells_run"]) == ("interrupted", 5)
    assert len(list((tmp_path / "cells").glob("*.json"))) == 5
    bar = capsys.readouterr().err
    assert "robustness su h2v analytic" in bar and re.search(r"oracle, mass 0\.0\d+ kg", bar), bar
    assert "su-h2v-analytic-" not in bar  # no case's hash


def test_the_training_bar_shows_the_budget_as_a_ceiling_and_the_rule_s_patience(tmp_path):
    from mjcyl.training.callbacks import EpisodeLog, Evaluation, StoppingRule

    log = EpisodeLog(tmp_path / "log.csv", None, 1.0, 1_000_000, progress=False)
    rule = StoppingRule(patience=20, min_gain=0.01)
    Evaluation({}, 5000, tmp_path / "best.zip", rule, log, tmp_path / "eval.csv")  # shows its rule on the bar
    assert log.may_stop_early and log.rule_note() == "paper not beaten yet: the budget is a ceiling"
    beaten = {"beats_paper": True, "ise": 0.9, "timesteps": 5000, "wall_s": 1.0}
    rule.update(beaten)
    assert log.rule_note() == "paper beaten: stops after 21 more evals (105,000 steps) without a 1 % gain"
    for _ in range(5):
        rule.update(beaten)  # no gain
    assert "stops after 16 more evals (80,000 steps)" in log.rule_note()
    never = EpisodeLog(tmp_path / "other.csv", None, 1.0, 1000, progress=False)
    never.follow(StoppingRule(patience=-1, min_gain=0.0), 5000)
    assert not never.may_stop_early and never.rule_note() == ""  # the budget is the run's length: ETA kept


@pytest.mark.slow
def test_a_training_that_misses_its_criterion_says_so_last_and_its_bar_has_no_eta(tmp_path, capsys):
    from mjcyl.training import train
    from mjcyl.training.config import TD3

    tiny = TD3.replace(learning_starts=1000, eval_freq=2000, checkpoint_freq=100_000, buffer_size=10_000)
    summary = train("h2v", config=tiny.replace(net_arch=(32, 32)), timesteps=4000, out=tmp_path, progress=True)
    out = capsys.readouterr()
    assert not summary["best"]["beats_paper"]
    lines = out.out.strip().splitlines()
    assert lines[-2].startswith("stopped after 4,000 env steps")
    assert lines[-1].startswith("best.zip does not meet the criterion: ")
    assert "ISE" in lines[-1] and "above the paper's DQN's 1" in lines[-1], lines[-1]
    bar = out.err.replace("\r", "\n")
    assert "4.00k/4.00k at most" in bar and "paper not beaten yet" in bar
    assert not re.search(r"\d\d:\d\d<", bar), bar[-500:]  # no time left toward a budget the rule may cut


def _unsettled(monkeypatch):
    """evaluate() as it is, but its episode enters the band at 20.47 s, 0.01 s before the end."""
    import mjcyl.evaluate

    real = mjcyl.evaluate.evaluate

    def late(*args, **kwargs):
        result, traj = real(*args, **kwargs)
        return {**result, "settling_time": 20.47}, traj

    monkeypatch.setattr(mjcyl.evaluate, "evaluate", late)


def test_evaluate_says_never_for_an_episode_that_settles_only_in_its_last_second(monkeypatch, capsys):
    _unsettled(monkeypatch)
    argv = ["evaluate", "--controller", "su", "--task", "v2h", "--backend", "analytic"]
    assert main([*argv, "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["settling_time"] is None and "only from 20.47 s" in result["settling_note"]
    assert main(argv) == 0
    (row,) = [line for line in capsys.readouterr().out.splitlines() if "settling_time" in line]
    assert "never (within 0.02 rad only from 20.47 s, in the episode's last 1 s)" in row


def test_the_header_names_the_policy_played(tmp_path, capsys):
    from mjcyl.control.shipped import shipped_policy

    mine = tmp_path / "mine.zip"
    shutil.copy(shipped_policy("v2h"), mine)
    base = ["evaluate", "--task", "v2h", "--backend", "analytic"]
    for args, head in (
        (["--controller", "dqn", "--policy", "robust"], "DQN (robust DQN, shipped v2h-robust.zip) on v2h"),
        (["--controller", "dqn", "--policy", str(mine)], f"DQN ({mine}) on v2h"),
        (["--controller", "td3"], "TD3 (shipped v2h-td3.zip) on v2h"),
    ):
        assert main([*base, *args]) == 0
        assert capsys.readouterr().out.startswith(head)


def _helps(command: str) -> dict[str, str]:
    from mjcyl.cli import build_parser

    subcommands = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return {a.option_strings[0]: a.help for a in subcommands.choices[command]._actions if a.option_strings}


def test_the_help_says_what_each_command_takes_and_its_defaults():
    from mjcyl.commands.train import CONFIG_BUDGETS
    from mjcyl.training.config import CONFIGS

    robustness = _helps("robustness")
    assert "--levels" not in robustness["--controller"] and "--levels" in _helps("evaluate")["--controller"]
    assert "dqn|sac|td3|ppo" in robustness["--policy"] and "'robust'" in robustness["--policy"]
    for command, default, other in (
        ("demo", "mujoco", "analytic"),
        ("evaluate", "mujoco", "analytic"),
        ("render", "mujoco", "analytic"),
        ("robustness", "analytic", "mujoco"),
        ("train", "analytic", "mujoco"),
    ):
        backend = _helps(command)["--backend"]
        assert backend.startswith(f"default {default} (") and other in backend, (command, backend)
    assert CONFIG_BUDGETS == {name: config.timesteps for name, config in CONFIGS.items()}
    config = " ".join(_helps("train")["--config"].split())
    for name, steps in CONFIG_BUDGETS.items():
        assert f"{name} {steps / 1e6:g} M" in config
    assert "a ceiling" in config and "listed under --config" in _helps("train")["--timesteps"]
    parse = "import sys; from mjcyl.cli import build_parser; build_parser().parse_args(['train']); "
    out = subprocess.run(
        [sys.executable, "-c", parse + "print('torch' in sys.modules)"], capture_output=True, text=True
    )
    assert out.stdout.strip() == "False", out.stderr  # parsing imports no torch, as cli.py keeps it
