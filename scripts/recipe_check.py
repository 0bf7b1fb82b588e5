"""Train every recipe of docs/recipes.md as `mjcyl train --task T --algo A` does, and check its goals.

    python scripts/recipe_check.py --algos td3 > docs/recipe-check/td3.md   # [--seed 0] [--out runs/recipe-check]

Per (task, algorithm) with a recipe: the config `mjcyl train` picks (mjcyl.training.recipes), trained
from scratch with its own budget and stopping rule on the analytic backend, then its best.zip
played on both backends. The goals: a DQN beats the paper's DQN (mjcyl.paper.beats_paper_rl); a
continuous policy meets the five of scripts/smooth_goals.py. Prints the table of the algorithms asked
for, after the command that wrote it: docs/recipe-check.md includes one per algorithm
(docs/recipe-check/A.md). A run folder already there (named by task, config and seed) is read, not
trained again.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from smooth_goals import goals

from mjcyl.evaluate import evaluate
from mjcyl.paper import beats_paper_rl
from mjcyl.tasks import TASKS
from mjcyl.training import train
from mjcyl.training.recipes import RECIPES, config_for


def dqn_goals(path: Path, task: str) -> dict[str, tuple[bool, str]]:
    """Per backend: whether the policy beats the paper's DQN, and its ISE and settling time."""
    met = {}
    for backend in ("analytic", "mujoco"):
        m = evaluate("dqn", policy=path, task=task, backend=backend, progress=False)[0]
        settle = "never" if m["settling_time"] is None else f"{m['settling_time']:.2f} s"
        met[backend] = (beats_paper_rl(task, m), f"ISE {m['ise']:.4f}, settling {settle}")
    return met


def smooth(path: Path) -> dict[str, tuple[bool, str]]:
    """Per backend: whether the policy meets all five smooth goals, and its ISE against the 21-level DP."""
    met = {}
    for backend in ("analytic", "mujoco"):
        g = goals(path, backend)
        missed = [name for name, ok in g["met"].items() if not ok]
        note = f", missed {', '.join(missed)}" if missed else ""
        met[backend] = (not missed, f"{g['ise_dp21']:.3f} × DP-21, band {1e3 * g['error_band']:.2f} mrad{note}")
    return met


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--algos", nargs="+", default=[a for a in RECIPES if RECIPES[a]], choices=list(RECIPES))
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS))
    parser.add_argument("--out", type=Path, default=Path("runs/recipe-check"))
    args = parser.parse_args(argv)
    rows = []
    for algo in args.algos:
        for task in args.tasks:
            if task not in RECIPES[algo]:
                continue
            config, _ = config_for(task, algo)
            run = args.out / f"{task}-{config.name}-s{args.seed}"
            if (run / "summary.json").is_file():
                summary = json.loads((run / "summary.json").read_text())
            else:
                summary = train(task, config=config, seed=args.seed, out=run, progress=False)
            best = run / "best.zip"
            met = dqn_goals(best, task) if algo == "dqn" else smooth(best)
            rows.append((task, algo, config.name, summary, met))
            print(f"{task} {algo}: {met}", file=sys.stderr, flush=True)
    command = " ".join(["python", "scripts/recipe_check.py", *(argv if argv is not None else sys.argv[1:])])
    print(f"`{command}` (seed {args.seed}, trained on the analytic backend, played on both):\n")
    print("| task | --algo | config | env steps | analytic | MuJoCo | goals met |")
    print("|---|---|---|---|---|---|---|")
    for task, algo, name, summary, met in rows:
        cells = [task, algo, f"`{name}`", f"{summary['timesteps']:,}"]
        cells += [met["analytic"][1], met["mujoco"][1], "yes" if all(ok for ok, _ in met.values()) else "**no**"]
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
