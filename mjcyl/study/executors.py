"""Where cells run: a local process pool, or Ray (a local instance, or an existing cluster).

Both hand each cell to mjcyl.study.cells.run_cell in a worker and store its result here, in the
driver, as it comes back (store_cell): finished cells are skipped on a rerun, and a killed run
loses only the cells in flight.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

from mjcyl.study.cells import is_done, log_run, run_cell, store_cell
from mjcyl.study.grid import Cell

EXECUTORS = ("local", "ray")


def run_cells(
    cells: list[Cell],
    out: Path,
    executor: str = "local",
    workers: int = 1,
    address: str | None = None,
    progress: bool = True,
    work: Callable[[Cell], dict] = run_cell,
    desc: str = "reproduce",
) -> dict:
    """Run the cells not yet stored in `out`; returns how many ran and were skipped, and the
    failures (one line each: the other cells go on)."""
    if executor not in EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}; valid: {list(EXECUTORS)}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if executor == "local" and address is not None:
        raise ValueError("--address is for --executor ray")
    todo = [cell for cell in cells if not is_done(out, cell)]
    todo.sort(key=lambda cell: cell.cost, reverse=True)  # long cells first: the pool ends with short ones
    counts: dict = {"run": len(todo), "skipped": len(cells) - len(todo), "failed": []}
    if not todo:
        return counts
    started, clock = time.time(), time.perf_counter()
    run = _local if executor == "local" else _ray
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(cells), initial=counts["skipped"], unit="cell", desc=desc)
    try:
        for cell, result in run(todo, workers, address, work):
            if isinstance(result, BaseException):  # reported, not stored: a rerun tries it again
                counts["failed"].append(f"{cell.key}: {type(result).__name__}: {result}")
                counts["run"] -= 1
            else:
                store_cell(out, result)
            if bar is not None:
                bar.set_postfix_str(cell.key, refresh=False)
                bar.update()
    finally:
        if bar is not None:
            bar.close()
        log_run(out, started, time.perf_counter() - clock, executor, workers, counts)
    return counts


def _local(cells: list[Cell], workers: int, address: str | None, work) -> Iterator[tuple]:
    # spawn, not fork: workers start clean (no copied torch threads or GL state)
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_die_with_parent) as pool:
        pending = {pool.submit(work, cell): cell for cell in cells}
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    cell = pending.pop(future)
                    error = future.exception()
                    yield cell, error if error is not None else future.result()
        finally:
            for future in pending:
                future.cancel()


def _ray(cells: list[Cell], workers: int, address: str | None, work) -> Iterator[tuple]:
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


def _die_with_parent() -> None:
    """Linux: a worker gets SIGKILL when the driver dies, however it dies; otherwise it would train
    on, for minutes, a cell nobody will store."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        if os.getppid() == 1:  # the driver died before prctl
            os._exit(1)
