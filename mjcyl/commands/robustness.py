"""`mjcyl robustness`: a controller designed for the nominal cylinder against other cylinders, sensors and lags."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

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
    from mjcyl.lab import FRESH_LAB, LAB
    from mjcyl.study.robustness import SWEEPS, robustness, table

    out = folder(args, args.out)
    summary = robustness(
        args.controller,
        args.task,
        args.backend,
        out,
        policy=args.policy,
        predict=args.predict,
        lab=FRESH_LAB if args.lab_set == "fresh" else LAB,
        lab_size=args.lab_size,
        sweeps={axis: SWEEPS[axis] for axis in args.axes},
        targets=args.targets,
        executor=args.executor,
        workers=args.workers,
        address=args.address,
        progress=not args.json,
    )
    played = f"-{Path(str(args.policy)).stem}" if args.policy else ""
    name = f"{file_stem(args.controller)}-{args.task}-{args.backend}{played}"
    path = write_atomic(out / f"{name}.json", lambda f: f.write(json.dumps(summary, indent=1).encode()))
    print(json.dumps(summary) if args.json else table(summary))
    print(f"wrote {path.resolve()}", file=sys.stderr)
    return 0


def add(sub: argparse._SubParsersAction) -> None:
    from mjcyl.study.robustness import SWEEPS
    from mjcyl.tasks import TASKS

    rb = sub.add_parser(
        "robustness",
        help="a controller designed for the nominal cylinder against other cylinders, sensors and lags",
        description="Play a controller designed for the nominal cylinder (every model-based part of it nominal) "
        "against one-axis sweeps (mass, a, tau_max, viscous, rolling resistance, sensor noise, latency, actuator "
        "lag, latency with the lab's noise), the lab set (100 drawn cylinders with the lab's sensor and lag) and the "
        "random-target set: success, ISE, settling and the "
        "oracle's ISE (the DP solved for each cylinder) per case. Cases are stored in DIR/cells as they finish; "
        "a rerun skips them.",
    )
    rb.add_argument(
        "--controller", required=True, type=controller_spec, metavar="NAME", help=controller_help(levels=False)
    )
    rb.add_argument(
        "--policy",
        metavar="ZIP",
        help="--controller dqn|sac|td3|ppo|bench: a policy .zip of that algorithm (default: the one shipped for "
        "the task; bench: the shipped bench policy); dqn also 'robust', the shipped robust DQN",
    )
    rb.add_argument("--task", default="h2v", choices=sorted(TASKS), help="default h2v")
    rb.add_argument("--backend", default="analytic", choices=["analytic", "mujoco"], help=STUDY_BACKEND)
    rb.add_argument(
        "--predict",
        action="store_true",
        help="carry each late reading to now through the nominal model (a Smith predictor) before the controller",
    )
    add_lab_size(rb, "the sweeps only")
    rb.add_argument(
        "--lab-set",
        choices=["lab", "fresh"],
        default="lab",
        help="the lab set's 100 cylinders (default; the robust DQN's best.zip was picked on 16 of them), or a "
        "fresh draw of 100 from the same ranges with the minor axis b too (mjcyl.lab.FRESH_LAB)",
    )
    rb.add_argument(
        "--targets",
        type=int,
        choices=range(201),
        default=0,
        metavar="N",
        help="also play the first N of the random-target set's 200 (cylinder, start, target) triples: any "
        "cylinder of the bench's ranges, starts at rest or moving, equilibria up to a revolution away, the lab's "
        "sensor (mjcyl.lab.TARGETS; default 0)",
    )
    rb.add_argument(
        "--axes",
        nargs="+",
        choices=list(SWEEPS),
        default=list(SWEEPS),
        metavar="AXIS",
        help=f"the sweeps to run (default all: {', '.join(SWEEPS)})",
    )
    rb.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    rb.add_argument(
        "--out", default="robustness", metavar="DIR", help=f"results folder (default robustness/; {CREATES})"
    )
    add_executor_options(rb, "cases")
    rb.set_defaults(run=run)
