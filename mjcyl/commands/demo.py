"""`mjcyl demo`: the main job, a shipped policy on a task as a video, a phase portrait and its metrics."""

from __future__ import annotations

import argparse

from mjcyl import gl
from mjcyl.commands.options import CREATES, PLAYING_BACKEND, folder, plant_of

DEMO_SLOW_MOTION = 0.25  # the demo's replay of the manoeuvre, as a fraction of real time


def run(args: argparse.Namespace) -> int:
    """The main job: a shipped policy (the DQN by default; DP where none is shipped) on a task, as a
    video, a phase portrait and its metrics beside the other shipped policies' (the DQN, the task's
    continuous one and the bench policy for any task), the paper's and the DP optimum's."""
    out = folder(args, args.out_dir)
    gl.check()  # before the work: no GL is a one-line error, not one after a minute
    from mjcyl import plots
    from mjcyl.control import shipped_policy
    from mjcyl.control.shipped import BENCH, shipped_continuous
    from mjcyl.evaluate import comparison, evaluate
    from mjcyl.paper import PAPER_RL, PAPER_SU
    from mjcyl.render import render_video

    def shown(name: str) -> str:  # a shipped policy's row
        return "bench policy (any task)" if name == BENCH else f"{name.upper()} (shipped policy)"

    smooth = shipped_continuous(args.task)
    try:
        shipped_policy(args.task, None if args.controller == "dqn" else args.controller)
        controller, label = args.controller, shown(args.controller)
    except FileNotFoundError:
        if args.controller != "dqn":
            raise
        controller, label = "dp", "DP (no DQN shipped)"
    result, traj = evaluate(controller, task=args.task, backend=args.backend)
    optimum = result if controller == "dp" else evaluate("dp", task=args.task, backend=args.backend)[0]
    beside = []  # the other shipped policies: the DQN, the task's smooth one and the bench policy
    for other in ("dqn", smooth, BENCH):
        if other is None or other == controller or (other == "dqn" and controller == "dp"):
            continue
        beside.append((shown(other), evaluate(other, task=args.task, backend=args.backend)[0]))
    video = render_video(
        traj, plant_of(result).cylinder, result["tau_max"], out / "demo.mp4", slow_motion=DEMO_SLOW_MOTION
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


def add(sub: argparse._SubParsersAction) -> None:
    from mjcyl.tasks import TASKS

    demo = sub.add_parser(
        "demo",
        help="the main job: the shipped DQN on h2v (MuJoCo) as demo.mp4, demo_phase.png and its metrics",
        description="Play the shipped DQN policy (the DP optimum where none is shipped; or --controller) for one "
        f"episode; write demo.mp4 (real time, then the manoeuvre at {DEMO_SLOW_MOTION:g} x) and demo_phase.png; "
        "print its ISE, ITSE, settling time and torque variation beside the other shipped policies' (the DQN, "
        "the task's continuous-torque one and the bench policy), the DP optimum's and the paper's.",
    )
    demo.add_argument(
        "--controller",
        default="dqn",
        choices=["dqn", "sac", "td3", "ppo", "bench"],
        help="the shipped policy to show: dqn (default; bang-bang), the smooth continuous-torque one of that "
        "algorithm (shipped for the algorithm that did best on the task), or bench (one policy for any task)",
    )
    demo.add_argument("--task", default="h2v", choices=sorted(TASKS), help="default h2v")
    demo.add_argument("--backend", default="mujoco", choices=["mujoco", "analytic"], help=PLAYING_BACKEND)
    demo.add_argument(
        "--out-dir", default=".", metavar="DIR", help=f"where the two files go (default: here; {CREATES})"
    )
    demo.set_defaults(run=run)
