"""Hostile caches and killed runs: a DP table or a stored study cell that is not what it must be is
solved or run again with a warning naming its file (or refused by name), never used; a runs.json that
is not a log is set aside, not lost; a killed study leaves no scratch behind and its run in runs.json."""

from __future__ import annotations

import concurrent.futures
import json
import os
import re
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import textwrap
import time
import warnings
import zipfile
from io import BytesIO
from pathlib import Path

import numpy as np
import pytest

from mjcyl.study import Cell, cells, load_cell, run_cells
from mjcyl.study.cases import Case
from mjcyl.study.cells import RUNS_LOG, TRAJECTORY_FIELDS, cell_path, is_done, load_runs, record_run, store_cell
from mjcyl.study.grid import BACKENDS

TINY = {"shape": (21, 11), "horizon": 16, "progress": False}  # a solve of a few ms
FAST = Cell("su", "v2h", 0.020, 0.034)  # the fake work stores it at once ...
SLOW = Cell("dp", "v2h", 0.020, 0.034)  # ... and sleeps on this one until killed
SLOW_S = 60.0


# -- the DP's cache -----------------------------------------------------------------------------
# The DP is imported where it is used: the study's workers below import this module, and with
# mjcyl.control they would import torch too, seconds each.
@pytest.fixture
def table(tmp_path):
    """A good cached table of v2h (tiny grid and horizon): the call's arguments, its file, the solution."""
    from mjcyl.control import dp
    from mjcyl.env import EllipticCylinderEnv

    env = EllipticCylinderEnv(task="v2h", backend="analytic")
    args = (env.plant, env.theta0, env.theta_ref)
    solution = dp.cached_solve(*args, **TINY, directory=tmp_path)
    (path,) = (tmp_path / "dp").glob("*.npz")
    return args, path, solution


def _meta(path: Path) -> str:
    with np.load(path) as data:
        return str(data["meta"])


def _store(path: Path, q: np.ndarray, meta: str) -> None:
    np.savez_compressed(path, q=q, meta=np.array(meta))


def _npy(array: np.ndarray) -> bytes:
    buffer = BytesIO()
    np.lib.format.write_array(buffer, array)
    return buffer.getvalue()


def _declared_size_bomb(path: Path, q: np.ndarray, meta: str) -> None:
    """A zip whose q.npy says, in the central directory, that it unpacks to almost 4 GB."""
    buffer = BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:  # small: no zip64 fields
        archive.writestr("meta.npy", _npy(np.array(meta)))
        archive.writestr("q.npy", _npy(q))
    data = bytearray(buffer.getvalue())
    entry = data.index(b"PK\x01\x02")  # the central directory's entries: the name follows at 46
    while data[entry + 46 : entry + 46 + struct.unpack_from("<H", data, entry + 28)[0]] != b"q.npy":
        entry = data.index(b"PK\x01\x02", entry + 4)
    struct.pack_into("<I", data, entry + 24, 0xFFFFFFF0)  # the uncompressed size
    path.write_bytes(bytes(data))


def _lying_header(path: Path, q: np.ndarray, meta: str) -> None:
    """A q.npy whose header declares a 3 x 100000 x 100000 float64 table (240 GB) and holds 8 bytes."""
    header = BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (3, 10**5, 10**5)})
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("meta.npy", _npy(np.array(meta)))
        archive.writestr("q.npy", b"\x93NUMPY\x01\x00" + header.getvalue()[8:] + bytes(8))


def _other_cylinders(path: Path, q: np.ndarray, meta: str) -> None:
    from mjcyl.control import dp
    from mjcyl.env import EllipticCylinderEnv

    env = EllipticCylinderEnv(task="v2h", backend="analytic", mass=0.025)
    elsewhere = path.parent / "elsewhere"
    dp.cached_solve(env.plant, env.theta0, env.theta_ref, **TINY, directory=elsewhere)
    (other,) = (elsewhere / "dp").glob("*.npz")
    shutil.copyfile(other, path)


