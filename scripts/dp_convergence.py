"""DP convergence: the closed-loop ISE of the DP controller on a grid and on the grid doubled per axis.

    python scripts/dp_convergence.py [--tasks h2v h2h] [--backend analytic] [--base 801 401] [--levels 3]

Prints, per task, the solve time, the grid's own estimate V(θ0, 0), and the ISE of an episode run
on the backend, for the base grid and the doubled one, and the relative change (target < 1 %).
"""

from __future__ import annotations

import argparse

from mjcyl.control import dp
from mjcyl.env import EllipticCylinderEnv
from mjcyl.rollout import rollout
from mjcyl.tasks import TASKS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=sorted(TASKS), choices=sorted(TASKS))
    parser.add_argument("--backend", default="analytic", choices=["analytic", "mujoco"])
    parser.add_argument("--base", nargs=2, type=int, default=list(dp.GRID), metavar=("N_THETA", "N_OMEGA"))
    parser.add_argument("--levels", type=int, default=3, help="torque levels (more than 3 play continuous torques)")
    args = parser.parse_args()
    continuous = args.levels != 3
    base = tuple(args.base)
    doubled = (2 * base[0] - 1, 2 * base[1] - 1)  # every other node of the doubled grid is a base node
    print(f"{'task':5} {'grid':>10} {'solve [s]':>9} {'V(theta0)':>10} {'ISE':>8} {'settle [s]':>10}  change")
    for task in args.tasks:
        env = EllipticCylinderEnv(
            task=task, backend=args.backend, action_type="continuous" if continuous else "discrete"
        )
        ises = []
        for shape in (base, doubled):
            grid = dp.default_grid(env.plant, env.theta0, env.theta_ref, shape)
            solution = dp.solve(env.plant, env.theta_ref, grid, progress=False, levels=args.levels)
            metrics = rollout(env, dp.DPController(solution, env.plant, continuous=continuous)).metrics()
            ises.append(metrics["ise"])
            change = f"{100 * abs(ises[1] - ises[0]) / ises[0]:.2f} %" if len(ises) == 2 else ""
            settle = metrics["settling_time"]
            print(
                f"{task:5} {shape[0]:>5}x{shape[1]:<4} {solution.seconds:9.1f} "
                f"{solution.value(env.theta0, 0.0):10.4f} {metrics['ise']:8.4f} "
                f"{'never' if settle is None else f'{settle:.2f}':>10}  {change}",
                flush=True,
            )


if __name__ == "__main__":
    main()
