"""The smooth policies' goals (issue 17), measured on both backends for policy files or run folders:

    python scripts/smooth_goals.py mjcyl/policies/v2h-td3.zip runs/h2v-analytic-sac-s0 ...

Per policy and backend: ISE against the DP with 21 torque levels (goal ≤ 1.05 ×), the error band in
the hold (≤ 2 mrad), settling time against the paper's RL, torque variation against the shipped
DQN's (≤ 1/10), and whether it still holds with one control step of sensor latency (settled by 3 s,
to the end: the lab set's success in mjcyl.lab). A run
folder stands for its best.zip. The DP tables are solved once per task and cached.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mjcyl.control import make_controller
from mjcyl.control.policy_file import read_spec
from mjcyl.env import EllipticCylinderEnv
from mjcyl.evaluate import evaluate
from mjcyl.lab import SUCCESS_BY
from mjcyl.paper import PAPER_RL
from mjcyl.rollout import rollout
from mjcyl.training.config import SMOOTH_HOLD
from mjcyl.wrappers import Latency

ISE_GOAL, VARIATION_GOAL = 1.05, 0.1  # × the 21-level DP's ISE; × the shipped DQN's torque variation


def goals(path: Path, backend: str) -> dict:
    """The goal figures of the policy at `path` on `backend`."""
    spec = read_spec(path)
    task = spec.meta["task"]
    env = EllipticCylinderEnv(task=task, backend=backend, action_type="continuous")
    controller = make_controller(spec.algo, env, policy=path)
    m = rollout(env, controller).metrics()
    late = rollout(Latency(env, 1), controller).metrics()
    dp21 = evaluate("dp", task=task, backend=backend, levels=21, progress=False)[0]
    dqn = evaluate("dqn", task=task, backend=backend, progress=False)[0]
    settle, paper = m["settling_time"], PAPER_RL[task].settling_time
    return {
        "task": task,
        "algo": spec.algo,
        "backend": backend,
        "ise": m["ise"],
        "ise_dp21": m["ise"] / dp21["ise"],
        "error_band": m["error_band"],
        "settling_time": settle,
        "torque_variation": m["torque_variation"],
        "dqn_variation": dqn["torque_variation"],
        "latency_settling": late["settling_time"],
        "met": {
            "ise": m["ise"] <= ISE_GOAL * dp21["ise"],
            "band": m["error_band"] <= SMOOTH_HOLD,
            "settling": settle is not None and settle <= paper,
            "variation": m["torque_variation"] <= VARIATION_GOAL * dqn["torque_variation"],
            "latency": late["settling_time"] is not None and late["settling_time"] <= SUCCESS_BY,
        },
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("policies", nargs="+", type=Path, help="policy .zip files or `mjcyl train` run folders")
    args = parser.parse_args()
    print(
        "| task | algo | backend | ISE | × DP-21 | band [mrad] | settling [s] | variation (DQN's) "
        "| latency 1: settling | goals met |"
    )
    print("|" + "---|" * 10)
    for path in args.policies:
        path = path / "best.zip" if path.is_dir() else path
        for backend in ("analytic", "mujoco"):
            g = goals(path, backend)
            settle = "never" if g["settling_time"] is None else f"{g['settling_time']:.2f}"
            late = "never" if g["latency_settling"] is None else f"{g['latency_settling']:.2f}"
            met = [name for name, ok in g["met"].items() if ok]
            print(
                f"| {g['task']} | {g['algo']} | {backend} | {g['ise']:.4f} | {g['ise_dp21']:.3f} "
                f"| {1e3 * g['error_band']:.2f} | {settle} | {g['torque_variation']:.1f} ({g['dqn_variation']:.0f}) "
                f"| {late} | {'all' if len(met) == 5 else ', '.join(met) or 'none'} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
