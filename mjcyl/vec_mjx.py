"""N MuJoCo cylinders batched on MJX (MuJoCo in JAX): the vector env interface on a GPU, or slowly on
the CPU. Optional: `pip install "mjcyl[gpu]"` (mujoco-mjx and JAX's CPU build; for an NVIDIA GPU add
JAX's CUDA build, `pip install "jax[cuda12]"`).

The same MJCF model as the MuJoCo backend (mjcyl.model.load_model), put on the device once; a
control step is 100 `mjx.step`s of all envs in one compiled call (`jax.vmap` over the envs,
`jax.lax.fori_loop` over the physics steps), then one copy of the state back to numpy, where the
rest is `AnalyticVectorEnv`'s (actions, rewards, the sensor, exploring starts, autoreset) and the
contact labels are MuJoCo's rules (mjcyl.backends.mujoco_contacts) over the arrays. JAX runs in
float64 (`jax_enable_x64`, set on first use), so that it follows the C engine closely: MJX solves
the contact with its own solver, so its trajectories are near the C engine's, not equal to them
(docs/environment.md has the measured difference, tests/test_vec_mjx.py bounds it).

What MJX took of this model, measured (mujoco-mjx 4.2, its JAX implementation): the ellipsoid on
the plane, condim 6 (rolling friction), `filterexact` (actuator lag), the field's site actuators,
joint damping and the 0.1 ms timestep. MuJoCo Warp takes them too but steps in float32, 1e-4 rad
and more from the C engine in an episode (docs/environment.md). What this env does not do: one
cylinder for all its envs (MJX batches one model: no `ranges`; MujocoVectorEnv draws per env), and
no slew-limited torque (`tau_rate_max`).
"""

from __future__ import annotations

import contextlib
import io
from typing import Any

import numpy as np

from mjcyl.backends import mujoco_contacts
from mjcyl.model import Physics, load_model
from mjcyl.timing import CONTROL_DT
from mjcyl.vec_mujoco import MujocoArrays

INSTALL = 'the MJX backend needs mujoco-mjx and JAX: pip install "mjcyl[gpu]"'


def _jax():
    """jax, jax.numpy and mujoco.mjx, in float64; a clear line where they are not installed."""
    try:
        import jax
        import jax.numpy as jnp

        with contextlib.redirect_stdout(io.StringIO()):  # mjx prints that warp is missing: it is optional
            import mujoco.mjx as mjx
    except ImportError as error:
        raise ImportError(f"{INSTALL} ({error})") from None
    jax.config.update("jax_enable_x64", True)
    return jax, jnp, mjx


