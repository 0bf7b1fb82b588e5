"""mjcyl score: the protocol's cases, the combined score on made-up parts, and a scorecard for a
controller from outside the project, a good one and one that misbehaves."""

import json
import math
import shutil
from pathlib import Path

import pytest

from mjcyl.cli import main
from mjcyl.lab import NOMINAL
from mjcyl.study.robustness import run_case, sweep_case
from mjcyl.study.scorecard import (
    PARTS,
    RANGES,
    RESET_SPREAD,
    SCORE_STEPS,
    WEIGHTS,
    Protocol,
    axis_values,
    combined,
    reset_starts,
    task_cases,
)
from mjcyl.tasks import TASKS

EXAMPLE = Path(__file__).parent.parent / "docs" / "examples" / "pd_controller.py"


def test_combined_score_of_made_up_parts():
    parts = {"optimality": 0.5, "smoothness": 1.0, "robustness": 0.8, "lab": 0.25, "resets": 0.0}
    assert combined(parts) == pytest.approx(0.3 * 0.5 + 0.1 * 1.0 + 0.3 * 0.8 + 0.2 * 0.25 + 0.1 * 0.0)
    assert combined(dict.fromkeys(PARTS, 1.0)) == pytest.approx(1.0)  # the weights sum to 1
    assert sum(WEIGHTS.values()) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="need the parts"):
        combined({"optimality": 1.0})
    with pytest.raises(ValueError, match="in \\[0, 1\\]"):
        combined({**parts, "lab": 1.5})


def test_the_protocol_cases():
    assert len(axis_values("mass")) == 21 and axis_values("mass")[10] == NOMINAL.mass
    assert axis_values("latency") == (0, 1, 2, 3, 4)
    assert axis_values("tau_max")[0] == pytest.approx(0.75 * NOMINAL.tau_max)
    starts = reset_starts("v2h")
    assert starts == reset_starts("v2h") and len(starts) == 20 and reset_starts("v2h", 5) == starts[:5]
    assert all(abs(s - TASKS["v2h"].theta0) <= RESET_SPREAD for s in starts)
    cases = task_cases("su", "h2v", "analytic", Protocol())
    assert len(cases["axes"]) == 9 * 21 + 5 and len(cases["pulses"]) == 50 and len(cases["lab"]) == 100
    assert {c.steps for c in cases["lab"]} == {SCORE_STEPS}
    pulsed = cases["pulses"][3]
    assert pulsed.pulses == 3 and pulsed.seed == 3 and pulsed.oracle() == cases["nominal"][0].oracle()
    reset = cases["resets"][2]
    assert reset.oracle().theta0 == reset.theta0 == reset_starts("h2v")[2]
    with pytest.raises(ValueError, match="axes must be"):
        Protocol(axes=("colour",))
    with pytest.raises(ValueError, match="points"):
        Protocol(points=1)
    assert set(RANGES) == set(Protocol().axes)


def test_a_nominal_design_on_a_weaker_actuator_is_saturated_not_failed():
    # SU designed for 1e-3 N m asks for it; the true limit is 0.8e-3, where the env saturates it
    result = run_case(sweep_case("su", "h2v", "analytic", "tau_max", 0.8e-3, steps=150))
    assert result["failed"] is None and result["steps"] == 150


MISBEHAVING = """
import math
from mjcyl.control import Controller, Design, Reading


class Late(Controller):
    def act(self, r: Reading) -> float:
        return math.nan if r.t >= 0.05 else 0.0


def make(design: Design) -> Late:
    return Late()
"""


@pytest.mark.slow
def test_a_foreign_controller_gets_a_whole_scorecard_and_a_misbehaving_one_fails_its_cases(tmp_path, capsys):
    shutil.copy(EXAMPLE, tmp_path / "mine.py")
    (tmp_path / "late.py").write_text(MISBEHAVING)
    small = ["--tasks", "h2v", "--axes", "latency", "torque_response", "--points", "2", "--profiles", "2"]
    small += ["--lab-size", "0", "--resets", "0", "--out", str(tmp_path / "score"), "--workers", "2", "--json"]
    assert main(["score", "--controller", f"{tmp_path / 'mine.py'}:make", *small]) == 0
    card = json.loads(capsys.readouterr().out)
    h2v = card["tasks"]["h2v"]
    assert set(h2v["axes"]) == {"latency", "torque_response", "pulses"}
    assert h2v["axes"]["latency"]["values"] == [0, 4] and len(h2v["axes"]["pulses"]["success"]) == 2
    assert h2v["nominal"]["ise_ratio"] >= 1.0 and h2v["failures"] == []
    assert card["score"] == pytest.approx(combined(card["parts"])) and not card["protocol"]["standard"]
    folder = tmp_path / "score" / "scorecards" / "mine-make-analytic"
    assert json.loads((folder / "scorecard.json").read_text()) == card
    assert (folder / "scorecard.png").stat().st_size > 10_000 and "Score" in (folder / "scorecard.md").read_text()

    assert main(["score", "--controller", f"{tmp_path / 'late.py'}:make", *small]) == 0
    late = json.loads(capsys.readouterr().out)["tasks"]["h2v"]
    assert not any(late["axes"]["torque_response"]["success"]) and late["nominal"]["success"] is False
    assert late["failures"] and all("returned nan" in f for f in late["failures"])
    assert late["parts"]["optimality"] < 0.1 and math.isfinite(late["nominal"]["ise_ratio"])
    assert late["parts"]["smoothness"] == 0.0  # a torque that never moved, but no swing-up: no credit


