"""The robustness study of docs/robustness.md: SU, the nominal DP, the shipped DQN and the robust DQN,
each designed for the nominal cylinder, on the four tasks and both backends (mjcyl.study.robustness).

    python scripts/robustness_study.py [--out robustness-study] [--workers 2] [--backends analytic mujoco]
                                       [--tasks v2v h2v h2h v2h] [--report-only]

Cases are stored in OUT/cells as they finish (a rerun skips them; the oracles are shared by all
controllers), each controller's summary in OUT/<controller>-<task>-<backend>.json; then the figures
docs/robustness-<axis>.png and the tables of docs/robustness.md are written from what OUT holds.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

# label: (mjcyl robustness --controller, --policy, --predict) — "robust" is the shipped robust DQN
CONTROLLERS = {
    "SU": ("su", None, False),
    "DP (nominal)": ("dp", None, False),
    "DQN": ("dqn", None, False),
    "DQN + predictor": ("dqn", None, True),
    "robust DQN": ("dqn", "robust", False),
}
TASKS = ("v2v", "h2v", "h2h", "v2h")
BACKENDS = ("analytic", "mujoco")
STYLE = {
    "SU": "tab:green",
    "DP (nominal)": "tab:blue",
    "DQN": "tab:orange",
    "DQN + predictor": "tab:purple",
    "robust DQN": "tab:red",
}


def summary_path(out: Path, label: str, task: str, backend: str) -> Path:
    return out / f"{label.replace(' ', '_').replace('(', '').replace(')', '')}-{task}-{backend}.json"


def run(out: Path, tasks, backends, labels, workers: int) -> None:
    from mjcyl.control.shipped import shipped_policy
    from mjcyl.files import write_atomic
    from mjcyl.study.robustness import STUDY_SWEEPS, robustness, table

    for backend in backends:
        for task in tasks:
            for label in labels:
                controller, policy, predict = CONTROLLERS[label]
                if policy == "robust":
                    try:
                        policy = shipped_policy(task, "robust")
                    except FileNotFoundError as error:
                        print(f"skipped {label} on {task}: {error}")
                        continue
                start = time.perf_counter()
                summary = robustness(
                    controller,
                    task,
                    backend,
                    out,
                    policy=policy,
                    predict=predict,
                    sweeps=STUDY_SWEEPS,
                    workers=workers,
                    progress=True,
                )
                summary["label"] = label
                path = summary_path(out, label, task, backend)
                write_atomic(path, lambda f, s=summary: f.write(json.dumps(s, indent=1).encode()))
                print(table(summary), f"\n  ({time.perf_counter() - start:.0f} s)\n", flush=True)


def load(out: Path) -> dict:
    found = {}
    for label in CONTROLLERS:
        for task in TASKS:
            for backend in BACKENDS:
                path = summary_path(out, label, task, backend)
                if path.is_file():
                    found[label, task, backend] = json.loads(path.read_text())
    return found


def figures(found: dict, docs: Path) -> list[Path]:
    """Per axis: ISE / oracle against the value, a column per task, one line per controller (analytic
    solid, MuJoCo dashed); a filled marker is a success, a hollow one a failure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mjcyl.study.robustness import STUDY_SWEEPS, UNITS

    paths = []
    for axis in STUDY_SWEEPS:
        fig, axes = plt.subplots(1, len(TASKS), figsize=(4 * len(TASKS), 3.4), sharey=True)
        for ax, task in zip(axes, TASKS, strict=True):
            for (label, t, backend), summary in found.items():
                if t != task:
                    continue
                rows = [r for r in summary["sweeps"] if r["axis"] == axis]
                x = np.array([r["value"] for r in rows], dtype=float)
                y = np.array([r["ise"] / r["oracle_ise"] for r in rows])
                ok = np.array([r["success"] for r in rows])
                style = "-" if backend == "analytic" else "--"
                line = ax.plot(x, y, style, color=STYLE[label], label=f"{label} ({backend})", lw=1.2)[0]
                ax.scatter(x[ok], y[ok], color=line.get_color(), s=18, zorder=3)
                ax.scatter(x[~ok], y[~ok], facecolors="none", edgecolors=line.get_color(), s=30, zorder=3)
            ax.set_yscale("log")
            ax.set_title(task)
            ax.set_xlabel(f"{axis} [{UNITS[axis]}]")
            ax.grid(alpha=0.3)
        axes[0].set_ylabel("ISE / oracle's")
        legend = {}
        for ax in axes:  # every controller and backend once, whichever task it ran on
            for handle, name in zip(*ax.get_legend_handles_labels(), strict=True):
                legend.setdefault(name, handle)
        fig.legend(legend.values(), legend.keys(), loc="upper center", ncol=5, fontsize=7, frameon=False)
        fig.tight_layout(rect=(0, 0, 1, 0.86))
        path = docs / f"robustness-{axis}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def lab_table(found: dict) -> str:
    lines = [
        "| task | controller | backend | success | ISE / oracle, median | p90 | failed cylinders |",
        "|---|---|---|---|---|---|---|",
    ]
    for task in TASKS:
        for label in CONTROLLERS:
            for backend in BACKENDS:
                s = found.get((label, task, backend))
                if s is None or "lab_set" not in s:
                    continue
                lab = s["lab_set"]
                failed = ", ".join(map(str, lab["failed"][:12])) + (" …" if len(lab["failed"]) > 12 else "")
                lines.append(
                    f"| {task} | {label} | {backend} | {lab['success_rate']:.0%} | {lab['ise_ratio_median']:.2f} |"
                    f" {lab['ise_ratio_p90']:.2f} | {failed or '–'} |"
                )
    return "\n".join(lines)


def sweep_table(found: dict, backend: str = "analytic") -> str:
    """Per axis and controller: the values at which it fails, over the four tasks."""
    from mjcyl.study.robustness import STUDY_SWEEPS

    lines = ["| axis | " + " | ".join(CONTROLLERS) + " |", "|---|" + "---|" * len(CONTROLLERS)]
    for axis in STUDY_SWEEPS:
        cells = []
        for label in CONTROLLERS:
            fails, worst, tasks = [], 0.0, 0
            for task in TASKS:
                s = found.get((label, task, backend))
                if s is None:
                    continue
                tasks += 1
                for r in s["sweeps"]:
                    if r["axis"] == axis:
                        worst = max(worst, r["ise"] / r["oracle_ise"])
                        if not r["success"]:
                            fails.append(f"{task} {r['value']:g}")
            held = f"fails {', '.join(fails)}" if fails else "all hold"
            cells.append(f"{held}; worst × {worst:.3g}" if tasks else "–")
        lines.append(f"| {axis} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("robustness-study"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--tasks", nargs="+", default=list(TASKS))
    parser.add_argument("--backends", nargs="+", default=list(BACKENDS))
    parser.add_argument("--controllers", nargs="+", default=list(CONTROLLERS), metavar="LABEL")
    parser.add_argument("--report-only", action="store_true")
    parser.add_argument("--docs", type=Path, default=Path("docs"))
    args = parser.parse_args()
    if not args.report_only:
        run(args.out, args.tasks, args.backends, args.controllers, args.workers)
    found = load(args.out)
    for path in figures(found, args.docs):
        print("wrote", path)
    print(lab_table(found))
    print()
    print(sweep_table(found, "analytic"))
    print()
    print(sweep_table(found, "mujoco"))


if __name__ == "__main__":
    main()
