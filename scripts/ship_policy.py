"""Ship a trained policy: copy a run's best.zip to mjcyl/policies/<task>.zip (<task>-robust.zip for a
run of the robust config) and evaluate it on both backends against the DP optimum and the paper's DQN.

    python scripts/ship_policy.py runs/h2v-analytic-fast-s0

The copy drops what only training needs (Adam's moment estimates, the replay buffer's settings,
a separate copy of the target network's weights);
`mjcyl evaluate --controller dqn` loads it as it is. The evaluation table goes to stdout.
It reads the run's best.zip with DQN.load, which unpickles it: ship your own runs only.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from stable_baselines3 import DQN

from mjcyl.control.dqn import INFERENCE_ONLY
from mjcyl.evaluate import evaluate
from mjcyl.paper import PAPER_RL, beats_paper_rl

POLICIES = Path(__file__).resolve().parent.parent / "mjcyl" / "policies"


def ship(run: Path) -> Path:
    model = DQN.load(run / "best.zip", device="cpu", custom_objects=INFERENCE_ONLY)
    task = model.mjcyl["task"]
    policy = model.policy
    policy.optimizer = policy.optimizer_class(policy.parameters(), **policy.optimizer_kwargs)  # empty state
    policy.optimizer.param_groups[0]["lr"] = model.learning_rate
    for target, online in zip(policy.q_net_target.parameters(), policy.q_net.parameters(), strict=True):
        target.data = online.data  # one storage: torch.save writes the weights once, not twice
    POLICIES.mkdir(exist_ok=True)
    config = model.mjcyl["config"]
    path = POLICIES / (f"{task}.zip" if config == "fast" else f"{task}-{config}.zip")  # as shipped_policy names them
    model.save(path)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path, help="run folders of `mjcyl train`")
    args = parser.parse_args()
    rows = []
    for run in args.runs:
        path = ship(run)
        task = json.loads((run / "config.json").read_text())["task"]
        for backend in ("analytic", "mujoco"):
            dqn, _ = evaluate("dqn", policy=path, task=task, backend=backend, progress=False)
            dp, _ = evaluate("dp", task=task, backend=backend, progress=False)
            rows.append((task, backend, dqn, dp))
        print(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB) from {run}")
    head = f"{'task':<4} {'backend':<8} {'ISE':>7} {'ITSE':>7} {'settle s':>8} {'DP ISE':>7} {'ISE/DP':>6}"
    print(head + " paper (settle, ISE) beaten")
    for task, backend, dqn, dp in rows:
        paper = PAPER_RL[task]
        settle = "never" if dqn["settling_time"] is None else f"{dqn['settling_time']:.2f}"
        print(
            f"{task:<4} {backend:<8} {dqn['ise']:>7.4f} {dqn['itse']:>7.4f} {settle:>8} {dp['ise']:>7.4f} "
            f"{dqn['ise'] / dp['ise']:>6.3f} ({paper.settling_time}, {paper.ise}) {beats_paper_rl(task, dqn)}"
        )


if __name__ == "__main__":
    main()
