"""The paper's figures, drawn from our controllers (headless PNGs into --out, default figures/):

rewards.png                 eq. 1 and eq. 2 over (θ, ω) on h2v (Fig. 6)
phase-<task>-dqn.png        the shipped DQN's phase portrait per task (Fig. 9)
theta-grid-su-<task>.png    SU's θ(t) over the paper's mass and semi-axis sweep (Fig. 8's grid;
                            the paper's Fig. 8 shows its DQNs, which need a policy per cylinder)
response-su-<task>.png      SU's θ(t) and τ(t) on the default cylinder (Fig. 11/12)
phase-su-<task>.png         SU's phase portrait (Fig. 13)
training-curve.png          with --run DIR: that `mjcyl train` run's curve (Fig. 7)

python scripts/figures.py [--backend analytic|mujoco] [--out figures] [--run runs/h2v-analytic-fast-s0]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from tqdm import tqdm

from mjcyl import plots
from mjcyl.evaluate import evaluate
from mjcyl.tasks import TASKS

# The paper's sweep (Tables 2-3): the mass at a = 34 mm, and the semi-major axis at m = 20 g; b = 26 mm.
SWEEP = [{"mass": m, "a": 0.034} for m in (0.015, 0.020, 0.025)] + [
    {"mass": 0.020, "a": a} for a in (0.028, 0.030, 0.032, 0.036)
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--backend", default="analytic", choices=["analytic", "mujoco"])
    parser.add_argument("--out", type=Path, default=Path("figures"))
    parser.add_argument("--run", type=Path, help="a `mjcyl train` run folder to draw the training curve of")
    args = parser.parse_args()
    out, backend = args.out, args.backend
    written = [plots.reward_heatmaps(out / "rewards.png")]

    for task in tqdm(sorted(TASKS), desc="DQN phase portraits"):
        result, traj = evaluate("dqn", task=task, backend=backend, progress=False)
        written.append(
            plots.phase(traj, out / f"phase-{task}-dqn.png", f"DQN {task} ({backend}), ISE {result['ise']:.3f}")
        )

    for task in ("h2v", "h2h"):
        panels = []
        for params in tqdm(SWEEP, desc=f"SU sweep {task}"):
            result, traj = evaluate("su", task=task, backend=backend, **params)
            label = f"m {1e3 * params['mass']:g} g, a {1e3 * params['a']:g} mm: ISE {result['ise']:.2f}"
            panels.append((label, traj))
        written.append(plots.theta_grid(panels, out / f"theta-grid-su-{task}.png", f"SU, {task} ({backend})"))
        result, traj = evaluate("su", task=task, backend=backend)
        title = f"SU {task} ({backend}), ISE {result['ise']:.3f}"
        written.append(plots.response(traj, out / f"response-su-{task}.png", title))
        written.append(plots.phase(traj, out / f"phase-su-{task}.png", title))

    if args.run:
        written.append(
            plots.training_curve(args.run / "log.csv", args.run / "eval.csv", out / "training-curve.png", str(args.run))
        )
    for path in written:
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
