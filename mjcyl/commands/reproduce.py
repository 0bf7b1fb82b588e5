"""`mjcyl reproduce`: the paper's study on both backends, and its report."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mjcyl.commands.options import CREATES, add_executor_options, folder, positive_int

GRIDS = ("quick", "tables", "full")  # mjcyl.study.GRIDS, not imported: the study pulls in torch and matplotlib


def run(args: argparse.Namespace) -> int:
    from mjcyl.study import run_cells, study_grid, write_report

    cells = study_grid(args.grid, seeds=args.seeds)
    out = folder(args, args.out)
    _say_cost(args, cells, out)
    print(
        f"{len(cells)} cells ({args.grid} grid) into {out.resolve()}, "
        f"{args.workers} worker(s), executor {args.executor}"
    )
    counts = run_cells(cells, out, executor=args.executor, workers=args.workers, address=args.address)
    print(f"ran {counts['run']} cells, skipped {counts['skipped']} already stored")
    for line in counts["failed"]:
        print(f"failed (a rerun tries it again): {line}", file=sys.stderr)
    report = write_report(out)
    print(f"wrote {report.resolve()}")
    return 1 if counts["failed"] else 0


def _say_cost(args: argparse.Namespace, cells: list, out: Path) -> None:
    """One line on stderr before a study starts: how many cells it will run, about how long, and the
    smaller grids (the full one runs for hours)."""
    from mjcyl.study import study_grid
    from mjcyl.study.executors import CELL_SECONDS, cell_seconds, duration, pending, wall_estimate

    todo = pending(cells, out)
    if not todo:
        return
    stored = f", {len(cells) - len(todo)} of {len(cells)} stored already" if len(todo) < len(cells) else ""
    seeds = f", {args.seeds} seed{'s' if args.seeds > 1 else ''}" if args.grid == "full" else ""
    each = ", ".join(
        f"{what} ~{duration(CELL_SECONDS[rank]).removeprefix('about ')}"
        for what, rank in (("a DQN trained on MuJoCo", 3.0), ("on analytic", 2.0), ("DP", 1.0), ("SU", 0.0))
    )
    options = [("--seeds 1", "full")] if args.grid == "full" and args.seeds > 1 else []
    options += [(f"--grid {grid}", grid) for grid in GRIDS[: GRIDS.index(args.grid)][::-1]]
    smaller = [
        f"{flag} ({duration(wall_estimate(study_grid(grid, 1), args.workers, cell_seconds))})" for flag, grid in options
    ]
    hint = f"; for a smaller run: {' or '.join(smaller)}" if smaller else ""
    print(
        f"mjcyl reproduce: {len(todo)} cells to run ({args.grid} grid{seeds}{stored}), "
        f"{duration(wall_estimate(todo, args.workers, cell_seconds))} on {args.workers} worker(s) "
        f"(estimated per cell: {each}){hint}",
        file=sys.stderr,
    )


def add(sub: argparse._SubParsersAction) -> None:
    rp = sub.add_parser(
        "reproduce",
        help="the paper's study on both backends: report.md with Tables 2-4 and figures",
        description="Run the study's cells (SU, DP and DQNs over the paper's cylinders, each evaluated on both "
        "backends) and write DIR/report.md. Cells are stored as they finish; a rerun skips them.",
    )
    rp.add_argument(
        "--grid",
        default="full",
        choices=GRIDS,
        help="full (default): every cylinder, --seeds seeds, DQNs trained on each backend (about 6 h on 2 cores); "
        "tables: every cell of the paper's Tables 2-4, one seed (about 30 min); quick: the defaults and the "
        "mass sweep, one seed (about 17 min)",
    )
    rp.add_argument("--seeds", type=positive_int, default=3, help="DQN seeds per cell, --grid full (default 3)")
    add_executor_options(rp, "cells")
    rp.add_argument("--out", default="reproduce", metavar="DIR", help=f"results folder (default reproduce/; {CREATES})")
    rp.set_defaults(run=run)
