"""Rendering speed: frames/s of mjcyl.render.Renderer alone and with H.264 encoding, and the wall
time of a whole `mjcyl render` (rollout, rendering, encoding).

    python scripts/bench_render.py                      # 640 x 480, 300 frames
    python scripts/bench_render.py --width 1280 --height 960 --frames 200
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import mjcyl  # noqa: F401  (chooses the GL backend before mujoco is imported)
from analytic import EllipticCylinder
from mjcyl.render import Renderer, write_video


def states(n: int, cylinder: EllipticCylinder) -> list[tuple[float, float, float]]:
    """A full turn and back: (θ, x, z) with the no-slip center."""
    theta = np.pi * (1 - np.cos(np.linspace(0, 2 * np.pi, n)))
    x = cylinder.rolled_distance(theta, 0.0)
    return list(zip(theta, x, cylinder.center_height(theta), strict=True))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--frames", type=int, default=300)
    args = parser.parse_args()

    cylinder = EllipticCylinder(0.020, 0.034, 0.026)
    poses = states(args.frames, cylinder)
    print(
        f"MUJOCO_GL={os.environ.get('MUJOCO_GL')}, {args.width} x {args.height}, {args.frames} frames, "
        f"{os.cpu_count()} CPUs"
    )
    with Renderer(cylinder, 1e-3, np.pi / 2, args.width, args.height) as renderer:
        renderer.frame(*poses[0], 0.0, 0.0)  # warm up
        start = time.perf_counter()
        for k, (theta, x, z) in enumerate(poses):
            renderer.frame(theta, x, z, k / 30, 1e-3)
        render_fps = args.frames / (time.perf_counter() - start)
        print(f"render only:       {render_fps:7.1f} frames/s")
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            frames = (renderer.frame(theta, x, z, k / 30, 1e-3) for k, (theta, x, z) in enumerate(poses))
            write_video(Path(tmp) / "bench.mp4", frames, fps=30)
            print(f"render + encode:   {args.frames / (time.perf_counter() - start):7.1f} frames/s")

    with tempfile.TemporaryDirectory() as tmp:
        command = [
            sys.executable,
            "-m",
            "mjcyl.cli",
            "render",
            "--task",
            "h2v",
            "--backend",
            "mujoco",
            "--controller",
            "dqn",
            "--out",
            str(Path(tmp) / "h2v.mp4"),
        ]
        start = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True)
        print(f"mjcyl render (h2v, mujoco, dqn, default span): {time.perf_counter() - start:.1f} s wall")


if __name__ == "__main__":
    main()
