"""What several commands share: the output checks, the plant's and the sensor's options, one episode of
a named controller, the executors' options, and the argument types."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path


def folder(args: argparse.Namespace, path) -> Path:
    """The output folder, checked (and made, with its missing parents) before any work."""
    from mjcyl.files import output_folder

    folder, created = output_folder(path)
    say_created(args, created)
    return folder


def output_path(args: argparse.Namespace, path, suffix: str) -> Path:
    """The output file, checked (and its missing folders made) before any work."""
    from mjcyl.files import output_file

    file, created = output_file(path, suffix)
    say_created(args, created)
    return file


def say_created(args: argparse.Namespace, created: list[Path]) -> None:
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


def plant_values(args: argparse.Namespace) -> dict:
    """The plant's values given on the command line; the ideal plant's defaults fill the rest."""
    return {name: getattr(args, name) for name in PLANT_OPTIONS if getattr(args, name) is not None}


def plant_of(result: dict):
    """The plant an evaluation ran on, from its result."""
    from analytic import Plant

    return Plant(**{name: result[name] for name in Plant.names() if name in result})


def controller_help(levels: bool) -> str:
    """--controller's help; `levels`: the command has --levels (robustness plays the DP's three torques)."""
    torques = "the three torques (or --levels)" if levels else "the three torques"
    return (
        "dqn: a trained DQN policy (the one shipped for the task, or --policy); sac, td3, ppo: a trained "
        "continuous-torque policy of that algorithm (the one shipped for the task, or --policy); bench: the one "
        "shipped policy for any task, start and target (a TD3 actor on a history of readings; with --theta0, "
        "--omega0, --theta-ref); su: the paper's "
        "swing-up + LQR (energy shaping, then a discrete LQR at the target); dp: the dynamic-programming optimum, "
        f"the least ISE any controller can reach with {torques}; solved once per cylinder and task, then cached; "
        "mpc: nonlinear MPC on the nominal model (CasADi and IPOPT: the ISE over 1.2 s, the torque and contact "
        "limits as constraints; 0.1 s or more a step: not real time); tvlqr: that program solved once for "
        "the swing-up, tracked by a time-varying LQR, then the LQR at the target; "
        "or yours: MODULE:FACTORY (a module on the path or a .py file, and a function in it that takes the "
        "design and returns an mjcyl.control.Controller; it is imported, and so runs: docs/your-controller.md)"
    )


CONTROLLER_HELP = controller_help(levels=True)


def controller_spec(text: str) -> str:
    """--controller's type: one of ours, or MODULE:FACTORY (imported when the command runs)."""
    from mjcyl.controller_names import OURS, is_valid

    if is_valid(text):
        return text
    raise argparse.ArgumentTypeError(f"{text!r}: give one of {', '.join(OURS)}, or MODULE:FACTORY")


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


