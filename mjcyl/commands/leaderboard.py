"""`mjcyl leaderboard`: the stored scorecards as one page (mjcyl.study.leaderboard)."""

from __future__ import annotations

import argparse
import sys


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from mjcyl.study.leaderboard import build

    command = f"mjcyl leaderboard --from {args.source} --out {args.out}"
    path = build(Path(args.source), Path(args.out), command)
    print(
        f"wrote {path.resolve()} (figures and scorecards in {(Path(args.out) / 'leaderboard').resolve()})",
        file=sys.stderr,
    )
    return 0


def add(sub: argparse._SubParsersAction) -> None:
    lb = sub.add_parser(
        "leaderboard",
        help="the stored scorecards (mjcyl score) as one page: a row per controller, bar charts, a radar",
        description="Read DIR/scorecards/*/scorecard.json (written by mjcyl score --out DIR) and write "
        "OUT/leaderboard.md with its figures and a copy of each scorecard in OUT/leaderboard/, from which it "
        "regenerates: mjcyl leaderboard --from docs/leaderboard --out docs.",
    )
    lb.add_argument(
        "--from", dest="source", default="score", metavar="DIR", help="the folder mjcyl score wrote to (default score/)"
    )
    lb.add_argument("--out", default="docs", metavar="DIR", help="where the page goes (default docs/)")
    lb.set_defaults(run=run)
