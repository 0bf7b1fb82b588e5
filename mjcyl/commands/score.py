"""`mjcyl score`: one controller's scorecard on the standard protocol (mjcyl.study.scorecard)."""

from __future__ import annotations

import argparse
import sys

from mjcyl.commands.options import (
    CREATES,
    STUDY_BACKEND,
    add_executor_options,
    add_lab_size,
    controller_help,
    controller_spec,
    folder,
)


def run(args: argparse.Namespace) -> int:
    import json

    from mjcyl.controller_names import file_stem
    from mjcyl.files import write_atomic
    from mjcyl.study.scorecard import Protocol, figure, markdown, score

    out = folder(args, args.out)
    protocol = Protocol(args.points, args.profiles, args.lab_size, args.resets, tuple(args.axes))
    card = score(
        args.controller,
        args.backend,
        out,
        tasks=tuple(args.tasks),
        policy=args.policy,
        protocol=protocol,
        executor=args.executor,
        workers=args.workers,
        address=args.address,
        progress=not args.json,
    )
    played = "-robust" if args.policy == "robust" else ""
    here = out / "scorecards" / f"{file_stem(card['controller'])}{played}-{args.backend}"
    here.mkdir(parents=True, exist_ok=True)
    drawn = figure(card, here / "scorecard.png")
    write_atomic(here / "scorecard.json", lambda f: f.write(json.dumps(card, indent=1).encode()))
    page = markdown(card, drawn.name if drawn else None)
    path = write_atomic(here / "scorecard.md", lambda f: f.write(page.encode()))
    print(json.dumps(card) if args.json else markdown(card))
    print(f"wrote {path.resolve()} (and .json, .png beside it)", file=sys.stderr)
    return 0


def add(sub: argparse._SubParsersAction) -> None:
    from mjcyl.study.scorecard import POINTS, PROFILES, RANGES, RESETS
    from mjcyl.tasks import TASKS

    sc = sub.add_parser(
        "score",
        help="a controller's scorecard: nominal metrics, robustness sweeps, the lab set, random starts, one score",
        description="Play the standard protocol (docs/leaderboard.md) for a controller designed for the nominal "
        "cylinder: a nominal episode per task (ISE over the DP oracle's, smoothness, effort, ...), 21-point sweeps "
        "of the plant, sensor and actuator, random torque pulses, the lab set and random starts, each scored as a "
        "success or not, and one combined score. Cases are stored in DIR/cells as they finish (the oracles shared "
        "by every controller scored there); a rerun plays only what is missing. The scorecard goes to "
        "DIR/scorecards/NAME-BACKEND/ (JSON, Markdown, a figure); `mjcyl leaderboard` reads them.",
    )
    sc.add_argument(
        "--controller", required=True, type=controller_spec, metavar="NAME", help=controller_help(levels=False)
    )
    sc.add_argument(
        "--policy",
        metavar="ZIP",
        help="--controller dqn|sac|td3|ppo: a policy .zip (one task's: with --tasks T), or for dqn 'robust', the "
        "shipped robust DQNs (default: the policies shipped for each task)",
    )
    sc.add_argument(
        "--tasks", nargs="+", choices=sorted(TASKS), default=list(TASKS), metavar="TASK", help="default all four"
    )
    sc.add_argument("--backend", default="analytic", choices=["analytic", "mujoco"], help=STUDY_BACKEND)
    sc.add_argument(
        "--points",
        type=int,
        choices=range(2, POINTS + 1),
        default=POINTS,
        metavar="N",
        help=f"values per sweep (default {POINTS})",
    )
    sc.add_argument(
        "--profiles",
        type=int,
        choices=range(PROFILES + 1),
        default=PROFILES,
        metavar="N",
        help=f"random torque-pulse profiles (default {PROFILES})",
    )
    add_lab_size(sc, "none")
    sc.add_argument(
        "--resets",
        type=int,
        choices=range(RESETS + 1),
        default=RESETS,
        metavar="N",
        help=f"random starts a task (default {RESETS})",
    )
    sc.add_argument(
        "--axes",
        nargs="+",
        choices=list(RANGES),
        default=list(RANGES),
        metavar="AXIS",
        help=f"the sweeps to run (default all: {', '.join(RANGES)})",
    )
    sc.add_argument("--json", action="store_true", help="print the scorecard as one JSON object")
    sc.add_argument("--out", default="score", metavar="DIR", help=f"results folder (default score/; {CREATES})")
    add_executor_options(sc, "cases")
    sc.set_defaults(run=run)
