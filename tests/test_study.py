"""The study (`mjcyl reproduce`): the grid, resume, a killed run, both executors, and the report."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from conftest import cli

from mjcyl import paper
from mjcyl.study import Cell, load_cell, run_cells, study_grid, write_report
from mjcyl.study.cells import cell_path

SU_V2H = Cell("su", "v2h", 0.020, 0.034)
SU_V2V = Cell("su", "v2v", 0.020, 0.034)


def test_the_grids():
    quick, tables, full = study_grid("quick"), study_grid("tables"), study_grid("full", seeds=3)
    for grid in (quick, tables, full):
        assert len({c.key for c in grid}) == len(grid)  # every cell has its own file
    # full: 7 cylinders x 2 sweep tasks + 2 default-only tasks = 16; SU and DP once, DQN x 2 backends x 3 seeds
    assert sum(c.method == "su" for c in full) == 16 and sum(c.method == "dqn" for c in full) == 16 * 2 * 3
    # quick: defaults (4 tasks) + the mass sweep (2 x 2), one seed; one MuJoCo-trained DQN (v2h)
    assert sum(c.method == "dp" for c in quick) == 8
    assert {c.seed for c in quick if c.method == "dqn"} == {0}
    assert [c.task for c in quick if c.train_backend == "mujoco"] == ["v2h"]
    # tables: every cylinder of the paper's Tables 2-4 (4 tasks at the defaults, h2v and h2h over both
    # sweeps), one seed, and everything of quick's, so a quick run resumes into it
    assert {(c.task, c.params) for c in tables if c.method == "dqn"} == {
        (task, (float(m), float(a))) for task, m, a in paper.TABLE2
    } | {(task, (20.0, 34.0)) for task in ("v2v", "v2h")}
    assert {c.key for c in quick} < {c.key for c in tables} and {c.seed for c in tables if c.seed is not None} == {0}
    assert sum(c.method == "dp" for c in tables) == 16 and len(tables) == 16 * 3 + 1
    with pytest.raises(ValueError, match="train_backend and seed"):
        Cell("dqn", "h2v", 0.02, 0.034)
    with pytest.raises(ValueError, match="method"):
        Cell("lqr", "h2v", 0.02, 0.034)


@pytest.fixture(scope="module")
def su_cells(tmp_path_factory):
    """SU_V2H and SU_V2V run once on the local pool's 2 workers: their folder, and what run_cells said."""
    out = tmp_path_factory.mktemp("su-cells")
    return out, run_cells([SU_V2H, SU_V2V], out, workers=2, progress=False)


@pytest.mark.slow
def test_resume_skips_stored_cells_and_redoes_missing_ones(tmp_path, su_cells):
    cells = [SU_V2H, SU_V2V]
    stored, counts = su_cells
    assert counts == {"run": 2, "skipped": 0, "failed": []}
    shutil.copytree(stored / "cells", tmp_path / "cells")  # that run's cells, here to be changed
    first = cell_path(tmp_path, SU_V2V).stat().st_mtime_ns
    assert run_cells(cells, tmp_path, workers=2, progress=False)["skipped"] == 2
    cell_path(tmp_path, SU_V2H).unlink()
    assert run_cells(cells, tmp_path, workers=2, progress=False) == {"run": 1, "skipped": 1, "failed": []}
    assert cell_path(tmp_path, SU_V2V).stat().st_mtime_ns == first
    record = load_cell(cell_path(tmp_path, SU_V2H))
    assert set(record["evaluations"]) == {"analytic", "mujoco"}
    assert record["trajectories"]["mujoco"]["theta"].shape == (2049,)


@pytest.mark.slow
def test_a_killed_run_loses_only_the_cells_in_flight(tmp_path):
    long = Cell("dqn", "h2v", 0.020, 0.034, train_backend="analytic", seed=0, timesteps=10_000_000)
    script = textwrap.dedent(f"""
        from mjcyl.study import Cell, run_cells
        if __name__ == "__main__":
            run_cells([Cell("su", "v2h", 0.020, 0.034), {long!r}], {str(tmp_path)!r}, workers=2, progress=False)
    """)
    scratch = tmp_path / "tmp"  # the killed worker's scratch folder stays here, not in /tmp
    scratch.mkdir()
    env = {**os.environ, "TMPDIR": str(scratch)}
    proc = subprocess.Popen([sys.executable, "-c", script], env=env)
    try:
        deadline = time.monotonic() + 120
        while not cell_path(tmp_path, SU_V2H).is_file():
            assert proc.poll() is None and time.monotonic() < deadline, "the short cell never finished"
            time.sleep(0.2)
    finally:
        proc.kill()  # the driver alone: its worker must die with it, not train on
        proc.wait()
    deadline = time.monotonic() + 10
    while _processes_with(f"TMPDIR={scratch}") and time.monotonic() < deadline:
        time.sleep(0.2)
    leftover = _processes_with(f"TMPDIR={scratch}")
    for pid in leftover:
        os.kill(pid, signal.SIGKILL)
    assert not leftover, "a worker outlived the driver"
    assert not cell_path(tmp_path, long).exists()
    json.loads(cell_path(tmp_path, SU_V2H).read_text())  # whole
    stored = sorted(p.name for p in (tmp_path / "cells").iterdir())
    assert stored == [f"{SU_V2H.key}.json", f"{SU_V2H.key}.npz"]  # nothing of the killed cell
    short = Cell("dqn", "v2h", 0.020, 0.034, train_backend="analytic", seed=0, timesteps=2_000)
    assert run_cells([SU_V2H, short], tmp_path, progress=False) == {"run": 1, "skipped": 1, "failed": []}