def made_up(label: str, backend: str, part: float, standard: bool = True) -> dict:
    """A scorecard with every part `part`, of the shape mjcyl score writes."""
    parts = dict.fromkeys(PARTS, part)
    task = {
        "parts": parts,
        "nominal": {"ise_ratio": 1 / part, "torque_step_std": 1 - part, "act_ms": 0.1},
        "axes": {"mass": {"share": part, "values": [0.015, 0.025], "success": [True, False], "unit": "kg"}},
    }
    return {
        "controller": label.lower(),
        "label": label,
        "backend": backend,
        "parts": parts,
        "score": combined(parts),
        "tasks": {"h2v": task, "v2h": task},
        "protocol": {"standard": standard},
    }


def store(folder: Path, name: str, card: dict | str) -> None:
    (folder / "scorecards" / name).mkdir(parents=True)
    text = card if isinstance(card, str) else json.dumps(card)
    (folder / "scorecards" / name / "scorecard.json").write_text(text)


def test_the_leaderboard_ranks_stored_scorecards_and_regenerates_from_its_copies(tmp_path):
    source = tmp_path / "score"
    store(source, "a", made_up("SU", "analytic", 0.5))
    store(source, "b", made_up("DQN", "analytic", 0.8))
    store(source, "c", made_up("MPC", "mujoco", 0.6, standard=False))
    assert main(["leaderboard", "--from", str(source), "--out", str(tmp_path / "docs")]) == 0
    page = (tmp_path / "docs" / "leaderboard.md").read_text()
    assert page.index("[DQN]") < page.index("[SU]") < page.index("## mujoco") < page.index("[MPC]")
    assert "‡" in page and "mjcyl leaderboard --from" in page
    for figure in ("bars.png", "radar.png"):
        assert (tmp_path / "docs" / "leaderboard" / figure).stat().st_size > 10_000
    copies = tmp_path / "docs" / "leaderboard"
    assert sorted(p.parent.name for p in copies.glob("scorecards/*/scorecard.json")) == [
        "dqn-analytic",
        "mpc-mujoco",
        "su-analytic",
    ]
    assert main(["leaderboard", "--from", str(copies), "--out", str(tmp_path / "again")]) == 0
    regenerated = (tmp_path / "again" / "leaderboard.md").read_text()
    assert regenerated.replace(str(copies), "X").replace(str(tmp_path / "again"), "Y") == page.replace(
        str(source), "X"
    ).replace(str(tmp_path / "docs"), "Y")


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("not json", "is no scorecard"),
        ("[1, 2]", "not a JSON object"),
        (json.dumps({**made_up("SU", "analytic", 0.5), "score": 7}), "score is no number in"),
        (json.dumps({**made_up("SU", "analytic", 0.5), "backend": "gpu"}), "backend 'gpu'"),
        (json.dumps({**made_up("SU", "analytic", 0.5), "parts": {"lab": 1.0}}), "parts are not"),
        (json.dumps(made_up("SU", "analytic", 0.5)).replace("0.5,", "NaN,", 1), "holds NaN"),
        (json.dumps({**made_up("SU", "analytic", 0.5), "tasks": {"h2v": "x"}}), "no JSON object"),
    ],
)
def test_a_hostile_scorecard_is_refused_with_its_name(tmp_path, capsys, text, says):
    store(tmp_path, "bad", text)
    assert main(["leaderboard", "--from", str(tmp_path), "--out", str(tmp_path / "docs")]) == 2
    err = capsys.readouterr().err
    assert says in err and "bad" in err
    assert not (tmp_path / "docs" / "leaderboard.md").exists()


PICKY = """
from mjcyl.control import Controller, Design, Reading


class Zero(Controller):
    def act(self, r: Reading) -> float:
        return 0.0


def make(design: Design) -> Zero:
    if design.task.theta0 != 0.0:
        raise RuntimeError("no plan from there")
    return Zero()
"""


def test_a_controller_that_cannot_be_designed_for_a_start_fails_that_case(tmp_path):
    (tmp_path / "picky.py").write_text(PICKY)
    from mjcyl.controller_names import source_sha256
    from mjcyl.study.cases import Case

    spec = f"{tmp_path / 'picky.py'}:make"
    case = Case(spec, "h2v", "analytic", theta0=0.2, steps=100, source_sha256=source_sha256(spec))
    result = run_case(case)
    assert result["failed"].startswith("at its design: ") and "no plan from there" in result["failed"]
    assert result["success"] is False and result["steps"] == 0
    # the start's sample, and charged as standing there for the whole episode's 101: (pi/2 - 0.2)^2 x 0.01 s x 102
    assert result["ise"] == pytest.approx((math.pi / 2 - 0.2) ** 2 * 0.01 * 102)
    played = run_case(Case(spec, "h2v", "analytic", steps=100, source_sha256=source_sha256(spec)))
    assert played["failed"] is None and played["steps"] == 100
