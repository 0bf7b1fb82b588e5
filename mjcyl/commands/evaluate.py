"""`mjcyl evaluate`: one episode of a controller, and the paper's metrics."""

from __future__ import annotations

import argparse
from pathlib import Path

from mjcyl.commands.options import CREATES, add_episode_options, episode, folder


def run(args: argparse.Namespace) -> int:
    import json

    from mjcyl import plots
    from mjcyl.controller_names import file_stem, label
    from mjcyl.evaluate import as_printed, table

    if args.plot:
        folder(args, args.plot)
    result, traj = episode(args)
    if args.plot:
        title = f"{label(args.controller)} {args.task} ({args.backend}), ISE {result['ise']:.3f}"
        stem = f"{args.task}-{file_stem(args.controller)}-{args.backend}"
        result["plots"] = [
            str(plots.response(traj, Path(args.plot) / f"{stem}-response.png", title)),
            str(plots.phase(traj, Path(args.plot) / f"{stem}-phase.png", title)),
        ]
    if args.json:
        print(json.dumps(as_printed(result)))
    else:
        print(table(result))
        for path in result.get("plots", []):
            print(f"wrote {path}")
    return 1 if result.get("failed") else 0  # the controller failed: the episode was cut there


def add(sub: argparse._SubParsersAction) -> None:
    ev = sub.add_parser(
        "evaluate",
        help="run a controller for one episode and print the paper's metrics",
        description="Run a controller for one episode (2048 steps of 10 ms) and print ISE, ITSE, settling "
        "time, error band, overshoot, effort and torque switches.",
    )
    add_episode_options(ev)
    ev.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    ev.add_argument(
        "--plot", metavar="DIR", help=f"also write theta(t)/tau(t) and phase-portrait PNGs into DIR ({CREATES})"
    )
    ev.set_defaults(run=run)
