"""`vector_env`: the env's Gymnasium vector entry point, for each backend.

`gym.make_vec("mjcyl/EllipticCylinder-v0", num_envs=N, vectorization_mode="vector_entry_point",
backend=B, ...)` builds N envs of backend B in one vector env: "analytic" (the default, as before
MuJoCo had one: one numpy state, mjcyl.vec_env), "mujoco" (threads over MuJoCo, mjcyl.vec_mujoco)
or "mjx" (MuJoCo batched on MJX, for a GPU: mjcyl.vec_mjx, optional).
"""

from __future__ import annotations

from analytic import Plant
from mjcyl.tasks import Task
from mjcyl.vec_env import AnalyticVectorEnv
from mjcyl.vec_mujoco import MujocoVectorEnv

VECTOR_BACKENDS = ("analytic", "mujoco", "mjx")


def vector_env(
    num_envs: int, task: str | Task = "h2v", plant: Plant | None = None, backend: str = "analytic", **kwargs
) -> AnalyticVectorEnv:
    """`num_envs` envs of `backend` in one vector env (see the module doc); the other arguments are
    AnalyticVectorEnv's, with `threads` for MuJoCo and `device` for MJX."""
    if backend == "analytic":
        return AnalyticVectorEnv(num_envs, task, plant, **kwargs)
    if backend == "mujoco":
        return MujocoVectorEnv(num_envs, task, plant, **kwargs)
    if backend == "mjx":
        from mjcyl.vec_mjx import MjxVectorEnv  # brings JAX, an optional install

        return MjxVectorEnv(num_envs, task, plant, **kwargs)
    raise ValueError(f"unknown backend {backend!r}; valid: {list(VECTOR_BACKENDS)}")
