"""What stable-baselines3's algorithms reach on the env with their *default* hyperparameters.

`DQN("MlpPolicy", env)` on the three actions and `SAC("MlpPolicy", env)` on the continuous torque (the
env's default action units), nothing else set, on the plain env (the task's start at rest, 2048-step
episodes, eq. 2's reward without a floor) of the analytic backend; then each greedy policy's ISE
over one episode by mjcyl's own evaluation, beside the DP's (the least ISE of the three actions).
Prints a markdown table, with the command that regenerates it:

    python scripts/sb3_defaults.py --task v2v --steps 100000 --seed 0
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import gymnasium as gym
import torch

import mjcyl
from mjcyl.evaluate import as_printed, evaluate

ALGOS = {"dqn": "discrete", "sac": "continuous"}


def train(algo: str, task: str, steps: int, seed: int, out: Path) -> tuple[Path, float, str]:
    """The algorithm's default model after `steps` env steps, saved under `out`; its wall time and action units."""
    import stable_baselines3

    action_type = ALGOS[algo]
    env = gym.make(mjcyl.ENV_ID, task=task, backend="analytic", action_type=action_type)
    units = env.get_wrapper_attr("action_units") if action_type == "continuous" else "-"
    model = getattr(stable_baselines3, algo.upper())("MlpPolicy", env, seed=seed, device="cpu")
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    seconds = time.perf_counter() - start
    path = out / f"{task}-{algo}-default-{steps}-s{seed}.zip"
    model.save(path)
    return path, seconds, units


def settling(result: dict) -> str:
    s = as_printed(result)["settling_time"]  # None: never, or only in the last second (no hold seen)
    return "never" if s is None else f"{s:.2f} s"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="v2v", choices=sorted(mjcyl.TASKS))
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--algos", nargs="+", default=list(ALGOS), choices=list(ALGOS))
    parser.add_argument("--out", type=Path, default=Path("runs/sb3-defaults"))
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    dp, _ = evaluate("dp", task=args.task, backend="analytic", progress=False)
    rows = []
    for algo in args.algos:
        path, seconds, units = train(algo, args.task, args.steps, args.seed, args.out)
        result, _ = evaluate(algo, policy=path, task=args.task, backend="analytic", progress=False)
        rows.append((algo, seconds, units, result))
        print(f"{algo}: ISE {result['ise']:.4f} after {seconds:.0f} s", file=sys.stderr)
    command = " ".join(["python", "scripts/sb3_defaults.py", *(argv if argv is not None else sys.argv[1:])])
    print(f"`{command}` (SB3 defaults, analytic backend, task {args.task}, seed {args.seed}):\n")
    print("| algorithm | action units | steps | ISE | ISE / DP | settling | training wall time |")
    print("|---|---|---|---|---|---|---|")
    for algo, seconds, units, r in rows:
        ratio = r["ise"] / dp["ise"]
        cells = [algo.upper(), units, f"{args.steps:,}", f"{r['ise']:.4f}", f"{ratio:.2f}", settling(r)]
        print("| " + " | ".join([*cells, f"{seconds:.0f} s"]) + " |")
    print(f"| DP | - | - | {dp['ise']:.4f} | 1.00 | {settling(dp)} | - |")
    print(f"\n(torch threads 1, OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')})")


if __name__ == "__main__":
    main()
