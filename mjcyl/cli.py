"""The `mjcyl` command line."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from mjcyl import gl

DEMO_SLOW_MOTION = 0.25  # the demo's replay of the manoeuvre, as a fraction of real time


def _demo(args: argparse.Namespace) -> int:
    """The main job: a shipped policy (the DQN by default; DP where none is shipped) on a task, as a
    video, a phase portrait and its metrics beside the other shipped policy's (the continuous one, or
    the DQN), the paper's and the DP optimum's."""
    out = _folder(args, args.out_dir)
    gl.check()  # before the work: no GL is a one-line error, not one after a minute
    from mjcyl import plots
    from mjcyl.control import shipped_policy
    from mjcyl.control.trained import shipped_continuous
    from mjcyl.evaluate import comparison, evaluate
    from mjcyl.paper import PAPER_RL, PAPER_SU
    from mjcyl.render import render_video

    smooth = shipped_continuous(args.task)
    try:
        shipped_policy(args.task, None if args.controller == "dqn" else args.controller)
        controller, label = args.controller, f"{args.controller.upper()} (shipped policy)"
    except FileNotFoundError:
        if args.controller != "dqn":
            raise
        controller, label = "dp", "DP (no DQN shipped)"
    result, traj = evaluate(controller, task=args.task, backend=args.backend)
    optimum = result if controller == "dp" else evaluate("dp", task=args.task, backend=args.backend)[0]
    beside = []  # the other shipped policy: the smooth one next to the DQN, or the DQN next to it
    other = smooth if controller in ("dqn", "dp") else "dqn"
    if other is not None and other != controller and (other != "dqn" or controller != "dp"):
        beside = [(f"{other.upper()} (shipped policy)", evaluate(other, task=args.task, backend=args.backend)[0])]
    video = render_video(
        traj, _plant_of(result).cylinder, result["tau_max"], out / "demo.mp4", slow_motion=DEMO_SLOW_MOTION
    )
    title = f"{label}, {args.task} ({args.backend}): ISE {result['ise']:.3f} rad² s"
    phase = plots.phase(traj, out / "demo_phase.png", title)

    print(
        f"{args.task} on the {args.backend} backend: m {1e3 * result['mass']:g} g, a {1e3 * result['a']:g} mm, "
        f"b {1e3 * result['b']:g} mm, tau_max {result['tau_max']:g} N m, "
        f"theta {result['theta0']:.4f} -> {result['theta_ref']:.4f} rad"
    )
    rows = [(label, result), *beside, (f"DP optimum ({args.backend})", optimum)]
    rows += [
        ("paper's RL (DQN)", PAPER_RL[args.task]._asdict()),
        ("paper's SU (swing-up + LQR)", PAPER_SU[args.task]._asdict()),
    ]
    print(comparison(rows))
    print(
        f"wrote {video['path']}: {video['seconds']:.1f} s, {video['frames']} frames at {video['fps']:g} fps, "
        f"{video['width']} x {video['height']}: {traj.manoeuvre_end():.1f} s in real time, then the manoeuvre "
        f"again at {DEMO_SLOW_MOTION:g} x real time (the cylinder seen along its axis; the faint stripe marks the "
        "target orientation; top left: time, angle, target angle and torque; bottom: the torque bar, "
        f"-{1e3 * result['tau_max']:g} to +{1e3 * result['tau_max']:g} mN m)"
    )
    print(f"wrote {phase.resolve()}: the phase portrait (theta, omega), colored by time until it settles")
    return 0


def _render(args: argparse.Namespace) -> int:
    _file(args, args.out, ".mp4")
    gl.check()
    from mjcyl.evaluate import table
    from mjcyl.render import render_video

    result, traj = _episode(args)
    video = render_video(
        traj,
        _plant_of(result).cylinder,
        result["tau_max"],
        args.out,
        fps=args.fps,
        seconds=args.seconds,
        width=args.width,
        height=args.height,
        slow_motion=args.slow_motion,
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
    from mjcyl.evaluate import as_printed, table

    if args.plot:
        _folder(args, args.plot)
    result, traj = _episode(args)
    if args.plot:
        title = f"{args.controller.upper()} {args.task} ({args.backend}), ISE {result['ise']:.3f}"
        stem = f"{args.task}-{args.controller}-{args.backend}"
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
    return 0


def _train(args: argparse.Namespace) -> int:
    import json

    from mjcyl.training import train
    from mjcyl.training.recipes import config_for
    from mjcyl.training.train import default_run_dir

    config, note = config_for(args.task, args.algo, args.config)
    if note:
        print(note, file=sys.stderr)
    config = config.override(args.set)
    out = args.out or default_run_dir(args.task, args.backend, config, args.seed)
    if not args.resume:  # --resume reads a run that is there, and says so if it is not
        _folder(args, out)
    summary = train(
        args.task,
        backend=args.backend,
        config=config,
        seed=args.seed,
        timesteps=args.timesteps,
        out=out,
        resume=args.resume,
        trust_checkpoint=args.trust_checkpoint,
        **_plant(args),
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
        trust_policy=args.trust_policy,
        sensor_noise=args.sensor_noise,
        latency=args.latency,
        angle_only=args.angle_only,
        predict=args.predict,
        seed=args.seed,
        levels=args.levels,
        **_plant(args),
    )


def _reproduce(args: argparse.Namespace) -> int:
    from mjcyl.study import run_cells, study_grid, write_report

    cells = study_grid(args.grid, seeds=args.seeds)
    out = _folder(args, args.out)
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


def _robustness(args: argparse.Namespace) -> int:
    import json

    from mjcyl.files import write_atomic
    from mjcyl.study.robustness import SWEEPS, robustness, table

    out = _folder(args, args.out)
    summary = robustness(
        args.controller,
        args.task,
        args.backend,
        out,
        policy=args.policy,
        predict=args.predict,
        lab_size=args.lab_size,
        sweeps={axis: SWEEPS[axis] for axis in args.axes},
        executor=args.executor,
        workers=args.workers,
        address=args.address,
        progress=not args.json,
    )
    name = f"{args.controller}-{args.task}-{args.backend}{'-' + Path(str(args.policy)).stem if args.policy else ''}"
    path = write_atomic(out / f"{name}.json", lambda f: f.write(json.dumps(summary, indent=1).encode()))
    print(json.dumps(summary) if args.json else table(summary))
    print(f"wrote {path.resolve()}", file=sys.stderr)
    return 0


def _folder(args: argparse.Namespace, path) -> Path:
    """The output folder, checked (and made, with its missing parents) before any work."""
    from mjcyl.files import output_folder

    folder, created = output_folder(path)
    _say_created(args, created)
    return folder


def _file(args: argparse.Namespace, path, suffix: str) -> Path:
    """The output file, checked (and its missing folders made) before any work."""
    from mjcyl.files import output_file

    file, created = output_file(path, suffix)
    _say_created(args, created)
    return file


def _say_created(args: argparse.Namespace, created: list[Path]) -> None:
    if created:  # on stderr: stdout may be --json's one object
        print(f"mjcyl {args.command}: created the folder {created[-1].resolve()}", file=sys.stderr)


PLANT_OPTIONS = (
    "mass",
    "a",
    "b",
    "tau_max",
    "viscous",
    "rolling_resistance",
    "friction",
    "actuator_lag",
    "tau_rate_max",
    "actuation",
    "magnet_angle",
)  # analytic.Plant's values (tested equal): not imported, so --help needs no numpy


def _plant(args: argparse.Namespace) -> dict:
    """The plant's values given on the command line; the ideal plant's defaults fill the rest."""
    return {name: getattr(args, name) for name in PLANT_OPTIONS if getattr(args, name) is not None}


def _plant_of(result: dict):
    """The plant an evaluation ran on, from its result."""
    from analytic import Plant

    return Plant(**{name: result[name] for name in Plant.names() if name in result})


def _controller_help(levels: bool) -> str:
    """--controller's help; `levels`: the command has --levels (robustness plays the DP's three torques)."""
    torques = "the three torques (or --levels)" if levels else "the three torques"
    return (
        "dqn: a trained DQN policy (the one shipped for the task, or --policy); sac, td3, ppo: a trained "
        "continuous-torque policy of that algorithm (the one shipped for the task, or --policy); su: the paper's "
        "swing-up + LQR (energy shaping, then a discrete LQR at the target); dp: the dynamic-programming optimum, "
        f"the least ISE any controller can reach with {torques}; solved once per cylinder and task, then cached"
    )


CONTROLLER_HELP = _controller_help(levels=True)
CONTROLLER_CHOICES = ["dqn", "sac", "td3", "ppo", "su", "dp"]
CREATES = "missing folders are created"
# the backend each command defaults to, and why: said in each --backend help, since they differ
PLAYING_BACKEND = (
    "default mujoco (the contact model: it shows what the ideal one leaves out); train and robustness default to "
    "analytic (exact rolling without slip, about 9 x faster)"
)
STUDY_BACKEND = (
    "default analytic (exact rolling without slip, about 9 x faster than mujoco, the contact model, which demo, "
    "evaluate and render default to)"
)
# each --config's env-step budget, mjcyl.training.config's timesteps (tested equal; not imported, as that
# imports torch): a ceiling where the stopping rule may end the run sooner
CONFIG_BUDGETS = {
    "fast": 1_000_000,
    "paper": 2_048_000,
    "robust": 1_000_000,
    "sac": 1_000_000,
    "td3": 1_000_000,
    "td3-latency": 1_000_000,
    "td3-swing": 1_000_000,
    "td3-es": 1_000_000,
    "ppo": 1_000_000,
}


def _add_cylinder_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("the plant (SI units; the defaults are the paper's ideal cylinder)")
    group.add_argument("--mass", type=_positive, metavar="KG", help="cylinder mass, kg (default 0.020)")
    group.add_argument("--a", type=_positive, metavar="M", help="semi-major axis, m (default 0.034)")
    group.add_argument("--b", type=_positive, metavar="M", help="semi-minor axis, m (default 0.026)")
    group.add_argument(
        "--tau-max", type=_positive, metavar="NM", help="torque limit (with a field: the magnet's), N m (default 1e-3)"
    )
    group.add_argument(
        "--viscous",
        type=_non_negative,
        metavar="C",
        help="viscous damping c, N m s/rad: a torque -c omega (default 0; "
        "3e-5 damps the rocking by a ratio of about 0.05)",
    )
    group.add_argument(
        "--rolling-resistance",
        type=_non_negative,
        metavar="M",
        help="Coulomb rolling resistance mu_r, m: a couple "
        "-mu_r N sgn(omega), sticking at rest (default 0; 1e-4 to 1e-3 for hard materials)",
    )
    group.add_argument(
        "--friction",
        type=_positive,
        metavar="MU",
        help="Coulomb friction of the plane (default 1); the analytic "
        "backend ends the episode when the cylinder would slip",
    )
    group.add_argument(
        "--actuator-lag",
        type=_non_negative,
        metavar="S",
        help="first-order lag T of the actuator, s (default 0; an electromagnet's L/R)",
    )
    group.add_argument(
        "--tau-rate-max",
        type=_non_negative,
        metavar="NM_PER_S",
        help="slew limit of the torque, N m/s: the applied torque moves toward its command at most this fast "
        "(default 0: none; 0.1 takes 20 ms from -tau_max to +tau_max)",
    )
    group.add_argument(
        "--actuation",
        choices=["torque", "field"],
        help="torque (default): an ideal torque source; field: a uniform "
        "magnetic field on a magnet in the cylinder, tau = tau_max sin(psi - theta - magnet_angle)",
    )
    group.add_argument(
        "--magnet-angle",
        type=float,
        metavar="RAD",
        help="--actuation field: the magnet's angle from the semi-major axis, rad (default 0)",
    )


def _add_episode_options(parser: argparse.ArgumentParser) -> None:
    """What one episode is run with: the controller, its policy, the task, backend and cylinder."""
    from mjcyl.tasks import TASKS

    tasks = ", ".join(f"{name} {spec.theta0:.3g} -> {spec.theta_ref:.3g} rad" for name, spec in sorted(TASKS.items()))
    parser.add_argument("--controller", required=True, choices=CONTROLLER_CHOICES, help=CONTROLLER_HELP)
    parser.add_argument(
        "--policy",
        metavar="ZIP",
        help="--controller dqn|sac|td3|ppo: a stable-baselines3 policy .zip of that algorithm (default: the "
        "shipped one; dqn also 'robust', the shipped robust DQN), read as plain "
        "data (weights and JSON): nothing in it runs",
    )
    parser.add_argument(
        "--trust-policy",
        action="store_true",
        help="load --policy with stable-baselines3's load instead, which unpickles it and so runs any code "
        "in it: for a file that plain reading refuses (a custom policy class), from someone you trust",
    )
    parser.add_argument(
        "--levels",
        type=int,
        default=3,
        metavar="L",
        help="--controller dp: L torques evenly spaced on [-tau_max, tau_max] (odd, >= 3; default 3, the env's "
        "three actions; more play continuous torques): what a finer actuator could reach",
    )
    parser.add_argument("--task", default="h2v", choices=sorted(TASKS), help=f"default h2v ({tasks})")
    parser.add_argument("--backend", default="mujoco", choices=["mujoco", "analytic"], help=PLAYING_BACKEND)
    _add_cylinder_options(parser)
    parser.add_argument(
        "--action-type",
        choices=["continuous", "discrete"],
        help="default: su continuous (as the paper), dp and dqn discrete (-tau_max, 0, +tau_max)",
    )
    sensor = parser.add_argument_group(
        "the sensor (the controller acts on what it gives; the metrics are on the truth)"
    )
    sensor.add_argument(
        "--sensor-noise",
        type=_noise,
        metavar="SIGMA_THETA,SIGMA_OMEGA",
        help="Gaussian noise on the measured angle (rad) and speed (rad/s), e.g. 0.002,0.05 (default none)",
    )
    sensor.add_argument(
        "--latency", type=_non_negative_int, default=0, metavar="STEPS",
        help="the controller sees the state of STEPS control steps (10 ms each) ago (default 0)",
    )  # fmt: skip
    sensor.add_argument(
        "--angle-only", action="store_true",
        help="the sensor gives the angle alone: a Kalman filter on the plant's model estimates the speed",
    )  # fmt: skip
    sensor.add_argument(
        "--predict", action="store_true",
        help="carry the --latency old reading to now through the plant's model under the torques commanded since "
        "(a Smith predictor) before the controller acts",
    )  # fmt: skip
    sensor.add_argument("--seed", type=int, default=0, help="seeds the sensor noise (default 0)")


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


def _non_negative_int(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text}")
    return value


def _noise(text: str) -> tuple[float, float]:
    parts = text.split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected SIGMA_THETA,SIGMA_OMEGA (two numbers), got {text!r}")
    return _non_negative(parts[0]), _non_negative(parts[1])


def _non_negative(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return value


def _fraction(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and 0 < value < 1):
        raise argparse.ArgumentTypeError(f"must be a fraction of real time between 0 and 1, got {text}")
    return value


GRIDS = ("quick", "tables", "full")  # mjcyl.study.GRIDS, not imported: the study pulls in torch and matplotlib
EXECUTORS = ("local", "ray")  # mjcyl.study.EXECUTORS


def _add_executor_options(parser: argparse.ArgumentParser, what: str) -> None:
    """Where a study's units of work run: how many at once, and on which executor."""
    parser.add_argument(
        "--workers",
        type=_positive_int,
        default=os.cpu_count() or 1,
        help=f"{what} at once (default: the CPUs, {os.cpu_count() or 1} here)",
    )
    parser.add_argument(
        "--executor", default="local", choices=EXECUTORS, help="local (default): a process pool; or ray"
    )
    parser.add_argument("--address", help="Ray: an existing cluster's address (default: start a local instance)")


