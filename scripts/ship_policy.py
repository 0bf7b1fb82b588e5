"""Ship a trained policy: copy a run's best.zip into mjcyl/policies/ and evaluate it on both backends
against the DP optimum and the paper's DQN.

    python scripts/ship_policy.py runs/h2v-analytic-fast-s0 [runs/v2v-analytic-sac-s2 ...]

Names, as mjcyl.control.shipped.shipped_policy reads them: <task>.zip for a DQN of the fast config,
<task>-robust.zip for the robust config, <task>-<algo>.zip for a continuous-torque policy (sac, td3,
ppo), bench.zip for the bench config's policy (any task: `--controller bench`). The copy drops what
only training needs (the optimizers' moment estimates, the replay buffer's settings, separate copies
of the target networks' weights); `mjcyl evaluate --controller <algo>` loads it as it is. The
evaluation table goes to stdout (the bench policy's on every task).
It reads the run's best.zip with stable-baselines3's load, which unpickles it: ship your own runs only.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from mjcyl.control.trained import INFERENCE_ONLY, algorithm_class
from mjcyl.evaluate import evaluate
from mjcyl.paper import PAPER_RL, beats_paper_rl

POLICIES = Path(__file__).resolve().parent.parent / "mjcyl" / "policies"
TARGETS = {"q_net_target": "q_net", "actor_target": "actor", "critic_target": "critic"}  # target: online


def ship(run: Path) -> tuple[Path, str]:
    algo = json.loads((run / "config.json").read_text())["config"].get("algo", "dqn")
    model = algorithm_class(algo).load(run / "best.zip", device="cpu", custom_objects=INFERENCE_ONLY)
    task, config = model.mjcyl["task"], model.mjcyl["config"]
    policy = model.policy
    for name in model._get_torch_save_params()[0]:  # "policy", "actor.optimizer", ...: the optimizers emptied
        owner, _, attr = name.rpartition(".")
        optimizer = getattr(model if not owner else getattr(model, owner), attr)
        if isinstance(optimizer, torch.optim.Optimizer):
            optimizer.state.clear()
    for target, online in TARGETS.items():  # one storage each: torch.save writes the weights once, not twice
        if hasattr(policy, target):
            for t, o in zip(getattr(policy, target).parameters(), getattr(policy, online).parameters(), strict=True):
                t.data = o.data
    POLICIES.mkdir(exist_ok=True)
    if config == "bench":  # one policy for every task (mjcyl.control.shipped.BENCH)
        name = "bench.zip"
    elif algo == "dqn":
        name = f"{task}.zip" if config == "fast" else f"{task}-{config}.zip"
    else:
        name = f"{task}-{algo}.zip"
    model.save(POLICIES / name)
    return POLICIES / name, "bench" if config == "bench" else algo


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path, help="run folders of `mjcyl train`")
    args = parser.parse_args()
    rows = []
    for run in args.runs:
        path, algo = ship(run)
        trained_on = json.loads((run / "config.json").read_text())["task"]
        for task in PAPER_RL if algo == "bench" else (trained_on,):  # the bench policy plays every task
            for backend in ("analytic", "mujoco"):
                played, _ = evaluate(algo, policy=path, task=task, backend=backend, progress=False)
                dp, _ = evaluate("dp", task=task, backend=backend, progress=False)
                rows.append((task, algo, backend, played, dp))
        print(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB) from {run}")
    head = f"{'task':<4} {'algo':<5} {'backend':<8} {'ISE':>7} {'ITSE':>7} {'settle s':>8} {'DP ISE':>7} {'ISE/DP':>6}"
    print(head + f" {'band mrad':>9} {'variation':>9} paper (settle, ISE) beaten")
    for task, algo, backend, played, dp in rows:
        paper = PAPER_RL[task]
        settle = "never" if played["settling_time"] is None else f"{played['settling_time']:.2f}"
        print(
            f"{task:<4} {algo:<5} {backend:<8} {played['ise']:>7.4f} {played['itse']:>7.4f} {settle:>8} "
            f"{dp['ise']:>7.4f} {played['ise'] / dp['ise']:>6.3f} {1e3 * played['error_band']:>9.2f} "
            f"{played['torque_variation']:>9.1f} ({paper.settling_time}, {paper.ise}) {beats_paper_rl(task, played)}"
        )


if __name__ == "__main__":
    main()
