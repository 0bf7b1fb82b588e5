"""The measurement behind the fast config's stopping rule (TrainConfig.patience and min_gain).

    python scripts/stopping_rule.py --train --seeds 0 1 2 3 4   # the runs: ~75 min on 2 cores
    python scripts/stopping_rule.py                              # replay the rules over them

--train runs `fast` on each task and seed with no early stop, over the config's whole budget
(1 M steps), one run per worker (one core each), into --out/<task>-s<seed>/. A run is
deterministic and an early stop only cuts it short, so every stopping rule can then be replayed
over the stored evaluations (eval.csv) with mjcyl.training.callbacks.StoppingRule, the very code
`mjcyl train` stops with: where each rule would stop, the wall time to there, and the ISE best.zip
would hold, against the DP optimum and the time to the criterion (beating the paper's DQN).
"""

from __future__ import annotations

import argparse
import csv
import itertools
import multiprocessing
import statistics
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from mjcyl.tasks import TASKS
from mjcyl.training.callbacks import StoppingRule

PATIENCES = (3, 5, 10, 15, 20, 30, 40)
MIN_GAINS = (0.0, 0.002, 0.005, 0.01, 0.02)
BEFORE = (40, 0.0)  # the rule before issue 13: 40 evaluations (200 k steps) without a lower ISE
ALLOWED = 3.0, 180.0  # the aim: a run ends within 3 x its time to the criterion, or within a few minutes


def train_one(job: tuple[str, int, Path]) -> str:
    task, seed, out = job
    import torch

    from mjcyl.training import FAST, train

    torch.set_num_threads(1)
    if (out / "summary.json").is_file():
        return f"{out.name}: stored"
    if out.exists():  # a run cut short: start it again
        import shutil

        shutil.rmtree(out)
    summary = train(task, "analytic", FAST.replace(patience=-1), seed, None, out, progress=False)
    return f"{out.name}: {summary['wall_s']:.0f} s"


def evaluations(run: Path) -> list[dict]:
    with (run / "eval.csv").open(newline="") as f:
        return [
            {
                "timesteps": int(r["timesteps"]),
                "wall_s": float(r["wall_s"]),
                "ise": float(r["ise"]),
                "beats_paper": r["beats_paper"] == "1",
            }
            for r in csv.DictReader(f)
        ]


def replay(evals: list[dict], patience: int, min_gain: float) -> dict:
    """Where the rule stops this run, and what best.zip holds then."""
    rule = StoppingRule(patience, min_gain)
    for row in evals:
        rule.update(row)
        if rule.stopped:
            break
    return {
        "stop_steps": row["timesteps"],
        "stop_wall": row["wall_s"],
        "best": rule.best["ise"] if rule.best else float("nan"),
        "beats": bool(rule.best and rule.best["beats_paper"]),
        "criterion": rule.criterion,
    }


def dp_ise(task: str) -> float:
    from mjcyl.evaluate import evaluate

    return evaluate("dp", task=task, backend="analytic", progress=False)[0]["ise"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=sorted(TASKS), choices=sorted(TASKS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    parser.add_argument("--out", type=Path, default=Path("runs/stopping"))
    parser.add_argument("--train", action="store_true", help="train the runs that are not stored yet")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--show", metavar="PATIENCE,MIN_GAIN", help="one rule, run by run")
    args = parser.parse_args()

    jobs = [(task, seed, args.out / f"{task}-s{seed}") for seed in args.seeds for task in args.tasks]
    if args.train:
        with ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            for line in pool.map(train_one, jobs):
                print(line, flush=True)
    runs = {(task, seed): evaluations(out) for task, seed, out in jobs if (out / "summary.json").is_file()}
    if not runs:
        raise SystemExit(f"no finished runs under {args.out}; run with --train first")
    optimum = {task: dp_ise(task) for task in sorted({task for task, _ in runs})}
    print(f"{len(runs)} runs; DP ISE: " + ", ".join(f"{t} {v:.4f}" for t, v in optimum.items()))
    never = {key: replay(evals, -1, 0.0) for key, evals in runs.items()}
    worst = max(r["best"] / optimum[task] for (task, _), r in never.items())
    print(f"never stopping (1 M steps): worst best ISE / DP {worst:.3f}\n")

    before = {key: replay(evals, *BEFORE) for key, evals in runs.items()}
    print(
        f"columns: 'worse' counts runs whose best ISE is over 0.5 % above what the rule before this one "
        f"(patience {BEFORE[0]}, min_gain {BEFORE[1]:g}) kept; 'too long' those that ran past "
        f"{ALLOWED[0]:g} x their time to the criterion and past {ALLOWED[1]:.0f} s\n"
    )
    header = f"{'patience':>8} {'min_gain':>8} {'met':>5} {'worst ISE/DP':>12} {'> 1.05':>6} {'worse':>5} "
    header += f"{'worst wall/crit':>15} {'too long':>8} {'max wall s':>10} {'median wall s':>13} {'worst ISE at':>13}"
    print(header)
    for patience, min_gain in itertools.product(PATIENCES, MIN_GAINS):
        results = {key: replay(evals, patience, min_gain) for key, evals in runs.items()}
        ratios = {key: r["best"] / optimum[key[0]] for key, r in results.items()}
        worse = sum(r["best"] > 1.005 * before[key]["best"] for key, r in results.items())
        walls = [r["stop_wall"] for r in results.values()]
        stretch = [r["stop_wall"] / r["criterion"]["wall_s"] for r in results.values() if r["criterion"]]
        too_long = sum(
            r["stop_wall"] > max(ALLOWED[0] * r["criterion"]["wall_s"], ALLOWED[1])
            for r in results.values()
            if r["criterion"]
        )
        where = max(ratios, key=ratios.get)
        print(
            f"{patience:>8} {min_gain:>8g} {sum(r['beats'] for r in results.values()):>2}/{len(results):<2} "
            f"{max(ratios.values()):>12.3f} {sum(v > 1.05 for v in ratios.values()):>6} {worse:>5} "
            f"{max(stretch):>15.1f} {too_long:>8} {max(walls):>10.0f} {statistics.median(walls):>13.0f} "
            f"{where[0]:>8} s{where[1]}"
        )
    if args.show:
        patience, min_gain = int(args.show.split(",")[0]), float(args.show.split(",")[1])
        print(f"\npatience {patience}, min_gain {min_gain:g}, run by run:")
        print(
            f"{'run':<8} {'criterion s':>11} {'stop s':>7} {'x crit':>6} {'steps k':>7} {'ISE':>7} {'/ DP':>6} "
            f"{'before: s':>9} {'ISE':>7} {'/ DP':>6}"
        )
        for (task, seed), evals in sorted(runs.items()):
            r, b = replay(evals, patience, min_gain), before[(task, seed)]
            crit = r["criterion"]["wall_s"] if r["criterion"] else float("nan")
            print(
                f"{task}-s{seed:<4} {crit:>11.0f} {r['stop_wall']:>7.0f} {r['stop_wall'] / crit:>6.1f} "
                f"{r['stop_steps'] / 1e3:>7.0f} {r['best']:>7.4f} {r['best'] / optimum[task]:>6.3f} "
                f"{b['stop_wall']:>9.0f} {b['best']:>7.4f} {b['best'] / optimum[task]:>6.3f}"
            )


if __name__ == "__main__":
    main()
