"""The `mjcyl` command line."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path


def _demo(args: argparse.Namespace) -> int:
    """Roll both backends side by side under the same energy-pumping torque, printing their states."""
    import gymnasium as gym

    import mjcyl

    envs = {name: gym.make(mjcyl.ENV_ID, task=args.task, backend=name).unwrapped for name in ("analytic", "mujoco")}
    obs = {name: env.reset(seed=0)[0] for name, env in envs.items()}
    print(
        f"task {args.task}: theta0 {envs['mujoco'].theta0:.4f} -> theta_ref {envs['mujoco'].theta_ref:.4f} rad, "
        f"tau_max {envs['mujoco'].tau_max:g} N m"
    )
    cylinder = envs["mujoco"].cylinder
    target = cylinder.potential_energy(envs["mujoco"].theta_ref)
    print("torque: +-tau_max along omega while the energy E is below V(theta_ref), then 0 (coast)")
    print(
        f"{'t [s]':>6} {'theta analytic':>15} {'theta mujoco':>13} {'diff [rad]':>11} {'omega [rad/s]':>14} "
        f"{'x [mm]':>8} {'z [mm]':>7} {'slip [um]':>10}"
    )
    worst = 0.0
    for step in range(1, round(args.seconds / 0.01) + 1):
        for name, env in envs.items():
            theta, omega = float(obs[name][0]), float(obs[name][1])
            pumping = cylinder.energy(theta, omega) < target
            action = (2 if omega >= 0 else 0) if pumping else 1
            obs[name], _, _, _, info = env.step(action)
            if name == "mujoco":
                mj = info
        diff = float(obs["mujoco"][0]) - float(obs["analytic"][0])
        worst = max(worst, abs(diff))
        if step % 20 == 0:
            print(
                f"{mj['time']:6.2f} {obs['analytic'][0]:15.4f} {obs['mujoco'][0]:13.4f} {diff:11.2e} "
                f"{mj['omega']:14.3f} {1e3 * mj['x']:8.2f} {1e3 * mj['z']:7.3f} {1e6 * mj['slip']:10.2f}"
            )
    print(
        f"max |theta_mujoco - theta_analytic| over {args.seconds:g} s: {worst:.2e} rad "
        "(the loop is closed on each backend's own state, so the two drift apart once they disagree)"
    )
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    import json

    from mjcyl import plots
    from mjcyl.evaluate import evaluate, table

    result, traj = evaluate(
        args.controller,
        task=args.task,
        backend=args.backend,
        policy=args.policy,
        action_type=args.action_type,
        **_cylinder(args),
    )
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

    config = get_config(args.config)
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


def _cylinder(args: argparse.Namespace) -> dict:
    """The cylinder options given on the command line; the env's defaults fill the rest."""
    return {name: getattr(args, name) for name in ("mass", "a", "b", "tau_max") if getattr(args, name) is not None}


def _add_cylinder_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--mass", type=_positive, help="kg (default 0.020)")
    parser.add_argument("--a", type=_positive, help="semi-major axis, m (default 0.034)")
    parser.add_argument("--b", type=_positive, help="semi-minor axis, m (default 0.026)")
    parser.add_argument("--tau-max", type=_positive, help="torque limit, N m (default 1e-3)")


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
    demo = sub.add_parser("demo", help="roll both backends side by side and print their states")
    demo.add_argument("--task", default="h2v", choices=sorted(TASKS))
    demo.add_argument("--seconds", type=float, default=3.0, help="simulated time (default 3 s)")

    ev = sub.add_parser("evaluate", help="run a controller for one episode and print the paper's metrics")
    ev.add_argument("--controller", required=True, choices=["dqn", "su", "dp"])
    ev.add_argument("--policy", help="DQN policy .zip (default: the one shipped for the task)")
    ev.add_argument("--task", default="h2v", choices=sorted(TASKS))
    ev.add_argument("--backend", default="mujoco", choices=["mujoco", "analytic"])
    _add_cylinder_options(ev)
    ev.add_argument(
        "--action-type",
        choices=["continuous", "discrete"],
        help="default: su continuous (as the paper), dp and dqn discrete",
    )
    ev.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    ev.add_argument("--plot", metavar="DIR", help="write θ(t)/τ(t) and phase-portrait PNGs into DIR")

    tr = sub.add_parser("train", help="train a DQN on a task (stable-baselines3)")
    tr.add_argument("--task", default="h2v", choices=sorted(TASKS))
    tr.add_argument("--backend", default="analytic", choices=["analytic", "mujoco"])
    tr.add_argument("--config", default="fast", choices=["fast", "paper"], help="default fast; paper: the paper's DQN")
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--timesteps", type=_positive_int, help="env steps in all (default: the config's budget)")
    tr.add_argument("--out", type=Path, help="run folder (default runs/<task>-<backend>-<config>-s<seed>/)")
    tr.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    _add_cylinder_options(tr)

    args = parser.parse_args(argv)
    try:
        if args.command == "demo":
            if not (math.isfinite(args.seconds) and args.seconds > 0):
                parser.error("--seconds must be > 0")
            return _demo(args)
        if args.command == "train":
            return _train(args)
        if args.policy and args.controller != "dqn":
            parser.error("--policy is for --controller dqn")
        return _evaluate(args)
    except (ValueError, FileNotFoundError, FileExistsError, RuntimeError) as exc:
        print(f"mjcyl {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