ATTACKS = {
    "nan": lambda path, q, meta: _store(path, np.where(q == q.max(), np.nan, q).astype(q.dtype), meta),
    "inf": lambda path, q, meta: _store(path, np.where(q == q.min(), np.inf, q).astype(q.dtype), meta),
    "boolean": lambda path, q, meta: _store(path, q > q.mean(), meta),
    "integer": lambda path, q, meta: _store(path, (1e3 * q).astype(np.int32), meta),
    "another cylinder's": _other_cylinders,
    "wrong shape": lambda path, q, meta: _store(path, q[:, :-1], meta),
    "wrong meta": lambda path, q, meta: _store(path, q, meta.replace('"horizon": 16', '"horizon": 2048')),
    "meta not json": lambda path, q, meta: _store(path, q, meta[:-5]),
    "no meta": lambda path, q, meta: np.savez_compressed(path, q=q),
    "truncated": lambda path, q, meta: path.write_bytes(path.read_bytes()[: path.stat().st_size // 2]),
    "empty": lambda path, q, meta: path.write_bytes(b""),
    "zip bomb (declared size)": _declared_size_bomb,
    "zip bomb (declared shape)": _lying_header,
}


@pytest.mark.parametrize("attack", list(ATTACKS))
def test_a_bad_dp_table_is_solved_again_with_a_warning_naming_it(table, attack):
    from mjcyl.control import dp

    args, path, solution = table
    ATTACKS[attack](path, solution.q, _meta(path))
    with pytest.warns(UserWarning, match=re.escape(repr(str(path)))) as caught:
        again = dp.cached_solve(*args, **TINY, directory=path.parent.parent)
    assert "solved again" in str(caught[0].message)
    assert again.q.dtype == solution.q.dtype and np.array_equal(again.q, solution.q)  # a fresh solve's table
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # and it was stored over the bad one: read back, no warning
        read = dp.cached_solve(*args, **TINY, directory=path.parent.parent)
    np.testing.assert_array_equal(read.q, solution.q)


def test_a_good_dp_table_is_read_without_solving(table, monkeypatch):
    from mjcyl.control import dp

    args, path, solution = table
    assert solution.q.shape == dp.table_shape(solution.grid, 3)
    monkeypatch.setattr(dp, "solve", lambda *a, **k: pytest.fail("solved again instead of reading the cache"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read = dp.cached_solve(*args, **TINY, directory=path.parent.parent)
    assert read.q.dtype == np.float32 and np.array_equal(read.q, solution.q)
    assert (read.sweeps, read.changed, read.seconds) == (solution.sweeps, solution.changed, solution.seconds)


# -- stored study cells --------------------------------------------------------------------------
def fake_result(cell: Cell, steps: int = 4) -> dict:
    """What run_cell hands back, in small: both backends' metrics and trajectories of `steps` steps."""
    metrics = {"ise": 0.5, "itse": 0.2, "error_band": 0.01, "mean_reward": 0.9, "theta_ref": 1.5, "theta0": 0.0}
    metrics |= {"tau_max": 1e-3, "settling_time": 0.02, "diverged": False, "steps": steps}
    arrays = {name: np.linspace(0.0, 1.0, steps + (name != "tau")) for name in TRAJECTORY_FIELDS}
    return {
        "key": cell.key,
        "cell": cell.to_dict(),
        "evaluations": {backend: dict(metrics) for backend in BACKENDS},
        "trajectories": {backend: dict(arrays) for backend in BACKENDS},
        "wall_s": 0.1,
    }


def fake_work(cell: Cell) -> dict:
    """A cell's work in a worker: a scratch folder as run_cell's, and on SLOW a long sleep."""
    with tempfile.TemporaryDirectory(prefix=f"mjcyl-{cell.key}-") as scratch:
        (Path(scratch) / "partial").write_bytes(bytes(1000))
        if cell == SLOW:
            time.sleep(SLOW_S)
    return fake_result(cell)


def _edit(path: Path, change) -> None:
    record = json.loads(path.read_text())
    change(record)
    path.write_text(json.dumps(record))


def _npz_without(path: Path, member: str) -> None:
    with np.load(path) as data:
        kept = {name: data[name] for name in data.files if name != member}
    np.savez_compressed(path, **kept)


def _npz_with(path: Path, member: str, values: np.ndarray) -> None:
    with np.load(path) as data:
        arrays = {name: data[name] for name in data.files}
    np.savez_compressed(path, **{**arrays, member: values})


CELL_ATTACKS = {
    "not json": lambda path: path.write_text(path.read_text()[:-10]),
    "empty": lambda path: path.write_text(""),
    "not an object": lambda path: path.write_text("[1, 2]"),
    "no evaluations": lambda path: _edit(path, lambda r: r.pop("evaluations")),
    "a backend missing": lambda path: _edit(path, lambda r: r["evaluations"].pop("mujoco")),
    "no ise": lambda path: _edit(path, lambda r: r["evaluations"]["analytic"].pop("ise")),
    "ise a string": lambda path: _edit(path, lambda r: r["evaluations"]["mujoco"].update(ise="0.5")),
    "diverged a number": lambda path: _edit(path, lambda r: r["evaluations"]["mujoco"].update(diverged=0)),
    "ise NaN": lambda path: _edit(path, lambda r: r["evaluations"]["analytic"].update(ise=float("nan"))),
    "ise infinite": lambda path: path.write_text(path.read_text().replace('"ise": 0.5', '"ise": 1e999', 1)),
    "wall_s missing": lambda path: _edit(path, lambda r: r.pop("wall_s")),
    "another cell's record": lambda path: path.write_text(path.with_name("other.json").read_text()),
    "its cell another": lambda path: _edit(path, lambda r: r["cell"].update(mass=0.025)),
    "its key another": lambda path: _edit(path, lambda r: r.update(key="su-v2h-m25-a34-b26")),
    "npz missing": lambda path: path.with_suffix(".npz").unlink(),
    "npz truncated": lambda path: path.with_suffix(".npz").write_bytes(path.with_suffix(".npz").read_bytes()[:300]),
    "npz empty": lambda path: path.with_suffix(".npz").write_bytes(b""),
    "npz member missing": lambda path: _npz_without(path.with_suffix(".npz"), "mujoco_tau"),
    "npz too short": lambda path: _npz_with(path.with_suffix(".npz"), "analytic_theta", np.zeros(3)),
    "npz NaN": lambda path: _npz_with(path.with_suffix(".npz"), "analytic_x", np.full(5, np.nan)),
    "npz of strings": lambda path: _npz_with(path.with_suffix(".npz"), "analytic_t", np.array(["a"] * 5)),
}


@pytest.fixture
def stored(tmp_path):
    """A good stored FAST cell in tmp_path (and another cell's record beside it, for copying)."""
    path = store_cell(tmp_path, fake_result(FAST))
    other = Cell("su", "v2h", 0.025, 0.034)
    shutil.copyfile(store_cell(tmp_path, fake_result(other)), path.with_name("other.json"))
    return path


@pytest.mark.parametrize("attack", list(CELL_ATTACKS))
def test_a_bad_stored_cell_is_not_done_and_refused_by_name(tmp_path, stored, attack):
    CELL_ATTACKS[attack](stored)
    with pytest.warns(UserWarning, match=re.escape(repr(str(stored)))) as caught:
        assert not is_done(tmp_path, FAST)
    assert "run again" in str(caught[0].message)
    with pytest.raises(ValueError) as error:
        load_cell(stored)
    message = str(error.value)
    assert str(stored) in message and "delete it" in message and "mjcyl reproduce" in message
    assert "\n" not in message


def test_a_good_stored_cell_is_done_and_read_as_stored(tmp_path, stored):
    result = fake_result(FAST)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert is_done(tmp_path, FAST)
        record = load_cell(stored)
    assert {k: v for k, v in record.items() if k != "trajectories"} == json.loads(stored.read_text())
    for backend in BACKENDS:
        for name in TRAJECTORY_FIELDS:
            np.testing.assert_array_equal(record["trajectories"][backend][name], result["trajectories"][backend][name])
    assert "trajectories" not in load_cell(stored, trajectories=False)


def test_a_robustness_case_is_checked_as_a_case(tmp_path):
    case = Case("su", "h2v", "analytic", plant=(("mass", 0.025),), latency=1)
    record = {
        "key": case.key,
        "cell": case.to_dict(),
        "success": True,
        "ise": 1.5,
        "settling_time": 0.7,
        "error_band": 0.01,
    }
    path = store_cell(tmp_path, {**record, "torque_variation": 3.0, "trajectories": {}})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert is_done(tmp_path, case)
        assert load_cell(path, trajectories=False)["ise"] == 1.5
    _edit(path, lambda r: r["cell"].update(latency=2))  # another case's record under this case's name
    with pytest.warns(UserWarning, match=re.escape(repr(str(path)))):
        assert not is_done(tmp_path, case)
    with pytest.raises(ValueError, match="another cell"):
        load_cell(path, trajectories=False)
    _edit(path, lambda r: r["cell"].update(latency=1) or r.update(metrics={"ise": "1.5"}))  # a scorecard's metrics
    with pytest.raises(ValueError, match="metrics"):
        load_cell(path, trajectories=False)


def test_a_bad_stored_cell_is_run_again_and_stored_over(tmp_path, stored):
    CELL_ATTACKS["ise NaN"](stored)
    with pytest.warns(UserWarning, match=re.escape(repr(str(stored)))):
        counts = run_cells([FAST], tmp_path, progress=False, work=fake_work)
    assert counts == {"run": 1, "skipped": 0, "failed": []}
    assert load_cell(stored)["evaluations"]["analytic"]["ise"] == 0.5


# -- runs.json -----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "text", ["[{", "{}", '[{"started": "x"}]', '[{"started": "x", "wall_s": NaN}]', "[1]", '[{"wall_s": "1"}]']
)
def test_a_bad_runs_log_is_read_as_none_and_kept_aside(tmp_path, text):
    path = tmp_path / RUNS_LOG
    path.write_text(text)
    with pytest.warns(UserWarning, match=re.escape(repr(str(path)))):
        assert load_runs(tmp_path) == []
    entry = {"started": "2026-01-01T00:00:00+00:00", "wall_s": 1.0, "executor": "local", "workers": 1}
    entry |= {"cells_run": 1, "skipped": 0, "failed": 0, "cpus": 2, "status": "finished", "id": "1-a"}
    with pytest.warns(UserWarning, match=r"kept as .*runs\.json\.bad"):
        record_run(tmp_path, entry)
    assert (tmp_path / f"{RUNS_LOG}.bad").read_text() == text  # not lost
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert load_runs(tmp_path) == [entry]
    path.write_text(text)  # bad again: the first copy aside stays
    with pytest.warns(UserWarning, match=r"kept as .*runs\.json\.bad\.1"):
        record_run(tmp_path, entry)
    assert (tmp_path / f"{RUNS_LOG}.bad").read_text() == text


def test_drivers_that_record_at_once_keep_every_entry(tmp_path, monkeypatch):
    """Two drivers in one folder each read runs.json, change it and write it back: they take turns
    (files.locked), so neither writes over the other's entry. Each read here waits a little, so without
    the turns most entries would be lost; four threads also make some wait on a lock file its holder
    has just removed. No lock file is left."""
    read = cells._read_runs

    def slow_read(path):
        runs = read(path)
        time.sleep(0.002)
        return runs

    monkeypatch.setattr(cells, "_read_runs", slow_read)
    base = {"started": "2026-01-01T00:00:00+00:00", "wall_s": 1.0, "executor": "local", "workers": 1}
    base |= {"cells_run": 1, "skipped": 0, "failed": 0, "cpus": 2, "status": "running"}
    ids = [f"{driver}-{k}" for driver in range(4) for k in range(10)]
    with concurrent.futures.ThreadPoolExecutor(4) as pool:
        list(pool.map(lambda run: record_run(tmp_path, base | {"id": run}), ids))
    assert sorted(run["id"] for run in load_runs(tmp_path)) == sorted(ids)
    assert sorted(path.name for path in tmp_path.iterdir()) == [RUNS_LOG]


# -- a killed study ------------------------------------------------------------------------------
def _start_study(out: Path, tag: str) -> subprocess.Popen:
    """`mjcyl reproduce` in small: run_cells of FAST and SLOW with the fake work, in a driver of its own,
    on two workers; its system temporary folder is one of the test's own, to see nothing lands there."""
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from test_hostile_caches import FAST, SLOW, fake_work
        from mjcyl.study import run_cells
        if __name__ == "__main__":
            run_cells([FAST, SLOW], {str(out)!r}, workers=2, progress=False, work=fake_work)
    """)
    system_tmp = out.parent / "system-tmp"
    system_tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(system_tmp), "MJCYL_TEST_STUDY": tag}
    proc = subprocess.Popen([sys.executable, "-c", script], env=env)
    deadline = time.monotonic() + 60
    try:
        while not (_recorded(out) == 1 and list(out.glob(f".scratch/*/mjcyl-{SLOW.key}-*/partial"))):
            assert proc.poll() is None and time.monotonic() < deadline, "the study never got going"
            time.sleep(0.1)
    except BaseException:
        proc.kill()
        raise
    return proc


def _recorded(out: Path) -> int:
    """How many stored cells runs.json's entry counts so far (FAST's, once it is stored and noted)."""
    path = out / RUNS_LOG
    return json.loads(path.read_text())[0]["cells_run"] if path.is_file() else 0


def _study_processes(tag: str) -> list[int]:
    """The processes whose environment has MJCYL_TEST_STUDY=tag (the driver and its workers), from /proc."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                environ = Path(f"/proc/{entry}/environ").read_bytes().split(b"\0")
            except OSError:
                continue
            if f"MJCYL_TEST_STUDY={tag}".encode() in environ:
                found.append(int(entry))
    return found


def _no_workers_left(tag: str) -> None:
    deadline = time.monotonic() + 10
    while _study_processes(tag) and time.monotonic() < deadline:
        time.sleep(0.1)
    leftover = _study_processes(tag)
    for pid in leftover:
        os.kill(pid, signal.SIGKILL)
    assert not leftover, "a worker outlived the driver"


def _the_run(out: Path) -> dict:
    (run,) = json.loads((out / RUNS_LOG).read_text())
    return run


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers die with the driver on Linux (prctl)")
@pytest.mark.slow
def test_a_sigterm_leaves_no_scratch_and_records_the_run_as_interrupted(tmp_path):
    out = tmp_path / "study"
    proc = _start_study(out, str(tmp_path))
    assert _the_run(out)["status"] == "running" and _the_run(out)["cells_run"] == 1  # recorded as it goes
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) != 0
    _no_workers_left(str(tmp_path))
    assert not (out / ".scratch").exists()  # the driver's finally removed it, workers stopped first
    assert list((tmp_path / "system-tmp").iterdir()) == []
    run = _the_run(out)
    assert run["status"] == "interrupted" and run["cells_run"] == 1 and run["failed"] == 0 and run["wall_s"] > 0
    assert is_done(out, FAST) and not cell_path(out, SLOW).exists()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers die with the driver on Linux (prctl)")
@pytest.mark.slow
def test_a_sigkill_leaves_scratch_that_the_next_run_removes_and_marks_interrupted(tmp_path):
    out = tmp_path / "study"
    proc = _start_study(out, str(tmp_path))
    proc.kill()
    proc.wait(timeout=30)
    _no_workers_left(str(tmp_path))
    assert list(out.glob(f".scratch/*/mjcyl-{SLOW.key}-*"))  # the kill gave no chance to remove it
    assert list((tmp_path / "system-tmp").iterdir()) == []  # and none of it is in the system's temp folder
    assert _the_run(out)["status"] == "running" and _the_run(out)["cells_run"] == 1
    assert run_cells([FAST], out, progress=False, work=fake_work) == {"run": 0, "skipped": 1, "failed": []}
    assert not (out / ".scratch").exists()
    run = _the_run(out)
    assert run["status"] == "interrupted" and run["cells_run"] == 1


def test_a_run_beside_a_live_one_spares_its_scratch(tmp_path):
    """Another driver on the same folder, alive (its lock held): its run and scratch are left alone."""
    from mjcyl.study import executors

    run, lock = executors._hold(tmp_path / executors.SCRATCH)
    (tmp_path / executors.SCRATCH / run).mkdir()
    entry = {"started": "2026-01-01T00:00:00+00:00", "wall_s": 0.0, "executor": "local", "workers": 1}
    record_run(tmp_path, entry | {"cells_run": 0, "skipped": 0, "failed": 0, "cpus": 2, "status": "running", "id": run})
    try:
        assert run_cells([FAST], tmp_path, progress=False, work=fake_work)["run"] == 1
        assert (tmp_path / executors.SCRATCH / run).is_dir()
        first, second = json.loads((tmp_path / RUNS_LOG).read_text())
        assert first["status"] == "running" and second["status"] == "finished" and second["cells_run"] == 1
    finally:
        executors._release(tmp_path / executors.SCRATCH, run, lock)
    assert not (tmp_path / executors.SCRATCH).exists()