def build_parser() -> argparse.ArgumentParser:
    from mjcyl.study.robustness import SWEEPS
    from mjcyl.tasks import TASKS

    parser = argparse.ArgumentParser(prog="mjcyl", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser(
        "demo",
        help="the main job: the shipped DQN on h2v (MuJoCo) as demo.mp4, demo_phase.png and its metrics",
        description="Play the shipped DQN policy (the DP optimum where none is shipped; or --controller) for one "
        f"episode; write demo.mp4 (real time, then the manoeuvre at {DEMO_SLOW_MOTION:g} x) and demo_phase.png; "
        "print its ISE, ITSE, settling time and torque variation beside the other shipped policy's (the "
        "continuous-torque one, or the DQN), the DP optimum's and the paper's.",
    )
    demo.add_argument(
        "--controller",
        default="dqn",
        choices=["dqn", "sac", "td3", "ppo"],
        help="the shipped policy to show: dqn (default; bang-bang) or the smooth continuous-torque one of that "
        "algorithm (shipped for the algorithm that did best on the task)",
    )
    demo.add_argument("--task", default="h2v", choices=sorted(TASKS), help="default h2v")
    demo.add_argument("--backend", default="mujoco", choices=["mujoco", "analytic"], help=PLAYING_BACKEND)
    demo.add_argument(
        "--out-dir", default=".", metavar="DIR", help=f"where the two files go (default: here; {CREATES})"
    )

    ev = sub.add_parser(
        "evaluate",
        help="run a controller for one episode and print the paper's metrics",
        description="Run a controller for one episode (2048 steps of 10 ms) and print ISE, ITSE, settling "
        "time, error band, overshoot, effort and torque switches.",
    )
    _add_episode_options(ev)
    ev.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    ev.add_argument(
        "--plot", metavar="DIR", help=f"also write theta(t)/tau(t) and phase-portrait PNGs into DIR ({CREATES})"
    )

    rd = sub.add_parser(
        "render",
        help="run a controller for one episode and write an MP4 of it",
        description="Run a controller for one episode and write an H.264 MP4 of it, drawn offscreen (EGL).",
    )
    _add_episode_options(rd)
    rd.add_argument(
        "--out", default="rollout.mp4", metavar="FILE", help=f"the MP4 to write (default rollout.mp4; {CREATES})"
    )
    rd.add_argument(
        "--seconds", type=_positive, help="span shown in real time (default: the manoeuvre and a hold, >= 3 s)"
    )
    rd.add_argument(
        "--slow-motion",
        type=_fraction,
        metavar="S",
        help="then replay the manoeuvre at S times real time, marked as such "
        f"(default: no replay; the demo's: {DEMO_SLOW_MOTION:g})",
    )
    rd.add_argument("--fps", type=_positive, default=30.0, help="frames per second of video (default 30)")
    rd.add_argument("--width", type=_positive_int, default=640, help="pixels (default 640)")
    rd.add_argument("--height", type=_positive_int, default=480, help="pixels (default 480)")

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
    rp.add_argument("--seeds", type=_positive_int, default=3, help="DQN seeds per cell, --grid full (default 3)")
    _add_executor_options(rp, "cells")
    rp.add_argument("--out", default="reproduce", metavar="DIR", help=f"results folder (default reproduce/; {CREATES})")

    rb = sub.add_parser(
        "robustness",
        help="a controller designed for the nominal cylinder against other cylinders, sensors and lags",
        description="Play a controller designed for the nominal cylinder (every model-based part of it nominal) "
        "against one-axis sweeps (mass, a, tau_max, viscous, rolling resistance, sensor noise, latency, actuator "
        "lag) and the lab set (100 drawn cylinders with the lab's sensor and lag): success, ISE, settling and the "
        "oracle's ISE (the DP solved for each cylinder) per case. Cases are stored in DIR/cells as they finish; "
        "a rerun skips them.",
    )
    rb.add_argument("--controller", required=True, choices=CONTROLLER_CHOICES, help=_controller_help(levels=False))
    rb.add_argument(
        "--policy",
        metavar="ZIP",
        help="--controller dqn|sac|td3|ppo: a policy .zip of that algorithm (default: the one shipped for the "
        "task); dqn also 'robust', the shipped robust DQN",
    )
    rb.add_argument("--task", default="h2v", choices=sorted(TASKS), help="default h2v")
    rb.add_argument("--backend", default="analytic", choices=["analytic", "mujoco"], help=STUDY_BACKEND)
    rb.add_argument(
        "--predict",
        action="store_true",
        help="carry each late reading to now through the nominal model (a Smith predictor) before the controller",
    )
    rb.add_argument(
        "--lab-size",
        type=int,
        choices=range(101),
        default=100,
        metavar="N",
        help="play the first N of the lab set's 100 cylinders (default all; 0: the sweeps only)",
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
    _add_executor_options(rb, "cases")

    tr = sub.add_parser(
        "train",
        help="train a DQN, SAC, TD3 or PPO policy on a task (stable-baselines3)",
        description="Train a policy on a task; write best.zip, final.zip, logs, the training curve and checkpoints "
        "into the run folder.",
    )
    tr.add_argument(
        "--algo",
        choices=["dqn", "sac", "td3", "ppo"],
        help="the learner: dqn (the three actions; default) or sac, td3, ppo (a continuous torque); the config is "
        "the task's recipe for it (docs/recipes.md: td3 on h2v trains td3-es) unless --config names another",
    )
    tr.add_argument("--task", default="h2v", choices=sorted(TASKS), help="default h2v")
    tr.add_argument("--backend", default="analytic", choices=["analytic", "mujoco"], help=STUDY_BACKEND)
    budgets = ", ".join(f"{name} {steps / 1e6:g} M" for name, steps in CONFIG_BUDGETS.items())
    tr.add_argument(
        "--config",
        choices=list(CONFIG_BUDGETS),
        help="fast (the default DQN): ours; paper: the paper's DQN; robust: fast under the lab set's randomized "
        "cylinders, sensor noise, latency and actuator lag (mjcyl robustness), with the last action as an input; "
        "sac, td3, ppo: each algorithm's fast config; td3-latency: td3 with the "
        "graded reward, an action penalty and episodes 0 or 1 step late (v2v's unstable hold, one step late); "
        "td3-swing: td3-latency whose actor is kept out of tanh's saturation and pulled to the critic's best of "
        "five torques (out of h2v's and h2h's push-and-rock optimum); td3-es: td3-swing, then evolution "
        "strategies on its actor once it swings up (h2v's and h2h's smooth policies). Budgets (default --timesteps), "
        f"in env steps: {budgets}; a ceiling, not a length: every config but paper stops once it has beaten the "
        "paper's DQN and its ISE stops improving (td3-es's ES phase: at most 300 generations after it)",
    )
    tr.add_argument("--seed", type=int, default=0, help="default 0")
    tr.add_argument(
        "--timesteps",
        type=_positive_int,
        help="env steps at most (default: the config's budget, listed under --config)",
    )
    tr.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help=f"run folder (default runs/<task>-<backend>-<config>-s<seed>/; {CREATES})",
    )
    tr.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    tr.add_argument(
        "--trust-checkpoint",
        action="store_true",
        help="--resume from a checkpoint that this user's mjcyl did not write (or that changed since): its model "
        "and replay buffer are unpickled, which runs any code in them. Only for files from someone you trust",
    )
    tr.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a config value (repeatable), e.g. --set inputs=scaled --set net_arch=64,64",
    )
    _add_cylinder_options(tr)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "policy", None) and args.controller not in ("dqn", "sac", "td3", "ppo"):
        parser.error("--policy is for the trained controllers: --controller dqn, sac, td3 or ppo")
    if getattr(args, "levels", 3) != 3 and args.controller != "dp":
        parser.error("--levels is for --controller dp")
    if getattr(args, "trust_policy", False) and not args.policy:
        parser.error("--trust-policy is for a --policy file")
    commands = {
        "demo": _demo,
        "evaluate": _evaluate,
        "render": _render,
        "reproduce": _reproduce,
        "robustness": _robustness,
        "train": _train,
    }
    try:
        return commands[args.command](args)
    except (ValueError, FileNotFoundError, FileExistsError, RuntimeError) as exc:
        print(f"mjcyl {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        hint = "; best.zip holds the best policy so far, --resume goes on from the last checkpoint"
        print(f"\nmjcyl {args.command}: interrupted{hint if args.command == 'train' else ''}", file=sys.stderr)
        return 130
    except OSError as exc:  # a disk full, a folder removed under a run: one line, not a traceback
        print(f"mjcyl {args.command}: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), file=sys.stderr)
        return 2
    except MemoryError:
        print(f"mjcyl {args.command}: error: out of memory (a value too large for this machine?)", file=sys.stderr)
        return 2
    except Exception as exc:  # what no check foresaw: still one line; MJCYL_DEBUG=1 shows where it came from
        if os.environ.get("MJCYL_DEBUG"):
            raise
        where = "unforeseen; MJCYL_DEBUG=1 shows the traceback"
        print(f"mjcyl {args.command}: error: {type(exc).__name__}: {exc} ({where})", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
