"""SU and DP on every task and both backends: ISE, ITSE, settling time, torque variation, and SU as a
ratio to DP.

    python scripts/baselines.py [--mass 0.020] [--a 0.034] [--b 0.026] [--out baselines.md]

The DP tables are solved once per task (default grid, cached on disk, see mjcyl.control.dp) and
then played on both backends. SU runs both its continuous torque and its three-level output.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from mjcyl.control import Quantized, SwingUpLQR, dp
from mjcyl.env import EllipticCylinderEnv
from mjcyl.rollout import rollout
from mjcyl.tasks import TASKS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--mass", type=float, default=0.020)
    parser.add_argument("--a", type=float, default=0.034)
    parser.add_argument("--b", type=float, default=0.026)
    parser.add_argument("--out", type=Path, help="also write the table as markdown here")
    args = parser.parse_args()
    params = {"mass": args.mass, "a": args.a, "b": args.b}
    rows = [
        "| task | backend | controller | ISE [rad² s] | ITSE [rad² s²] | settling [s] | variation [τ_max] | ISE / DP |",
        "|" + "---|" * 8,
    ]
    solve_times = {}
    for task in sorted(TASKS):
        for backend in ("analytic", "mujoco"):
            env = EllipticCylinderEnv(task=task, backend=backend, **params)
            start = time.perf_counter()
            solution = dp.cached_solve(env.plant, env.theta0, env.theta_ref)
            solve_times.setdefault(task, (solution.seconds, time.perf_counter() - start))
            results = {"DP": rollout(env, dp.DPController(solution)).metrics()}
            su = SwingUpLQR(env.plant, env.theta_ref)
            results["SU (3 levels)"] = rollout(env, Quantized(su, env.tau_max)).metrics()
            cont = EllipticCylinderEnv(task=task, backend=backend, action_type="continuous", **params)
            results["SU (continuous)"] = rollout(cont, su).metrics()
            for name, m in results.items():
                settle = "never" if m["settling_time"] is None else f"{m['settling_time']:.2f}"
                ratio = m["ise"] / results["DP"]["ise"]
                rows.append(
                    f"| {task} | {backend} | {name} | {m['ise']:.3f} | {m['itse']:.3f} | {settle} "
                    f"| {m['torque_variation']:.0f} | {ratio:.2f} |"
                )
                print(rows[-1], flush=True)
    rows.append("")
    rows.append(
        "DP solve time per task (801 x 401 grid, 2048 sweeps; first solve, then loaded from the cache): "
        + ", ".join(f"{t} {s:.1f} s" for t, (s, _) in solve_times.items())
    )
    print(rows[-1])
    if args.out:
        args.out.write_text(f"m {args.mass} kg, a {args.a} m, b {args.b} m\n\n" + "\n".join(rows) + "\n")


if __name__ == "__main__":
    main()