class MjxVectorEnv(MujocoArrays):
    """`num_envs` MuJoCo envs on MJX, on `device` (a jax.Device; default JAX's first), behind
    `AnalyticVectorEnv`'s interface and arguments (no `ranges`); `info` has the MuJoCo env's keys."""

    backend_name = "mjx"
    physics: Physics
    data: Any  # the envs' mjx.Data, batched, on the device
    _jnp: Any
    _control_step: Any
    _start_some: Any
    _read_all: Any
    _integral0: np.ndarray  # ∫h dθ at each env's start, after its last step
    _integral: np.ndarray
    _slid: np.ndarray  # how far each env's contact slid and rolled in its last step
    _rolled: np.ndarray

    def __init__(self, num_envs: int, *args, device: Any = None, **kwargs) -> None:
        jax, jnp, mjx = _jax()
        kwargs.setdefault("backend", "mjx")
        super().__init__(num_envs, *args, **kwargs)
        if self.ranges:
            raise ValueError("MjxVectorEnv batches one model: no ranges (MujocoVectorEnv draws a cylinder per env)")
        plant = self.base_plant
        if plant.tau_rate_max:
            raise ValueError("MjxVectorEnv has no slew-limited torque (tau_rate_max): use MujocoVectorEnv")
        model = load_model(plant)
        self.physics = Physics(model)  # the C model's accessors: indices by name and the torque limit
        if self.physics.tau_max != plant.tau_max:
            raise RuntimeError("the actuator's torque limit is not its plant's")
        steps = round(CONTROL_DT / model.opt.timestep)
        mx = mjx.put_model(model, device=device)
        blank = mjx.make_data(mx)
        p = self.physics

        def control_step(data, ctrl):
            data = data.replace(ctrl=ctrl)
            return jax.lax.fori_loop(0, steps, lambda _, d: mjx.step(mx, d), data)

        def start(data, mask, qpos, qvel):
            fresh = jax.vmap(lambda q, v: mjx.forward(mx, blank.replace(qpos=q, qvel=v)))(qpos, qvel)
            keep = lambda new, old: jnp.where(mask.reshape((-1,) + (1,) * (old.ndim - 1)), new, old)  # noqa: E731
            return jax.tree_util.tree_map(keep, fresh, data)

        def read(data):
            return (
                data.qpos[:, jnp.array([p._roll, p._x, p._z])],
                data.qvel[:, p._omega],
                data.qfrc_constraint[:, jnp.array([p._vz, p._vx])],
                data.time,
                (data.act if model.na else data.ctrl[:, jnp.asarray(p._act)])[:, : 2 if p.field else 1],
                data._impl.contact.dist.min(axis=1),  # the deepest of the pair's contacts
            )

        self._control_step, self._start_some, self._read_all = (
            jax.jit(jax.vmap(control_step)),
            jax.jit(start),
            jax.jit(read),
        )
        self.data = jax.tree_util.tree_map(lambda leaf: jnp.broadcast_to(leaf, (num_envs, *leaf.shape)), blank)
        self._jnp, n = jnp, num_envs
        self._allocate()
        self._integral0, self._integral, self._slid, self._rolled = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)

    # -- the physics ---------------------------------------------------------------------------
    def _advance(self, command: tuple) -> tuple:
        ctrl = self.physics.controls(self._held(command))
        self.data = self._control_step(self.data, self._jnp.asarray(ctrl))
        self._read(stepped=True)
        return ()  # no start state: the contact is labelled from MJX's own (_read)

    def _start(self, index: np.ndarray) -> None:
        super()._start(index)  # start states chosen, the sensor filled
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[index] = True
        cylinder = self.base_plant.cylinder
        qpos, qvel = np.zeros((self.num_envs, self.physics.model.nq)), np.zeros((self.num_envs, self.physics.model.nv))
        p, theta, omega = self.physics, self.theta, self.omega
        vx, vz = cylinder.center_velocity(theta, omega)  # rolling without slip, as MujocoBackend.reset
        qpos[:, p._roll], qpos[:, p._z] = theta, cylinder.center_height(theta)
        qvel[:, p._omega], qvel[:, p._vx], qvel[:, p._vz] = omega, vx, vz
        jnp = self._jnp
        self.data = self._start_some(self.data, jnp.asarray(mask), jnp.asarray(qpos), jnp.asarray(qvel))
        self._read(stepped=False, index=index)

    def _read(self, stepped: bool, index: np.ndarray | None = None) -> None:
        """The state back from the device, and what the MuJoCo backend derives from it (its slip since
        the start, how far the contact slid and rolled this step, its labels)."""
        pose, omega, forces, time, actuator, dist = (np.asarray(v) for v in self._read_all(self.data))
        plant = self.base_plant
        self.theta, self.x, self.z = pose[:, 0].copy(), pose[:, 1].copy(), pose[:, 2].copy()
        self.omega, self.time = omega.copy(), time.copy()
        self.normal, self.friction = forces[:, 0].copy(), forces[:, 1].copy()
        self.applied = np.asarray(plant.applied_torque(self.theta, tuple(actuator.T)), dtype=float)
        self.penetration = np.maximum(0.0, -dist)
        integral = np.asarray(plant.cylinder.height_integral(self.theta), dtype=float)
        if stepped:
            slipped = self.x - (integral - self._integral0)
            self._slid, self.slip = np.abs(slipped - self.slip), slipped
            self._rolled = np.abs(integral - self._integral) if plant.rolling_resistance else np.zeros(self.num_envs)
        else:  # envs started again: no slip yet
            self._integral0[index], self.slip[index], self._slid[index], self._rolled[index] = integral[index], 0, 0, 0
        self._integral = integral
        gap = self.z - np.asarray(plant.cylinder.center_height(self.theta))
        self.labels = mujoco_contacts(plant, gap, self._slid, self._rolled, self.normal, self.friction)
        self._bad = ~(np.isfinite(self.theta) & np.isfinite(self.omega) & np.isfinite(self.x) & np.isfinite(self.z))
