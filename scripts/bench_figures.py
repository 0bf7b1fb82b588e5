"""The bench controller's sweeps (issue 31): success and ISE over each case's oracle against every axis of
`mjcyl robustness` (mass, a, τ_max, losses, sensor noise, latency 0-4 with and without the lab's noise and on
the angle alone, actuator lag), one axis at a time on the nominal cylinder, for the shipped bench policy
beside the robust DQN, the task's TD3 and SU, on the paper's four tasks:

    python scripts/bench_figures.py [--out bench-goals] [--tasks v2v h2v h2h v2h] [--backend analytic]
                                    [--controllers bench dqn-robust td3 su] [--workers 2]
                                    [--docs docs/bench-goals]

The cases are mjcyl robustness's, stored in OUT/cells (shared with scripts/bench_goals.py, so the oracles
and the latency sweeps are not played twice); the figures go to DOCS/sweep-<axis>.png.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

# label: (mjcyl robustness --controller, --policy)
CONTROLLERS = {
    "bench policy": ("bench", None),
    "robust DQN": ("dqn", "robust"),
    "TD3": ("td3", None),
    "SU": ("su", None),
}
STYLE = {"bench policy": "tab:red", "robust DQN": "tab:blue", "TD3": "tab:orange", "SU": "tab:green"}
SHORT = {"bench": "bench policy", "dqn-robust": "robust DQN", "td3": "TD3", "su": "SU"}  # --controllers
TASKS = ("v2v", "h2v", "h2h", "v2h")


def measure(out: Path, tasks, labels, backend: str, workers: int) -> dict:
    """Each controller's sweeps on each task: {(label, task): [sweep rows]}."""
    from mjcyl.study.robustness import SWEEPS, robustness

    found = {}
    for task in tasks:
        for label in labels:
            controller, policy = CONTROLLERS[label]
            summary = robustness(
                controller, task, backend, out, policy=policy, lab_size=0, sweeps=SWEEPS, workers=workers
            )
            found[label, task] = summary["sweeps"]
    return found


def figures(found: dict, tasks, backend: str, docs: Path) -> list[Path]:
    """Per axis: ISE / oracle against the value, a column per task, a line per controller; a filled
    marker is a success (within 0.02 rad from 3 s on), a hollow one a failure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mjcyl.study.robustness import SWEEPS, UNITS

    docs.mkdir(parents=True, exist_ok=True)
    paths = []
    for axis in SWEEPS:
        fig, axes = plt.subplots(1, len(tasks), figsize=(4 * len(tasks), 3.4), sharey=True, squeeze=False)
        for ax, task in zip(axes[0], tasks, strict=True):
            for label in CONTROLLERS:
                rows = [r for r in found.get((label, task), []) if r["axis"] == axis]
                if not rows:
                    continue
                x = np.array([r["value"] for r in rows], dtype=float)
                y = np.array([r["ise"] / r["oracle_ise"] for r in rows])
                ok = np.array([r["success"] for r in rows])
                wins = int(ok.sum())
                line = ax.plot(x, y, color=STYLE[label], lw=1.2, label=label)[0]
                ax.scatter(x[ok], y[ok], color=line.get_color(), s=18, zorder=3)
                ax.scatter(x[~ok], y[~ok], facecolors="none", edgecolors=line.get_color(), s=30, zorder=3)
                ax.annotate(
                    f"{label}: {wins}/{len(rows)}", (0.02, 0.97 - 0.07 * list(CONTROLLERS).index(label)),
                    xycoords="axes fraction", va="top", fontsize=7, color=line.get_color(),
                )  # fmt: skip
            ax.set_yscale("log")
            ax.set_title(f"{task} ({backend})")
            ax.set_xlabel(f"{axis} [{UNITS[axis]}]" if UNITS[axis] else axis)
            ax.grid(alpha=0.3)
        axes[0][0].set_ylabel("ISE / oracle's (filled: success)")
        handles, names = axes[0][0].get_legend_handles_labels()
        fig.legend(handles, names, loc="upper center", ncol=len(CONTROLLERS), fontsize=8, frameon=False)
        fig.tight_layout(rect=(0, 0, 1, 0.9))
        path = docs / f"sweep-{axis}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("bench-goals"), help="the study's store (OUT/cells)")
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    parser.add_argument("--backend", default="analytic", choices=["analytic", "mujoco"])
    parser.add_argument("--controllers", nargs="+", default=list(SHORT), choices=SHORT)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--docs", type=Path, default=Path("docs/bench-goals"), help="where the figures go")
    args = parser.parse_args()
    found = measure(args.out, args.tasks, [SHORT[c] for c in args.controllers], args.backend, args.workers)
    for path in figures(found, args.tasks, args.backend, args.docs):
        print("wrote", path)


if __name__ == "__main__":
    main()
