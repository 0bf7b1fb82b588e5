"""The `mjcyl` command line."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from mjcyl import gl


def _demo(args: argparse.Namespace) -> int:
    """The main job: the shipped DQN (DP where none is shipped) on a task, as a video, a phase
    portrait and its metrics beside the paper's and the DP optimum's."""
    from analytic import EllipticCylinder
    from mjcyl import plots
    from mjcyl.control import shipped_policy
    from mjcyl.evaluate import comparison, evaluate
    from mjcyl.paper import PAPER_RL, PAPER_SU
    from mjcyl.render import render_video

    gl.check()  # before the work: no GL is a one-line error, not one after a minute
    try:
        shipped_policy(args.task)
        controller, label = "dqn", "DQN (shipped policy)"
    except FileNotFoundError:
        controller, label = "dp", "DP (no DQN shipped)"
    result, traj = evaluate(controller, task=args.task, backend=args.backend)
    optimum = result if controller == "dp" else evaluate("dp", task=args.task, backend=args.backend)[0]
    out = Path(args.out_dir)
    cylinder = EllipticCylinder(result["mass"], result["a"], result["b"])
    video = render_video(traj, cylinder, result["tau_max"], out / "demo.mp4")
    title = f"{label}, {args.task} ({args.backend}): ISE {result['ise']:.3f} rad² s"
    phase = plots.phase(traj, out / "demo_phase.png", title)

    print(
        f"{args.task} on the {args.backend} backend: m {1e3 * result['mass']:g} g, a {1e3 * result['a']:g} mm, "
        f"b {1e3 * result['b']:g} mm, tau_max {result['tau_max']:g} N m, "
        f"theta {result['theta0']:.4f} -> {result['theta_ref']:.4f} rad"
    )
    rows = [(label, result), (f"DP optimum ({args.backend})", optimum)]
    rows += [
        ("paper's RL (DQN)", PAPER_RL[args.task]._asdict()),
        ("paper's SU (swing-up + LQR)", PAPER_SU[args.task]._asdict()),
    ]
    print(comparison(rows))
    print(
        f"wrote {video['path']}: {video['seconds']:.1f} s, {video['frames']} frames at {video['fps']:g} fps, "
        f"{video['width']} x {video['height']} (the cylinder seen along its axis; the faint stripe marks the target "
        "orientation; top left: time, angle, target angle and torque; bottom: the torque bar)"
    )
    print(f"wrote {phase.resolve()}: the phase portrait (theta, omega), colored by time")
    return 0


def _render(args: argparse.Namespace) -> int:
    from analytic import EllipticCylinder
    from mjcyl.evaluate import table
    from mjcyl.render import render_video

    gl.check()
    result, traj = _episode(args)
    cylinder = EllipticCylinder(result["mass"], result["a"], result["b"])
    video = render_video(
        traj,
        cylinder,
        result["tau_max"],
        args.out,
        fps=args.fps,
        seconds=args.seconds,
        width=args.width,
        height=args.height,
    )
    print(table(result))
    print(
        f"wrote {video['path']}: {video['seconds']:.2f} s, {video['frames']} frames at {video['fps']:g} fps, "
        f"{video['width']} x {video['height']}, rendered at {video['render_fps']:.0f} frames/s"
    )
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    import json

    from mjcyl import plots
    from mjcyl.evaluate import table

    result, traj = _episode(args)
    if args.plot:
        title = f"{args.controller.upper()} {args.task} ({args.backend}), ISE {result['ise']:.3f}"
        stem = f"{args.task}-{args.controller}-{args.backend}"
        result["plots"] = [
            str(plots.response(traj, Path(args.plot) / f"{stem}-response.png", title)),
            str(plots.phase(traj, Path(args.plot) / f"{stem}-phase.png", title)),
        ]
    if args.json:
        print(json.dumps(result))
    else:
        print(table(result))
        for path in result.get("plots", []):
            print(f"wrote {path}")
    return 0


def _train(args: argparse.Namespace) -> int:
    import json

    from mjcyl.training import get_config, train

    config = get_config(args.config).override(args.set)
    summary = train(
        args.task,
        backend=args.backend,
        config=config,
        seed=args.seed,
        timesteps=args.timesteps,
        out=args.out,
        resume=args.resume,
        **_cylinder(args),
    )
    print(json.dumps(summary, indent=1, default=str))
    return 0


def _episode(args: argparse.Namespace):
    """One episode of the controller the options name: (metrics and what was run, trajectory)."""
    from mjcyl.evaluate import evaluate

    return evaluate(
        args.controller,
        task=args.task,
        backend=args.backend,
        policy=args.policy,
        action_type=args.action_type,
        **_cylinder(args),
    )


def _reproduce(args: argparse.Namespace) -> int:
    from mjcyl.study import run_cells, study_grid, write_report

    cells = study_grid(quick=args.quick, seeds=args.seeds)
    out = Path(args.out)
    print(
        f"{len(cells)} cells ({'quick' if args.quick else 'full'} grid) into {out.resolve()}, "
        f"{args.workers} worker(s), executor {args.executor}"
    )
    counts = run_cells(cells, out, executor=args.executor, workers=args.workers, address=args.address)
    print(f"ran {counts['run']} cells, skipped {counts['skipped']} already stored")
    for line in counts["failed"]:
        print(f"failed (a rerun tries it again): {line}", file=sys.stderr)
    report = write_report(out)
    print(f"wrote {report.resolve()}")
    return 1 if counts["failed"] else 0


def _cylinder(args: argparse.Namespace) -> dict:
    """The cylinder options given on the command line; the env's defaults fill the rest."""
    return {name: getattr(args, name) for name in ("mass", "a", "b", "tau_max") if getattr(args, name) is not None}