def _processes_with(variable: str) -> list[int]:
    """Processes whose environment holds `variable` (NAME=value), from /proc."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                environ = open(f"/proc/{entry}/environ", "rb").read().split(b"\0")
            except OSError:
                continue
            if variable.encode() in environ:
                found.append(int(entry))
    return found


@pytest.mark.slow
def test_the_ray_executor_gives_what_the_local_pool_gives(tmp_path, su_cells):
    pytest.importorskip("ray", reason="Ray is in the test extra; without it this executor cannot be tested")
    cells = [SU_V2H, SU_V2V]
    counts = run_cells(cells, tmp_path, executor="ray", workers=2, progress=False)
    assert counts == {"run": 2, "skipped": 0, "failed": []}
    for cell in cells:
        here, there = (load_cell(cell_path(d, cell))["evaluations"] for d in (su_cells[0], tmp_path))
        for evaluations in (here, there):  # the ms a step took are the machine's, not the controller's numbers
            for backend in evaluations.values():
                del backend["act_ms"]
        assert here == there  # the same deterministic controller, the same numbers


@pytest.mark.slow
def test_a_failing_cell_is_reported_and_the_others_go_on(tmp_path):
    bad = Cell("dqn", "v2h", 0.020, 0.034, train_backend="analytic", seed=0, timesteps=-5)
    counts = run_cells([SU_V2H, bad], tmp_path, workers=2, progress=False)
    assert counts["run"] == 1 and len(counts["failed"]) == 1 and bad.key in counts["failed"][0]
    assert cell_path(tmp_path, SU_V2H).is_file() and not cell_path(tmp_path, bad).exists()


@pytest.mark.slow
def test_the_report_shows_the_stored_numbers_beside_the_papers(tmp_path):
    cells = [Cell(m, "h2v", 0.020, 0.034) for m in ("su", "dp")]
    cells += [Cell("dqn", "h2v", 0.020, 0.034, train_backend=b, seed=0, timesteps=8192) for b in ("analytic", "mujoco")]
    assert not run_cells(cells, tmp_path, workers=2, progress=False)["failed"]
    (run,) = json.loads((tmp_path / "runs.json").read_text())  # this invocation: when, how long, how
    assert run["cells_run"] == 4 and run["workers"] == 2 and run["wall_s"] > 0
    text = write_report(tmp_path).read_text()
    assert f"{run['wall_s'] / 60:.1f} min of wall time in one invocation of `mjcyl reproduce` (2 workers" in text
    su = load_cell(cell_path(tmp_path, cells[0]))["evaluations"]
    dp = load_cell(cell_path(tmp_path, cells[1]))["evaluations"]
    for backend in ("analytic", "mujoco"):
        ratio = su[backend]["ise"] / dp[backend]["ise"]
        assert f"| {su[backend]['ise']:.3f} ({ratio:.2f}×) |" in text  # Table 3, our SU beside the DP
    assert f"| {paper.TABLE3[('h2v', 20, 34)]['SU'][0]:g} |" in text  # the paper's SU ISE
    assert f"| {paper.TABLE2[('h2v', 20, 34)][0]} |" in text  # Table 2's episode
    assert "## Transfer" in text and "| h2v | m 20 g, a 34 mm | mujoco |" in text
    for name in ("phase-su-h2v.png", "response-su-h2v.png", "training-h2v.png"):
        assert name in text
    for line in text.splitlines():
        if line.startswith("!["):
            assert (tmp_path / line.split("](")[1].rstrip(")")).is_file()


def test_cli_reproduce_says_what_is_wrong(tmp_path):
    out = cli("reproduce", "--address", "x:1", "--out", str(tmp_path))
    assert out.returncode == 2 and "--address is for --executor ray" in out.stderr
