"""N MuJoCo cylinders stepped on threads: a Gymnasium vector env, and SB3's VecEnv over it.

Each env is a `mjcyl.backends.MujocoBackend` with its own model and data, exactly what
`EllipticCylinderEnv(backend="mujoco")` steps, so its trajectory is that env's bit for bit. A control
step hands the envs to `threads` threads in equal chunks; each holds its envs' commands through their
100 physics steps in `mj_step`, which runs with the GIL released, so the threads step in parallel and
only the few µs of Python around each call take turns. Everything else (actions, rewards, the
sensor, per-env plant draws, exploring starts, SAME_STEP autoreset, info key for key) is
`mjcyl.vec_env.AnalyticVectorEnv`'s, on the arrays read back from the envs after each step.

Why not `mujoco.rollout`: it steps a thread pool's own MjData from a state vector and gives back
states only, so it would drop each env's solver warm start (its trajectories then differ from the
env's in the last digits, and more after a contact event) and the constraint forces that the
contact labels read (qfrc_constraint). Threads over each env's own MjData keep both at the same
speed: the physics is the same 100 `mj_step` calls either way (scripts/bench_mujoco_vec.py).
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from mjcyl.backends import MujocoBackend
from mjcyl.timing import CONTROL_DT
from mjcyl.vec_env import AnalyticVectorEnv


class MujocoArrays(AnalyticVectorEnv):
    """What a vector env of the MuJoCo model holds after each step, as arrays the info reads: its
    subclasses step the model (on threads here; on MJX in mjcyl.vec_mjx) and fill them."""

    contact_keys = (*AnalyticVectorEnv.contact_keys, "penetration", "slip")

    def _allocate(self) -> None:
        n = self.num_envs
        self.z, self.normal, self.friction, self.applied = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
        self.penetration, self.slip = np.zeros(n), np.zeros(n)
        self.labels = np.full(n, "rolling", dtype=object)
        self._bad = np.zeros(n, dtype=bool)  # diverged, as MujocoBackend.diverged says

    def _nonfinite(self) -> np.ndarray:
        # MuJoCo resets its data to rest on a state it cannot step (Physics.bad_state): diverged, as the env says
        return self._bad.copy()

    def _substep_contact(self, contact: np.ndarray, start: tuple, command: tuple) -> np.ndarray:
        return contact  # each env's step labelled as the MuJoCo backend labels it (MujocoBackend.contact)

    def _held(self, command: tuple) -> np.ndarray:
        """Each env's actuator command, a row each."""
        return np.stack(np.broadcast_arrays(*command), axis=1).astype(float).reshape(self.num_envs, -1)

    def _state_info(self, tau: np.ndarray) -> dict[str, np.ndarray]:
        return {
            "theta": self.theta.copy(),
            "omega": self.omega.copy(),
            "tau": tau,
            "x": self.x.copy(),
            "z": self.z.copy(),
            "time": self.time.copy(),
            "diverged": np.zeros(self.num_envs, dtype=bool),
            "tau_applied": self.applied.copy(),
            "normal_force": self.normal.copy(),
            "friction_force": self.friction.copy(),
            "contact": self.labels.copy(),
            "penetration": self.penetration.copy(),
            "slip": self.slip.copy(),
        }


class MujocoVectorEnv(MujocoArrays):
    """`num_envs` MuJoCo envs stepped on `threads` threads (default: one per core, at most one per env)
    behind `AnalyticVectorEnv`'s interface and arguments (see there); `info` has the MuJoCo env's
    keys, its diagnostics (penetration, slip) included."""

    backend_name = "mujoco"

    def __init__(self, num_envs: int, *args, threads: int | None = None, **kwargs) -> None:
        threads = threads if threads is not None else min(num_envs, os.cpu_count() or 1)
        if not (isinstance(threads, int) and threads >= 1):
            raise ValueError(f"threads must be an int >= 1, got {threads!r}")
        kwargs.setdefault("backend", "mujoco")
        super().__init__(num_envs, *args, **kwargs)
        self.backends = [MujocoBackend(plant, CONTROL_DT) for plant in self.plants]
        self.tau_max = np.array([b.tau_max for b in self.backends])  # read back from each actuator
        if not np.array_equal(self.tau_max, np.broadcast_to(self.plant.tau_max, (num_envs,))):
            raise RuntimeError("an actuator's torque limit is not its plant's")  # the actions scale by the plant's
        self.threads = min(threads, num_envs)
        self._chunks = np.array_split(np.arange(num_envs), self.threads)
        self._pool = ThreadPoolExecutor(self.threads, thread_name_prefix="mjcyl-mujoco") if self.threads > 1 else None
        self._allocate()
        for backend in self.backends:
            backend.reset(self.theta0, 0.0)  # where the arrays say they are until the first reset
        self._read(self._all)

    def close(self, **kwargs: Any) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        super().close(**kwargs)

    # -- the physics ---------------------------------------------------------------------------
    def _advance(self, command: tuple) -> tuple:
        held = self._held(command)

        def chunk(index: np.ndarray) -> None:
            for i in index:
                self.backends[i].step(tuple(held[i]))
                self._read_one(i)

        if self._pool is None:
            chunk(self._all)
        else:
            for future in [self._pool.submit(chunk, index) for index in self._chunks]:
                future.result()  # raises what a thread raised
        return ()  # no start state: MuJoCo labels each step's contact itself (_substep_contact)

    def _start(self, index: np.ndarray) -> None:
        super()._start(index)  # plants drawn, start states chosen, the sensor filled
        for i in index:
            backend = self.backends[i]
            if backend.plant != self.plants[i]:
                backend.set_plant(self.plants[i])  # the model compiled for it (about 3 ms)
            backend.reset(float(self.theta[i]), float(self.omega[i]))
        self._read(index)

    def _read(self, index: np.ndarray) -> None:
        for i in index:
            self._read_one(i)

    def _read_one(self, i: int) -> None:
        """Env i's state and contact as its env's info has them, into the arrays (the physics read once:
        this Python runs under the GIL, between the threads' physics)."""
        backend = self.backends[i]
        physics = backend.physics
        theta, omega, (x, z) = physics.theta, physics.omega, physics.center
        normal, friction = physics.contact_force
        self.theta[i], self.omega[i], self.x[i], self.z[i], self.time[i] = theta, omega, x, z, physics.time
        self.normal[i], self.friction[i], self.applied[i] = normal, friction, backend.actuator_torque
        self._bad[i] = physics.bad_state() or not all(map(math.isfinite, (theta, omega, x, z)))  # backend.diverged()
        self.labels[i] = backend.contact(normal, friction)
        diagnostics = backend.diagnostics()
        self.penetration[i], self.slip[i] = diagnostics["penetration"], diagnostics["slip"]


def __getattr__(name: str):
    """`MujocoVecEnv`, made on first use: the SB3 adapter (mjcyl.vec_env.AnalyticVecEnv) over these envs."""
    if name != "MujocoVecEnv":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from mjcyl import vec_env

    adapter = type("MujocoVecEnv", (vec_env.AnalyticVecEnv,), {"vector_class": MujocoVectorEnv, "__module__": __name__})
    adapter.__doc__ = "`MujocoVectorEnv` as an SB3 VecEnv, for training (see mjcyl.vec_env.AnalyticVecEnv)."
    globals()[name] = adapter
    return adapter
