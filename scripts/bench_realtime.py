"""The wall-clock loop at 100 Hz for 20 s against the simulated device (mjcyl.realtime), for a few
controllers and both backends: the ticks' lateness, the samples' age, the controller's time and the
deadlines missed (p50 / p99 / max), and the episode on the device beside the same one in simulation.

    python scripts/bench_realtime.py > docs/realtime/table.md
"""

from __future__ import annotations

import argparse
import os
import sys

from mjcyl.evaluate import designed, evaluate
from mjcyl.realtime import SimDevice, run_loop
from mjcyl.timing import CONTROL_DT

RUNS = (("su", "v2h", "analytic"), ("td3", "h2v", "mujoco"), ("dqn", "h2h", "mujoco"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.48, help="s (default 20.48)")
    args = parser.parse_args()
    steps = round(args.duration / CONTROL_DT)
    rows = []
    for controller, task, backend in RUNS:
        env, played = designed(controller, progress=False, task=task, backend=backend)
        device = SimDevice({"task": task, "backend": backend, "action_type": env.action_type}, steps=steps)
        loop = run_loop(device, played, env.theta_ref, env.theta0, args.duration)
        simulated, _ = evaluate(controller, progress=False, task=task, backend=backend, episode_steps=steps)
        assert loop.truth is not None
        rows.append((controller, task, backend, loop, loop.truth.metrics(), simulated))
        print(f"{controller} {task} {backend}: done", file=sys.stderr)
    print(f"`python scripts/bench_realtime.py` ({args.duration:g} s at 100 Hz a run, {os.cpu_count()} CPUs; ms):")
    print()
    print(
        "| controller | task | backend | tick lateness p50 / p99 / max | sample age p50 / p99 / max | "
        "controller p50 / p99 / max | missed | ISE, device | ISE, simulation | settling, device / simulation [s] |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for controller, task, backend, loop, truth, simulated in rows:
        timing = loop.timing()

        def spread(name: str, timing: dict = timing) -> str:
            values = timing[name]
            return " / ".join(f"{values[q]:.2f}" for q in ("p50", "p99", "max"))

        def settle(value) -> str:
            return "never" if value is None else f"{value:.2f}"

        print(
            f"| {controller.upper()} | {task} | {backend} | {spread('jitter_ms')} | {spread('sample_age_ms')} | "
            f"{spread('act_ms')} | {timing['misses']} of {timing['ticks']} | {truth['ise']:.4f} | "
            f"{simulated['ise']:.4f} | {settle(truth['settling_time'])} / {settle(simulated['settling_time'])} |"
        )


if __name__ == "__main__":
    main()