def add_cylinder_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("the plant (SI units; the defaults are the paper's ideal cylinder)")
    group.add_argument("--mass", type=positive, metavar="KG", help="cylinder mass, kg (default 0.020)")
    group.add_argument("--a", type=positive, metavar="M", help="semi-major axis, m (default 0.034)")
    group.add_argument("--b", type=positive, metavar="M", help="semi-minor axis, m (default 0.026)")
    group.add_argument(
        "--tau-max", type=positive, metavar="NM", help="torque limit (with a field: the magnet's), N m (default 1e-3)"
    )
    group.add_argument(
        "--viscous",
        type=non_negative,
        metavar="C",
        help="viscous damping c, N m s/rad: a torque -c omega (default 0; "
        "3e-5 damps the rocking by a ratio of about 0.05)",
    )
    group.add_argument(
        "--rolling-resistance",
        type=non_negative,
        metavar="M",
        help="Coulomb rolling resistance mu_r, m: a couple "
        "-mu_r N sgn(omega), sticking at rest (default 0; 1e-4 to 1e-3 for hard materials)",
    )
    group.add_argument(
        "--friction",
        type=positive,
        metavar="MU",
        help="Coulomb friction of the plane (default 1); the analytic "
        "backend ends the episode when the cylinder would slip",
    )
    group.add_argument(
        "--actuator-lag",
        type=non_negative,
        metavar="S",
        help="first-order lag T of the actuator, s (default 0; an electromagnet's L/R)",
    )
    group.add_argument(
        "--tau-rate-max",
        type=non_negative,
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


def add_episode_options(parser: argparse.ArgumentParser) -> None:
    """What one episode is run with: the controller, its policy, the task, backend and cylinder."""
    from mjcyl.tasks import TASKS

    tasks = ", ".join(f"{name} {spec.theta0:.3g} -> {spec.theta_ref:.3g} rad" for name, spec in sorted(TASKS.items()))
    parser.add_argument("--controller", required=True, type=controller_spec, metavar="NAME", help=CONTROLLER_HELP)
    parser.add_argument(
        "--policy",
        metavar="ZIP",
        help="--controller dqn|sac|td3|ppo|bench: a stable-baselines3 policy .zip of that algorithm (bench: a "
        "TD3 history policy; default: the shipped one; dqn also 'robust', the shipped robust DQN), read as plain "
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
    parser.add_argument(
        "--theta0", type=float, metavar="RAD", help="start at this angle instead of the task's (|θ| ≤ 32π)"
    )
    parser.add_argument(
        "--omega0", type=float, metavar="RAD_PER_S", help="start at this speed instead of at rest (the task's)"
    )
    parser.add_argument(
        "--theta-ref", type=float, metavar="RAD",
        help="the target angle instead of the task's (π/2 + kπ: on the major axis, unstable; kπ: stable)",
    )  # fmt: skip
    parser.add_argument("--backend", default="mujoco", choices=["mujoco", "analytic"], help=PLAYING_BACKEND)
    add_cylinder_options(parser)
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
        type=noise,
        metavar="SIGMA_THETA,SIGMA_OMEGA",
        help="Gaussian noise on the measured angle (rad) and speed (rad/s), e.g. 0.002,0.05 (default none)",
    )
    sensor.add_argument(
        "--latency", type=non_negative_int, default=0, metavar="STEPS",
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


def positive_int(text: str) -> int:
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be an integer > 0, got {text}")
    return value


def positive(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def non_negative_int(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text}")
    return value


def noise(text: str) -> tuple[float, float]:
    parts = text.split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected SIGMA_THETA,SIGMA_OMEGA (two numbers), got {text!r}")
    return non_negative(parts[0]), non_negative(parts[1])


def non_negative(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return value


def fraction(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and 0 < value < 1):
        raise argparse.ArgumentTypeError(f"must be a fraction of real time between 0 and 1, got {text}")
    return value


EXECUTORS = ("local", "ray")  # mjcyl.study.EXECUTORS


def add_lab_size(parser: argparse.ArgumentParser, zero: str) -> None:
    """--lab-size: how many of the lab set's 100 cylinders a study plays (`zero`: what 0 means there)."""
    parser.add_argument(
        "--lab-size",
        type=int,
        choices=range(101),
        default=100,
        metavar="N",
        help=f"play the first N of the lab set's 100 cylinders (default all; 0: {zero})",
    )


def add_executor_options(parser: argparse.ArgumentParser, what: str) -> None:
    """Where a study's units of work run: how many at once, and on which executor."""
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=os.cpu_count() or 1,
        help=f"{what} at once (default: the CPUs, {os.cpu_count() or 1} here)",
    )
    parser.add_argument(
        "--executor", default="local", choices=EXECUTORS, help="local (default): a process pool; or ray"
    )
    parser.add_argument("--address", help="Ray: an existing cluster's address (default: start a local instance)")


def episode(args: argparse.Namespace):
    """One episode of the controller the options name: (metrics and what was run, trajectory)."""
    from mjcyl.evaluate import evaluate

    return evaluate(
        args.controller,
        task=args.task,
        theta0=args.theta0,
        omega0=args.omega0,
        theta_ref=args.theta_ref,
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
        **plant_values(args),
    )
