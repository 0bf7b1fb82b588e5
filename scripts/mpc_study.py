"""The MPC (mjcyl.control.mpc) or TVLQR (mjcyl.control.tvlqr) on the swing-up tasks, beside the DP
oracle: ISE, settling, hold, torque variation and the time per step, on time and 2 steps late.

    python scripts/mpc_study.py > docs/mpc/table.md                         # the MPC
    python scripts/mpc_study.py --controller tvlqr > docs/mpc/tvlqr.md      # [--tasks ...] [--backends ...]

One whole episode (2048 steps) per row; the DP is the project's oracle (three torque levels, the
default grid) for the same cylinder, on time. An MPC episode takes minutes (IPOPT solves one
nonlinear program per step); TVLQR's one program is solved when it is built.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from mjcyl.control import DPController, make_controller
from mjcyl.control.dp import cached_solve
from mjcyl.env import EllipticCylinderEnv
from mjcyl.rollout import rollout
from mjcyl.wrappers import Latency


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--controller", default="mpc", choices=["mpc", "tvlqr"])
    parser.add_argument("--tasks", nargs="+", default=["h2v", "h2h"])
    parser.add_argument("--backends", nargs="+", default=["analytic", "mujoco"])
    parser.add_argument("--latencies", nargs="+", type=int, default=[0, 2])
    args = parser.parse_args(argv)
    command = " ".join(["python", "scripts/mpc_study.py", *(argv if argv is not None else sys.argv[1:])])
    print(f"`{command}` (the nominal cylinder, m 20 g, a 34 mm, b 26 mm):\n")
    per_step = "solve" if args.controller == "mpc" else "time"
    columns = f"ISE | × DP | settling [s] | band [mrad] | variation [τ_max] | {per_step} per step [ms]: median, max"
    print(f"| task | backend | sensor | {columns} |")
    print("|---|---|---|---|---|---|---|---|---|")
    for task in args.tasks:
        for backend in args.backends:
            dp_env = EllipticCylinderEnv(task=task, backend=backend)
            solution = cached_solve(dp_env.plant, dp_env.theta0, dp_env.theta_ref, progress=False)
            dp = rollout(dp_env, DPController(solution)).metrics()["ise"]
            env = EllipticCylinderEnv(task=task, backend=backend, action_type="continuous")
            controller = make_controller(args.controller, env)
            for latency in args.latencies:
                traj = rollout(Latency(env, latency) if latency else env, controller)
                m = traj.metrics()
                settle = "never" if m["settling_time"] is None else f"{m['settling_time']:.2f}"
                ms = 1e3 * traj.act_seconds
                sensor = "on time" if not latency else f"{latency} steps late"
                cells = [task, backend, sensor, f"{m['ise']:.4f}", f"{m['ise'] / dp:.3f}", settle]
                cells += [f"{1e3 * m['error_band']:.2f}", f"{m['torque_variation']:.1f}"]
                cells += [f"{np.median(ms):.2g}, {ms.max():.2g}" + (f" (failed: {traj.failed})" if traj.failed else "")]
                print("| " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
