"""Env steps per second of the MuJoCo vector env (mjcyl.vec_mujoco) against the single MuJoCo env, and
the bare physics stepped three ways; writes docs/mujoco-vec/table.md.

    python scripts/bench_mujoco_vec.py [--envs 1 2 8 64] [--threads 1 2] [--rounds 5] [--seconds 1]

Random discrete actions on h2v with the default cylinder; episodes end and restart as the env's do.
This machine is shared and its speed drifts by 2x within minutes, so each row alternates the single
env (EllipticCylinderEnv(backend="mujoco") stepped in a loop) and the vector env, `rounds` times for
`seconds` each, and gives the median of the rounds' ratios: a ratio of two rates measured side by
side holds where the rates themselves do not. "in mj_step" is the share of the one-thread vector
env's time spent in MuJoCo's step (GIL released); the rest is Python, which the threads take in turns
while another one steps its physics.
The physics rows step 64 models' data 100 physics steps a control step and nothing else: in a loop on
one thread, on threads over each env's own MjData (what the vector env does), and with
`mujoco.rollout` (its own thread pool over state vectors): what this machine's cores give at most.
Give --threads up to the core count.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

import mjcyl.model
from mjcyl.env import EllipticCylinderEnv
from mjcyl.model import load_model
from mjcyl.vec_mujoco import MujocoVectorEnv

OUT = Path(__file__).resolve().parent.parent / "docs" / "mujoco-vec" / "table.md"
PHYSICS_STEPS = 100  # a control step of 10 ms at MuJoCo's 0.1 ms


def rate(step: Callable[[], int], seconds: float) -> float:
    """Env steps/s of calling step() (which returns the env steps it took) for `seconds`."""
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        count += step()
    return count / (time.perf_counter() - start)


def single_stepper() -> Callable[[], int]:
    env, rng = EllipticCylinderEnv(task="h2v", backend="mujoco"), np.random.default_rng(0)
    env.reset(seed=0)

    def step() -> int:
        _, _, terminated, truncated, _ = env.step(int(rng.integers(0, 3)))
        if terminated or truncated:
            env.reset()
        return 1

    return step


def vector_stepper(env: MujocoVectorEnv) -> Callable[[], int]:
    rng = np.random.default_rng(0)
    env.reset(seed=0)

    def step() -> int:
        env.step(rng.integers(0, 3, env.num_envs))
        return env.num_envs

    return step


def mj_step_share(envs: int, seconds: float) -> float:
    """The share of the one-thread vector env's time spent inside mujoco.mj_step."""
    inside = [0.0]
    original = mujoco.mj_step

    def timed(*args, **kwargs) -> None:
        start = time.perf_counter()
        original(*args, **kwargs)
        inside[0] += time.perf_counter() - start

    env = MujocoVectorEnv(envs, "h2v", threads=1)
    step = vector_stepper(env)
    mjcyl.model.mujoco.mj_step = timed  # Physics.step calls it through the module
    try:
        start = time.perf_counter()
        rate(step, seconds)
        return inside[0] / (time.perf_counter() - start)
    finally:
        mjcyl.model.mujoco.mj_step = original


def physics_steppers(envs: int, threads: int) -> dict[str, Callable[[], int]]:
    """The bare physics of `envs` cylinders rolling from a push: a loop, threads, mujoco.rollout."""
    model = load_model()
    datas = [mujoco.MjData(model) for _ in range(envs)]
    for d in datas:
        d.qvel[model.joint("roll").dofadr[0]] = 3.0  # rolling, as in an episode, not at rest
        mujoco.mj_forward(model, d)

    def loop(index=range(envs)) -> int:
        for i in index:
            mujoco.mj_step(model, datas[i], nstep=PHYSICS_STEPS)
        return len(index)

    chunks = np.array_split(np.arange(envs), threads)
    pool = ThreadPoolExecutor(threads)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros((envs, mujoco.mj_stateSize(model, spec)))
    for i, d in enumerate(datas):
        mujoco.mj_getState(model, d, state[i], spec)
    control = np.zeros((envs, PHYSICS_STEPS, model.nu))
    pool_data = [mujoco.MjData(model) for _ in range(threads)]

    def with_rollout() -> int:
        out = rollout.rollout([model] * envs, pool_data, state, control, persistent_pool=threads > 1)
        state[:] = out[0][:, -1]
        return envs

    return {
        "loop": loop,
        "threads": lambda: sum(f.result() for f in [pool.submit(loop, c) for c in chunks]),
        "rollout": with_rollout,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", type=int, nargs="+", default=[1, 2, 8, 64])
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=1.0)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    command = (
        f"python scripts/bench_mujoco_vec.py --envs {' '.join(map(str, args.envs))} "
        f"--threads {' '.join(map(str, args.threads))} --rounds {args.rounds} --seconds {args.seconds:g}"
    )
    lines = [
        f"Measured by `{command}` on {os.cpu_count()} cores ({platform.machine()}), h2v, random discrete actions; "
        f"medians of {args.rounds} rounds, each the single env then the vector env for {args.seconds:g} s.",
        "",
        "| envs | threads | vector env, env steps/s | single env, env steps/s | speedup (median of the rounds) | "
        "in mj_step (1 thread) |",
        "|---|---|---|---|---|---|",
    ]
    print(lines[0], flush=True)
    single = single_stepper()
    for envs in args.envs:
        share = mj_step_share(envs, 2 * args.seconds)
        for threads in [t for t in args.threads if t <= envs]:
            vector = MujocoVectorEnv(envs, "h2v", threads=threads)
            step = vector_stepper(vector)
            rounds = [(rate(single, args.seconds), rate(step, args.seconds)) for _ in range(args.rounds)]
            vector.close()
            speedup = statistics.median(v / s for s, v in rounds)
            row = (
                f"| {envs} | {threads} | {statistics.median(v for _, v in rounds):,.0f} | "
                f"{statistics.median(s for s, _ in rounds):,.0f} | {speedup:.2f}× | {share:.0%} |"
            )
            print(row, flush=True)
            lines.append(row)
    envs, threads = max(args.envs), max(args.threads)
    steppers = physics_steppers(envs, threads)
    rounds = [{name: rate(step, args.seconds) for name, step in steppers.items()} for _ in range(args.rounds)]
    lines += [
        "",
        f"The bare physics of {envs} rolling cylinders, {PHYSICS_STEPS} physics steps a control step "
        f"({threads} threads; medians of {args.rounds} rounds):",
        "",
        "| stepped by | control steps/s | over the loop (median of the rounds) |",
        "|---|---|---|",
    ]
    for name, label in (("loop", "a loop"), ("threads", "threads over each MjData"), ("rollout", "mujoco.rollout")):
        ratio = statistics.median(r[name] / r["loop"] for r in rounds)
        lines.append(f"| {label} | {statistics.median(r[name] for r in rounds):,.0f} | {ratio:.2f}× |")
        print(lines[-1], flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
