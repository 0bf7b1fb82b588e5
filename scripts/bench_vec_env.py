"""Env steps per second of the analytic vector env (AnalyticVectorEnv), random actions.

    python scripts/bench_vec_env.py [--envs 1024] [--seconds 3]

Two cases, both action types: ideal envs (the default cylinder, a perfect sensor), and the lab
set's (mjcyl.lab.LAB: cylinders drawn from its ranges at each episode start, its sensor
noise and latency, 5 ms of actuator lag). Episodes end as the env's do (time limit, broken
contact) and restart in the same step. Run it on an otherwise idle machine; the README quotes it.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from mjcyl.lab import LAB
from mjcyl.vec_env import AnalyticVectorEnv


def steps_per_second(env: AnalyticVectorEnv, seconds: float) -> float:
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    continuous = env.action_type == "continuous"
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        n = env.num_envs
        actions = rng.uniform(-1e-3, 1e-3, (n, 1)) if continuous else rng.integers(0, 3, n)
        env.step(actions)
        steps += n
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", type=int, default=1024)
    parser.add_argument("--seconds", type=float, default=3.0)
    args = parser.parse_args()
    lab = {
        "ranges": {name: (low, high) for name, low, high in LAB.ranges},
        "sensor_noise": LAB.sensor_noise,
        "latency": LAB.latency,
        "actuator_lag": LAB.actuator_lag,
    }
    print(f"{'case':8} {'action type':12} {'M env steps/s':>14}  ({args.envs} envs, h2v)")
    for case, kwargs in (("ideal", {}), ("lab set", lab)):
        for action_type in ("discrete", "continuous"):
            env = AnalyticVectorEnv(args.envs, "h2v", action_type=action_type, **kwargs)
            rate = steps_per_second(env, args.seconds)
            print(f"{case:8} {action_type:12} {rate / 1e6:14.2f}", flush=True)


if __name__ == "__main__":
    main()
