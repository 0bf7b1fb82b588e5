"""What a reward and a discount ask for: the greedy optimum of a *discounted* reward, by value
iteration on the DP's grid, scored with the paper's metrics. Behind docs/training.md's tables.

    python scripts/reward_dp.py --task h2v --reward normalized --gamma 0.99
    python scripts/reward_dp.py --task h2v --reward ise --gamma 0.95 0.97 0.98
    python scripts/reward_dp.py --task h2v --reward normalized --floor -10 -5

The reward is the env's (mjcyl.rewards), of the state each action lands in, raised to --floor;
V ← max_a (r_a + γ P_a V) over the same bilinear transitions as mjcyl.control.dp. The greedy policy
of the result then plays one episode of the analytic env.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
import scipy.sparse

from mjcyl import rewards
from mjcyl.control.dp import ACTIONS, DPController, DPSolution, default_grid, transition_matrices
from mjcyl.env import EllipticCylinderEnv
from mjcyl.rollout import rollout
from mjcyl.tasks import TASKS


def discounted_optimum(env: EllipticCylinderEnv, reward: str, gamma: float, floor: float, shape, sweeps: int):
    grid = default_grid(env.cylinder, env.tau_max, env.theta0, env.theta_ref, shape)
    stacked = scipy.sparse.vstack(transition_matrices(env.cylinder, env.tau_max, grid), format="csr")
    theta, omega = (a.ravel() for a in np.meshgrid(grid.theta, grid.omega, indexing="ij"))
    r = []
    for level in ACTIONS:
        tau = level * env.tau_max
        t1, w1, _ = env.cylinder.advance(theta, omega, 0.0, tau)
        r.append(np.maximum(rewards.REWARDS[reward](t1, w1, tau, env.theta_ref, env.theta0)[0], floor))
    r = np.stack(r)
    value = np.zeros(theta.size)
    for _ in range(sweeps):
        q = r + gamma * (stacked @ value).reshape(len(ACTIONS), -1)
        value = q.max(axis=0)
    # DPController plays argmin of a cost: hand it −Q
    return DPSolution(-q.reshape(len(ACTIONS), grid.n_theta, grid.n_omega), grid, env.theta_ref, sweeps, 0, 0.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", nargs="+", default=["h2v"], choices=sorted(TASKS))
    parser.add_argument("--reward", default="normalized", choices=sorted(rewards.REWARDS))
    parser.add_argument("--gamma", nargs="+", type=float, default=[0.99])
    parser.add_argument("--floor", nargs="+", type=float, default=[-math.inf])
    parser.add_argument("--grid", nargs=2, type=int, default=[401, 201], metavar=("N_THETA", "N_OMEGA"))
    parser.add_argument("--sweeps", type=int, default=4000, help="value-iteration sweeps (γ^sweeps must be tiny)")
    args = parser.parse_args()
    print(f"{'task':<4} {'reward':<10} {'gamma':>6} {'floor':>6} {'ISE':>8} {'settling s':>10}")
    for task in args.task:
        env = EllipticCylinderEnv(task=task, backend="analytic")
        for gamma in args.gamma:
            for floor in args.floor:
                solution = discounted_optimum(env, args.reward, gamma, floor, tuple(args.grid), args.sweeps)
                m = rollout(env, DPController(solution)).metrics()
                settle = "never" if m["settling_time"] is None else f"{m['settling_time']:.2f}"
                print(f"{task:<4} {args.reward:<10} {gamma:>6} {floor:>6} {m['ise']:>8.4f} {settle:>10}", flush=True)


if __name__ == "__main__":
    main()
