"""The README's picture and table, from the runs themselves.

    python scripts/front_page.py [--backend mujoco]

- docs/demo-strip.png: six frames of `mjcyl demo`'s episode (the shipped DQN swinging h2v up and
  holding it), left to right.
- The README's table between its `<!-- front-table -->` markers: per task, the paper's RL (DQN)
  settling time and ISE, the shipped DQN's and TD3's, and the DP optimum's, each one 2048-step
  episode on the backend.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np

from mjcyl.commands.options import plant_of
from mjcyl.evaluate import as_printed, evaluate
from mjcyl.files import write_atomic
from mjcyl.paper import PAPER_RL
from mjcyl.render import Renderer, state_at
from mjcyl.tasks import TASKS

ROOT = Path(__file__).resolve().parents[1]
STRIP_TIMES = (0.0, 0.3, 0.4, 0.5, 0.6, 1.5)  # s: rest, the swing, the arrival, the hold
MARKERS = ("<!-- front-table -->", "<!-- /front-table -->")


def strip(backend: str, out: Path) -> None:
    result, traj = evaluate("dqn", task="h2v", backend=backend)
    renderer = Renderer(plant_of(result).cylinder, result["tau_max"], traj.theta_ref)  # 640 x 480: a small HUD
    frames = [renderer.frame(*state_at(traj, t)) for t in STRIP_TIMES]
    halved = [f.reshape(f.shape[0] // 2, 2, f.shape[1] // 2, 2, 3).mean(axis=(1, 3)).astype(np.uint8) for f in frames]
    import imageio.v3 as iio

    write_atomic(out, lambda f: iio.imwrite(f, np.concatenate(halved, axis=1), extension=".png"))
    print(f"wrote {out}")


def cell(metrics: dict) -> str:
    metrics = as_printed(metrics) if "steps" in metrics else metrics
    settle = "never" if metrics["settling_time"] is None else f"{metrics['settling_time']:.2f} s"
    ise = "–" if metrics.get("ise") is None else f"{metrics['ise']:.3f}"
    return f"{settle}, {ise}"


def table(backend: str) -> str:
    lines = [
        "| task | paper's DQN | our DQN | our TD3 (smooth) | DP optimum |",
        "|---|---|---|---|---|",
    ]
    for task, spec in TASKS.items():
        ours = [evaluate(name, task=task, backend=backend)[0] for name in ("dqn", "td3", "dp")]
        name = f"{task}: {spec.theta0:.2f} → {spec.theta_ref:.2f} rad"
        lines.append(f"| {name} | {cell(PAPER_RL[task]._asdict())} | " + " | ".join(cell(m) for m in ours) + " |")
    note = (
        f"Settling time and ISE [rad² s], one 2048-step episode on the {backend} backend from the task's start "
        "(the paper gives no ISE for v2v and v2h). Regenerate: `python scripts/front_page.py`."
    )
    return "\n".join([*lines, "", note])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--backend", default="mujoco", choices=["mujoco", "analytic"])
    args = parser.parse_args()
    strip(args.backend, ROOT / "docs" / "demo-strip.png")
    readme = ROOT / "README.md"
    text = readme.read_text()
    begin, end = MARKERS
    pattern = re.compile(re.escape(begin) + ".*?" + re.escape(end), flags=re.S)
    if not pattern.search(text):
        raise SystemExit(f"README.md has no {begin} ... {end} markers")
    text = pattern.sub(lambda _: f"{begin}\n{table(args.backend)}\n{end}", text)
    write_atomic(readme, lambda f: f.write(text.encode()))
    print(f"wrote the table into {readme}")


if __name__ == "__main__":
    main()
