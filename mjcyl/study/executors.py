"""Where cells run: a local process pool, or Ray (a local instance, or an existing cluster).

Both hand each cell to mjcyl.study.cells.run_cell in a worker and store its result here, in the
driver, as it comes back (store_cell): finished cells are skipped on a rerun, and a killed run
loses only the cells in flight.

A run leaves nothing behind however it ends: the local workers' temporary folders live in the
study's folder (DIR/.scratch/<run id>/), removed when the run ends, and by the next run if it was
killed outright (its lock, DIR/.scratch/<run id>.lock, is held by its driver while it lives; Ray's
workers, on other machines, keep their system's). SIGTERM interrupts the driver as Ctrl-C does. The
run is in DIR/runs.json from its start, updated as cells are stored (mjcyl.study.cells.record_run).
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import secrets
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Generator, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mjcyl.study.cells import is_done, mark_interrupted, record_run, run_cell, run_entry, store_cell
from mjcyl.study.grid import Cell

if TYPE_CHECKING:
    from mjcyl.study.cases import Case

try:
    import fcntl
except ImportError:  # Windows: no flock; a run there takes any other run's scratch for a dead one's
    fcntl = None  # type: ignore[assignment]  # the module or None: each use checks first

EXECUTORS = ("local", "ray")
SCRATCH = ".scratch"  # in the study's folder: each run's lock, and its local workers' temporary folders
# what _local and _ray yield: each cell as it finishes, with its result or the exception it raised
Outcomes = Generator[tuple["Cell | Case", "dict | BaseException"], None, None]


def run_cells(
    cells: list[Cell] | list[Case],
    out: Path,
    executor: str = "local",
    workers: int = 1,
    address: str | None = None,
    progress: bool = True,
    work: Callable[[Cell], dict] | Callable[[Case], dict] = run_cell,
    desc: str = "reproduce",
    describe: Callable[[Any], str] | None = None,
) -> dict:
    """Run the cells not yet stored in `out` (or stored unusable: is_done); returns how many ran and
    were skipped, and the failures (one line each: the other cells go on). The run is in runs.json
    from its start (see the module doc); SIGTERM or Ctrl-C stops the workers, removes their scratch,
    records the run as interrupted and raises KeyboardInterrupt. The progress bar names each cell as
    it finishes by describe(cell) (default: its key)."""
    if executor not in EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}; valid: {list(EXECUTORS)}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if executor == "local" and address is not None:
        raise ValueError("--address is for --executor ray")
    out = Path(out)
    locks = out.resolve() / SCRATCH
    _sweep(locks)  # what runs killed outright left
    mark_interrupted(out, lambda run: isinstance(run, str) and _held(locks / f"{run}.lock"))
    # is_done reads a robustness Case's record too (cells._read_cell), though annotated for a Cell
    todo = [cell for cell in cells if not is_done(out, cell)]  # type: ignore[arg-type]
    todo.sort(key=lambda cell: cell.cost, reverse=True)  # long cells first: the pool ends with short ones
    counts: dict = {"run": len(todo), "skipped": len(cells) - len(todo), "failed": []}
    if not todo:
        return counts
    started, clock = time.time(), time.perf_counter()
    run_id, lock = _hold(locks)
    scratch = locks / run_id if executor == "local" else None
    entry = run_entry(run_id, started, executor, workers, counts["skipped"])
    stored, status = 0, "interrupted"

    def note(now: str = "running") -> None:  # the run's entry in runs.json, as it stands
        wall_s = round(time.perf_counter() - clock, 1)
        entry.update(status=now, wall_s=wall_s, cells_run=stored, failed=len(counts["failed"]))
        record_run(out, entry)

    run = _local if executor == "local" else _ray
    bar = None
    try:
        record_run(out, entry)
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(cells), initial=counts["skipped"], unit="cell", desc=desc)
        with _sigterm_interrupts(), contextlib.closing(run(todo, workers, address, work, scratch)) as results:
            for cell, result in results:
                if isinstance(result, BaseException):  # reported, not stored: a rerun tries it again
                    counts["failed"].append(f"{cell.key}: {type(result).__name__}: {result}")
                    counts["run"] -= 1
                else:
                    store_cell(out, result)
                    stored += 1
                note()
                if bar is not None:
                    bar.set_postfix_str(describe(cell) if describe else cell.key, refresh=False)
                    bar.update()
        status = "finished"
    finally:
        if bar is not None:
            bar.close()
        try:
            note(status)
        finally:
            _release(locks, run_id, lock)
    return counts


# -- what a run will cost, said before it starts ------------------------------------------------------------
# s per study cell, by Cell.cost (its rank: DQN on MuJoCo, DQN, DP, SU): the tables grid measured 0.94 h of
# cell time for 17 DQNs, 16 DPs and 16 SUs (docs/reproduce-tables/report.md: 28.4 min on 2 workers), the
# quick grid 0.53 h; the full grid's ~6 h on 2 cores puts a DQN trained on MuJoCo at ~12 min
CELL_SECONDS = {3.0: 720.0, 2.0: 170.0, 1.0: 20.0, 0.0: 5.0}


def cell_seconds(cell: Cell) -> float:
    """A study cell's estimated wall time on one worker."""
    return CELL_SECONDS.get(cell.cost, max(CELL_SECONDS.values()))


def pending(cells: list, out: Path) -> list:
    """The cells with no record stored in `out` yet (by name only: run_cells reads each one it finds)."""
    return [cell for cell in cells if not (Path(out) / "cells" / f"{cell.key}.json").is_file()]


