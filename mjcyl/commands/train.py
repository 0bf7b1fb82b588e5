"""`mjcyl train`: a policy on a task, with the task's recipe for the algorithm."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mjcyl.commands.options import CREATES, STUDY_BACKEND, add_cylinder_options, folder, plant_values, positive_int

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
    "bench": 800_000,
    "ppo": 1_000_000,
}


def run(args: argparse.Namespace) -> int:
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
        folder(args, out)
    summary = train(
        args.task,
        backend=args.backend,
        config=config,
        seed=args.seed,
        timesteps=args.timesteps,
        out=out,
        resume=args.resume,
        trust_checkpoint=args.trust_checkpoint,
        **plant_values(args),
    )
    print(json.dumps(summary, indent=1, default=str))
    return 0


def add(sub: argparse._SubParsersAction) -> None:
    from mjcyl.tasks import TASKS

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
        "strategies on its actor once it swings up (h2v's and h2h's smooth policies); bench (experimental): "
        "td3-swing on a history of angle readings and torques, each episode a random cylinder of the bench's ranges, "
        "sensor (0-2 x the lab's noise, 0-4 steps late), start and target (issue 31), then 200 generations of "
        "evolution strategies with the torque's steps weighed (as the shipped bench policy was polished). "
        f"Budgets (default --timesteps), in env steps: {budgets}; a ceiling, not a length: every config but paper "
        "stops once it has beaten the paper's DQN and its ISE stops improving (td3-es's ES phase: at most 450 "
        "generations after it; bench's ES starts then, or when its budget is spent)",
    )
    tr.add_argument("--seed", type=int, default=0, help="default 0")
    tr.add_argument(
        "--timesteps",
        type=positive_int,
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
    add_cylinder_options(tr)
    tr.set_defaults(run=run)
