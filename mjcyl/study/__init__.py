"""The paper's study, reproduced and extended: a grid of cells (mjcyl.study.grid), each run by a
local process pool or Ray (executors) and stored atomically (cells), and report.md (report)."""

from mjcyl.study.cells import load_cell, run_cell, store_cell
from mjcyl.study.executors import EXECUTORS, run_cells
from mjcyl.study.grid import GRIDS, Cell, study_grid

__all__ = [
    "EXECUTORS",
    "GRIDS",
    "Cell",
    "load_cell",
    "run_cell",
    "run_cells",
    "store_cell",
    "study_grid",
    "write_report",
]


def __getattr__(name: str):
    """write_report on first use: the report draws with matplotlib, which a worker never needs (1.7 s of
    every spawned worker's start)."""
    if name != "write_report":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from mjcyl.study.report import write_report

    return write_report
