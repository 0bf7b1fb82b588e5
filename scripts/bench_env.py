"""Control steps per second of the environment, per backend (single env, random actions).

    python scripts/bench_env.py [--steps 20000]

Times `env.step` through gymnasium.make (its wrappers included) and through `env.unwrapped`,
MuJoCo's bare `mj_step` loop for the same simulated time, and a reset with new plant values. A
progress bar runs while it measures (updated every 1000 steps, which costs nothing measurable);
each row prints as soon as it is done.
Run it on an otherwise idle machine, a few times: the README quotes the range.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import mujoco
import numpy as np
from tqdm import tqdm

import mjcyl

CHUNK = 1000  # steps between progress-bar updates


def rate(step, n: int, label: str) -> float:
    """Steps per second of step(k) for k < n (the bar's own time excluded)."""
    elapsed = 0.0
    with tqdm(total=n, desc=label, unit="step", unit_scale=True, leave=False) as bar:
        for first in range(0, n, CHUNK):
            t0 = time.perf_counter()
            for k in range(first, min(first + CHUNK, n)):
                step(k)
            elapsed += time.perf_counter() - t0
            bar.update(min(CHUNK, n - first))
    return n / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=20000)
    args = parser.parse_args()
    actions = np.random.default_rng(0).integers(0, 3, args.steps)
    print(f"{'backend':10} {'wrapped steps/s':>16} {'unwrapped steps/s':>18} {'physics dt':>11}", flush=True)
    for backend in ("analytic", "mujoco"):
        env = gym.make(mjcyl.ENV_ID, task="h2v", backend=backend)
        results = []
        for target, label in ((env, f"{backend}, gymnasium.make"), (env.unwrapped, f"{backend}, unwrapped")):
            target.reset(seed=0)

            def step(k, target=target):
                _, _, terminated, truncated, _ = target.step(int(actions[k]))
                if terminated or truncated:
                    target.reset()

            results.append(rate(step, args.steps, label))
        dt = env.unwrapped.backend.physics.model.opt.timestep if backend == "mujoco" else 0.001
        print(f"{backend:10} {results[0]:16.0f} {results[1]:18.0f} {dt:11.0e}", flush=True)
    physics = mjcyl.Physics(mjcyl.load_model())
    n = round(0.01 / physics.model.opt.timestep)
    physics.set_state(0.3, 0.0, 0.0, 0.0268, 0.0, 0.0)
    bare = rate(lambda k: mujoco.mj_step(physics.model, physics.data, nstep=n), args.steps, "bare mj_step")
    print(f"bare mj_step(nstep={n}): {bare:.0f} control steps/s ({1e6 / bare / n:.2f} us per mj_step)")
    # a reset with new plant values (domain randomization): MuJoCo compiles its model again
    rng = np.random.default_rng(1)
    for backend in ("analytic", "mujoco"):
        env = gym.make(mjcyl.ENV_ID, task="h2v", backend=backend).unwrapped
        times = []
        for _ in range(200):
            parameters = {
                "mass": rng.uniform(0.015, 0.025),
                "a": rng.uniform(0.028, 0.036),
                "viscous": rng.uniform(0, 3e-5),
            }
            start = time.perf_counter()
            env.reset(options={"parameters": parameters})
            times.append(time.perf_counter() - start)
        ms = 1e3 * np.array(times)
        print(
            f"{backend}: reset with new plant values {np.median(ms):.2f} ms median, {np.percentile(ms, 95):.2f} ms p95"
        )


if __name__ == "__main__":
    main()
