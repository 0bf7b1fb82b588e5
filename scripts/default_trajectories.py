"""The default trajectories, as digests to compare across checkouts: a refactor must leave them bit for bit.

    python scripts/default_trajectories.py > before.txt   # in one checkout
    python scripts/default_trajectories.py > after.txt    # in the other
    diff before.txt after.txt                             # nothing: the same trajectories

Every task on both backends, at the defaults: SU and the DP (three actions), the shipped DQN, SU on the
continuous torque and the shipped smooth policy. Per episode: the SHA-256 of its θ, ω, τ, x and z
arrays (float64 bytes) and its ISE. Give the two checkouts their own $MJCYL_CACHE, so the DP is solved
by each, not read from the other's table.
"""

from __future__ import annotations

import hashlib

import numpy as np

from mjcyl.control import make_controller
from mjcyl.control.shipped import shipped_continuous
from mjcyl.env import EllipticCylinderEnv
from mjcyl.rollout import rollout
from mjcyl.tasks import TASKS


def main() -> None:
    for task in TASKS:
        runs = [("su", "discrete"), ("dp", "discrete"), ("dqn", "discrete"), ("su", "continuous")]
        smooth = shipped_continuous(task)
        runs += [(smooth, "continuous")] if smooth else []
        for backend in ("analytic", "mujoco"):
            for name, action_type in runs:
                env = EllipticCylinderEnv(task=task, backend=backend, action_type=action_type)
                traj = rollout(env, make_controller(name, env, progress=False))
                digest = hashlib.sha256()
                for field in ("theta", "omega", "tau", "x", "z"):
                    digest.update(np.ascontiguousarray(getattr(traj, field), dtype=np.float64).tobytes())
                ise = traj.metrics()["ise"]
                print(f"{task} {backend} {name} {action_type}: {digest.hexdigest()[:16]} ISE {ise!r}", flush=True)


if __name__ == "__main__":
    main()
