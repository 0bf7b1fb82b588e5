"""The paper's study, reproduced and extended: a grid of cells (mjcyl.study.grid), each run by a
local process pool or Ray (executors) and stored atomically (cells), and report.md (report)."""

from mjcyl.study.cells import load_cell, run_cell, store_cell
from mjcyl.study.executors import EXECUTORS, run_cells
from mjcyl.study.grid import GRIDS, Cell, study_grid
from mjcyl.study.report import write_report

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
