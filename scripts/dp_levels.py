"""What a finer actuator buys: the DP optimum with L torque levels, L = 3, 5, 11, 21, 41.

    python scripts/dp_levels.py [--tasks v2v h2v h2h v2h] [--levels 3 5 11 21 41] [--json FILE]

For each task and L: the closed-loop ISE of the DP controller (analytic backend; three levels play
the env's discrete actions, more play continuous torques), its ratio to the three-level optimum,
settling time, error band and torque_variation, the solve's wall time and its peak memory (numpy's
and scipy's allocations, by tracemalloc), on the default grid (mjcyl.control.dp.GRID). Each solve
runs afresh (not from the cache) in a process of its own, so the memory of one does not count in
the next.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import tracemalloc
from pathlib import Path

from mjcyl.control.dp import DPController, default_grid, solve
from mjcyl.env import EllipticCylinderEnv
from mjcyl.files import write_atomic
from mjcyl.rollout import rollout
from mjcyl.tasks import TASKS

LEVELS = (3, 5, 11, 21, 41)


def one(task: str, levels: int) -> dict:
    """Solve afresh (no cache: the time and memory are the solve's) and play it."""
    env = EllipticCylinderEnv(task=task, backend="analytic", action_type="discrete" if levels == 3 else "continuous")
    grid = default_grid(env.plant, env.theta0, env.theta_ref)
    tracemalloc.start()
    solution = solve(env.plant, env.theta_ref, grid, progress=False, levels=levels)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    metrics = rollout(env, DPController(solution, env.plant, continuous=levels > 3)).metrics()
    return {"task": task, "levels": levels, "solve_s": solution.seconds, "peak_mb": peak / 2**20, **metrics}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=sorted(TASKS), choices=sorted(TASKS))
    parser.add_argument("--levels", nargs="+", type=int, default=list(LEVELS))
    parser.add_argument("--json", type=Path, help="write the rows to this file")
    args = parser.parse_args()
    rows = []
    print(
        f"{'task':5} {'L':>3} {'ISE':>8} {'/ L=3':>7} {'settle':>7} {'band mrad':>9} {'variation':>9} "
        f"{'solve s':>8} {'peak MB':>8}"
    )
    context = multiprocessing.get_context("spawn")
    for task in args.tasks:
        base = None
        for levels in args.levels:
            with context.Pool(1) as pool:  # a fresh process: tracemalloc's peak is this solve's alone
                row = pool.apply(one, (task, levels))
            base = base or row["ise"]
            row["ise_ratio"] = row["ise"] / base
            rows.append(row)
            settle = "never" if row["settling_time"] is None else f"{row['settling_time']:.2f}"
            print(
                f"{task:5} {levels:>3} {row['ise']:8.4f} {row['ise_ratio']:7.4f} {settle:>7} "
                f"{1e3 * row['error_band']:9.2f} {row['torque_variation']:9.1f} {row['solve_s']:8.1f} "
                f"{row['peak_mb']:8.0f}",
                flush=True,
            )
    if args.json:
        write_atomic(args.json, lambda f: f.write(json.dumps(rows, indent=1).encode()))


if __name__ == "__main__":
    main()
