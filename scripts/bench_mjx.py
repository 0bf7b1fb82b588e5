"""Env steps per second of the MJX vector env (mjcyl.vec_mjx) at many envs, beside the CPU backends.

    python scripts/bench_mjx.py [--envs 1024 16384 65536] [--seconds 5] [--out FILE]

On a machine with a GPU (JAX's CUDA build installed: pip install "jax[cuda12]") MJX runs there; on
the CPU it runs too, slowly (give small --envs). Random discrete actions on h2v, the default cylinder;
episodes end and restart as the env's do. Beside it, in the same run: the single MuJoCo env, the
threaded MuJoCo vector env at 64 envs on every core, and the analytic vector env at each size. The
first MJX step compiles (its seconds are given apart); every rate is after it.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np

from mjcyl.env import EllipticCylinderEnv
from mjcyl.vectors import vector_env


def rate(env, seconds: float) -> float:
    """Env steps/s of random discrete actions for `seconds` (after one untimed step)."""
    rng, n = np.random.default_rng(0), env.num_envs
    env.step(rng.integers(0, 3, n))
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        env.step(rng.integers(0, 3, n))
        count += n
    return count / (time.perf_counter() - start)


def single_rate(seconds: float) -> float:
    env, rng = EllipticCylinderEnv(task="h2v", backend="mujoco"), np.random.default_rng(0)
    env.reset(seed=0)
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        _, _, terminated, truncated, _ = env.step(int(rng.integers(0, 3)))
        if terminated or truncated:
            env.reset()
        count += 1
    return count / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", type=int, nargs="+", default=[1024, 16384, 65536])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--out", type=Path, help="also write the table to this Markdown file")
    args = parser.parse_args()
    import jax

    device = jax.devices()[0]
    lines = [
        f"`python scripts/bench_mjx.py --envs {' '.join(map(str, args.envs))}` on {device.platform} "
        f"({device.device_kind}), {os.cpu_count()} CPU cores ({platform.machine()}), h2v, random discrete actions.",
        "",
        "| backend | envs | env steps/s | first step (compiles) [s] |",
        "|---|---|---|---|",
        f"| MuJoCo, one env | 1 | {single_rate(args.seconds):,.0f} | |",
    ]
    threaded = vector_env(64, "h2v", backend="mujoco")
    threaded.reset(seed=0)
    lines.append(f"| MuJoCo on {threaded.threads} threads | 64 | {rate(threaded, args.seconds):,.0f} | |")
    threaded.close()
    print("\n".join(lines), flush=True)
    for n in args.envs:
        analytic = vector_env(n, "h2v")
        analytic.reset(seed=0)
        lines.append(f"| analytic | {n} | {rate(analytic, args.seconds):,.0f} | |")
        print(lines[-1], flush=True)
        start = time.perf_counter()
        mjx = vector_env(n, "h2v", backend="mjx")
        mjx.reset(seed=0)
        mjx.step(np.ones(n, dtype=int))
        compile_s = time.perf_counter() - start
        lines.append(f"| MJX | {n} | {rate(mjx, args.seconds):,.0f} | {compile_s:.1f} |")
        print(lines[-1], flush=True)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text("\n".join(lines) + "\n")
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