def wall_estimate(cells: list, workers: int, seconds: Callable[[Any], float]) -> float:
    """The wall time of `cells` on `workers` if each takes seconds(cell): longest first onto the least
    loaded worker, as run_cells hands them out."""
    loads = [0.0] * max(1, workers)
    for cost in sorted(map(seconds, cells), reverse=True):
        loads[loads.index(min(loads))] += cost
    return max(loads)


def duration(seconds: float) -> str:
    """'about 6.0 h', 'about 28 min', 'about 40 s'."""
    if seconds >= 5400:
        return f"about {seconds / 3600:.1f} h"
    return f"about {seconds / 60:.0f} min" if seconds >= 90 else f"about {seconds:.0f} s"


def _local(cells: list[Cell | Case], workers: int, address: str | None, work, scratch: Path | None) -> Outcomes:
    # spawn, not fork: workers start clean (no copied torch threads or GL state)
    context = multiprocessing.get_context("spawn")
    if scratch is not None:
        scratch.mkdir(parents=True, exist_ok=True)
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_start_worker, initargs=(scratch,))
    pending = {pool.submit(work, cell): cell for cell in cells}
    try:
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                cell = pending.pop(future)
                error = future.exception()
                yield cell, error if error is not None else future.result()
    finally:
        if pending:  # interrupted: end the cells in flight now, before their scratch is removed
            _kill_workers(pool)
        pool.shutdown(wait=True, cancel_futures=True)


def _ray(cells: list[Cell | Case], workers: int, address: str | None, work, scratch: Path | None) -> Outcomes:
    try:
        import ray
    except ImportError:
        raise RuntimeError("--executor ray needs Ray: pip install 'mjcyl[ray]'") from None
    started = not ray.is_initialized()
    if started:
        if address is None:  # a local instance with as many CPUs as workers
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        else:  # an existing cluster; its nodes need mjcyl installed
            ray.init(address=address, log_to_driver=False)
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(work)
        pending = {remote.remote(cell): cell for cell in cells}
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                cell = pending.pop(done[0])
                try:
                    yield cell, ray.get(done[0])
                except ray.exceptions.RayTaskError as error:
                    yield cell, error
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
    finally:
        if started:
            ray.shutdown()


def _kill_workers(pool: ProcessPoolExecutor) -> None:
    """SIGKILL the pool's workers and reap them: shutdown() alone would wait for their cells, minutes
    each. (Python 3.14 has pool.kill_workers(); before it, the processes are only in _processes.)"""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        process.kill()
    for process in processes:
        process.join()


def _start_worker(scratch: Path | None) -> None:
    """A local worker's start: it dies with the driver, and its temporary files go to `scratch`."""
    _die_with_parent()
    if scratch is not None:
        tempfile.tempdir = str(scratch)  # run_cell's TemporaryDirectory, and whatever else asks tempfile
        os.environ["TMPDIR"] = str(scratch)  # and the programs it starts


def _die_with_parent() -> None:
    """Linux: a worker gets SIGKILL when the driver dies, however it dies; otherwise it would train
    on, for minutes, a cell nobody will store."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        if os.getppid() == 1:  # the driver died before prctl
            os._exit(1)


@contextlib.contextmanager
def _sigterm_interrupts() -> Iterator[None]:
    """SIGTERM (kill, a scheduler's stop) raises KeyboardInterrupt in the driver, as Ctrl-C does, so
    that the finally blocks stop the workers, remove their scratch and record the run. Only where
    SIGTERM would kill outright (no handler of the caller's), and only the main thread takes signals."""
    if threading.current_thread() is not threading.main_thread() or signal.getsignal(signal.SIGTERM) != signal.SIG_DFL:
        yield
        return

    def interrupt(signum: int, frame) -> None:
        raise KeyboardInterrupt("SIGTERM")

    signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


# -- a run's lock and scratch: DIR/.scratch/<id>.lock, flocked by its driver, and DIR/.scratch/<id>/ --------
def _hold(folder: Path) -> tuple[str, int]:
    """A new run id and its lock, <id>.lock in `folder`, held until _release or the driver's death
    (the kernel drops a flock however its process dies), so another run's sweep spares this run."""
    folder.mkdir(parents=True, exist_ok=True)
    while True:
        run = f"{os.getpid()}-{secrets.token_hex(4)}"
        path = folder / f"{run}.lock"
        descriptor = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600)
        if fcntl is None:
            return run, descriptor
        fcntl.flock(descriptor, fcntl.LOCK_EX)
        with contextlib.suppress(FileNotFoundError):
            if os.stat(path).st_ino == os.fstat(descriptor).st_ino:
                return run, descriptor
        os.close(descriptor)  # a sweep took it for a dead run's between its creation and the flock: anew


def _release(folder: Path, run: str, descriptor: int) -> None:
    shutil.rmtree(folder / run, ignore_errors=True)
    (folder / f"{run}.lock").unlink(missing_ok=True)
    os.close(descriptor)
    with contextlib.suppress(OSError):
        folder.rmdir()  # if no other run is in it


def _sweep(folder: Path) -> None:
    """Remove what dead runs left in `folder`: every lock no driver holds, and every run's folder
    whose lock is not held (a driver killed outright could not remove its own)."""
    if not folder.is_dir():
        return
    for path in folder.iterdir():
        lock = path if not path.is_dir() else folder / f"{path.name}.lock"
        if _held(lock):
            continue
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
    with contextlib.suppress(OSError):
        folder.rmdir()


def _held(path: Path) -> bool:
    """Whether a live driver holds the lock `path` (False where there is no such file, or no flock)."""
    if fcntl is None:
        return False
    try:
        descriptor = os.open(path, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(descriptor)  # and with it the lock, if it was taken
    return False