def _add_cylinder_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--mass", type=_positive, help="kg (default 0.020)")
    parser.add_argument("--a", type=_positive, help="semi-major axis, m (default 0.034)")
    parser.add_argument("--b", type=_positive, help="semi-minor axis, m (default 0.026)")
    parser.add_argument("--tau-max", type=_positive, help="torque limit, N m (default 1e-3)")


def _add_action_type_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--action-type",
        choices=["continuous", "discrete"],
        help="default: su continuous (as the paper), dp and dqn discrete",
    )


def _positive_int(text: str) -> int:
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be an integer > 0, got {text}")
    return value


def _positive(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def main(argv: list[str] | None = None) -> int:
    from mjcyl.tasks import TASKS

    parser = argparse.ArgumentParser(prog="mjcyl", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser(
        "demo", help="the main job: the shipped DQN on h2v (MuJoCo) as demo.mp4, demo_phase.png and its metrics"
    )
    demo.add_argument("--task", default="h2v", choices=sorted(TASKS))
    demo.add_argument("--backend", default="mujoco", choices=["mujoco", "analytic"])
    demo.add_argument("--out-dir", default=".", help="where demo.mp4 and demo_phase.png go (default: here)")

    ev = sub.add_parser("evaluate", help="run a controller for one episode and print the paper's metrics")
    ev.add_argument("--controller", required=True, choices=["dqn", "su", "dp"])
    ev.add_argument("--policy", help="DQN policy .zip (default: the one shipped for the task)")
    ev.add_argument("--task", default="h2v", choices=sorted(TASKS))
    ev.add_argument("--backend", default="mujoco", choices=["mujoco", "analytic"])
    _add_cylinder_options(ev)
    _add_action_type_option(ev)
    ev.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    ev.add_argument("--plot", metavar="DIR", help="write θ(t)/τ(t) and phase-portrait PNGs into DIR")

    rd = sub.add_parser("render", help="run a controller for one episode and write an MP4 of it")
    rd.add_argument("--controller", required=True, choices=["dqn", "su", "dp"])
    rd.add_argument("--policy", help="DQN policy .zip (default: the one shipped for the task)")
    rd.add_argument("--task", default="h2v", choices=sorted(TASKS))
    rd.add_argument("--backend", default="mujoco", choices=["mujoco", "analytic"])
    rd.add_argument("--out", default="rollout.mp4", help="the MP4 to write (default rollout.mp4)")
    rd.add_argument("--seconds", type=_positive, help="span shown (default: the manoeuvre and a hold, >= 3 s)")
    rd.add_argument("--fps", type=_positive, default=30.0, help="frames per second of video, real time (default 30)")
    rd.add_argument("--width", type=_positive_int, default=640, help="pixels (default 640)")
    rd.add_argument("--height", type=_positive_int, default=480, help="pixels (default 480)")
    _add_cylinder_options(rd)
    _add_action_type_option(rd)

    rp = sub.add_parser("reproduce", help="the paper's study on both backends: report.md with Tables 2-4 and figures")
    rp.add_argument("--quick", action="store_true", help="the defaults and the mass sweep, one seed (about 30 min)")
    rp.add_argument("--seeds", type=_positive_int, default=3, help="DQN seeds per cell (default 3; --quick: 1)")
    rp.add_argument("--workers", type=_positive_int, default=os.cpu_count() or 1, help="cells at once (default: CPUs)")
    rp.add_argument("--executor", default="local", choices=["local", "ray"], help="a local process pool, or Ray")
    rp.add_argument("--address", help="Ray: an existing cluster's address (default: start a local instance)")
    rp.add_argument("--out", default="reproduce", help="results folder; a rerun skips its finished cells")

    tr = sub.add_parser("train", help="train a DQN on a task (stable-baselines3)")
    tr.add_argument("--task", default="h2v", choices=sorted(TASKS))
    tr.add_argument("--backend", default="analytic", choices=["analytic", "mujoco"])
    tr.add_argument("--config", default="fast", choices=["fast", "paper"], help="default fast; paper: the paper's DQN")
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--timesteps", type=_positive_int, help="env steps in all (default: the config's budget)")
    tr.add_argument("--out", type=Path, help="run folder (default runs/<task>-<backend>-<config>-s<seed>/)")
    tr.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    tr.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a config value (repeatable), e.g. --set inputs=scaled --set net_arch=64,64",
    )
    _add_cylinder_options(tr)

    args = parser.parse_args(argv)
    if getattr(args, "policy", None) and args.controller != "dqn":
        parser.error("--policy is for --controller dqn")
    commands = {"demo": _demo, "evaluate": _evaluate, "render": _render, "reproduce": _reproduce, "train": _train}
    try:
        return commands[args.command](args)
    except (ValueError, FileNotFoundError, FileExistsError, RuntimeError) as exc:
        print(f"mjcyl {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
