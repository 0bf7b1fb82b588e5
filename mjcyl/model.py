"""The MJCF model: where it lives, loading it with m, a, b, τ_max, and named physics accessors."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

_HERE = Path(__file__).resolve().parent
# In a wheel the file ships inside the package (pyproject force-include); in a checkout or an
# editable install it is the repository's models/ellipse.xml beside this package.
_CANDIDATES = (_HERE / "models" / "ellipse.xml", _HERE.parent / "models" / "ellipse.xml")

CONTACT_GEOMS = ("floor", "collision")


def model_path() -> Path:
    """Path of ellipse.xml, packaged (wheel) or in the source tree (checkout, editable install)."""
    for path in _CANDIDATES:
        if path.is_file():
            return path
    raise FileNotFoundError(
        "ellipse.xml not found; looked in "
        + ", ".join(str(p) for p in _CANDIDATES)
        + ". Reinstall mjcyl (pip install .) so the model ships with the package."
    )


@dataclass(frozen=True)
class ContactOptions:
    """MuJoCo settings that decide how well the contact model rolls; None keeps the XML value.

    solref and solimp are applied to both contact geoms (MuJoCo mixes the two geoms' values).
    """

    timestep: float | None = None
    integrator: str | None = None  # "Euler", "implicitfast", "implicit", "RK4"
    cone: str | None = None  # "pyramidal", "elliptic"
    impratio: float | None = None
    noslip_iterations: int | None = None
    solref: tuple[float, float] | None = None
    solimp: tuple[float, float, float, float, float] | None = None
    friction: float | None = None


def load_spec(
    mass: float = 0.020,
    a: float = 0.034,
    b: float = 0.026,
    tau_max: float = 1e-3,
    contact: ContactOptions | None = None,
) -> mujoco.MjSpec:
    """Read ellipse.xml and set the cylinder's mass, semi-axes and torque limit (SI units)."""
    check_parameters(mass=mass, a=a, b=b, tau_max=tau_max)
    spec = mujoco.MjSpec.from_file(str(model_path()))
    body = spec.body("cylinder")
    collision = spec.geom("collision")
    length = 2.0 * collision.size[1]
    body.mass = mass
    body.inertia = [
        mass * (b * b / 4 + length * length / 12),
        mass * (a * a + b * b) / 4,  # about the cylinder axis: I = m (a² + b²) / 4
        mass * (a * a / 4 + length * length / 12),
    ]
    collision.size = [a, length / 2, b]
    spec.mesh("shell").scale = [a, b, length / 2]
    stripe = spec.geom("stripe")
    stripe.size = [0.47 * a, stripe.size[1], 0.07 * b]
    stripe.pos = [0.47 * a, stripe.pos[1], 0.0]
    spec.actuator("torque").ctrlrange = [-tau_max, tau_max]
    _apply_contact(spec, contact or ContactOptions())
    return spec


def load_model(
    mass: float = 0.020,
    a: float = 0.034,
    b: float = 0.026,
    tau_max: float = 1e-3,
    contact: ContactOptions | None = None,
) -> mujoco.MjModel:
    """Compile ellipse.xml for the given cylinder; see load_spec."""
    return load_spec(mass, a, b, tau_max, contact).compile()


def _apply_contact(spec: mujoco.MjSpec, opts: ContactOptions) -> None:
    o = spec.option
    if opts.timestep is not None:
        o.timestep = opts.timestep
    if opts.integrator is not None:
        o.integrator = _enum(mujoco.mjtIntegrator, "mjINT_", opts.integrator)
    if opts.cone is not None:
        o.cone = _enum(mujoco.mjtCone, "mjCONE_", opts.cone)
    if opts.impratio is not None:
        o.impratio = opts.impratio
    if opts.noslip_iterations is not None:
        o.noslip_iterations = opts.noslip_iterations
    for name in CONTACT_GEOMS:
        geom = spec.geom(name)
        if opts.solref is not None:
            geom.solref = list(opts.solref)
        if opts.solimp is not None:
            geom.solimp = list(opts.solimp)
        if opts.friction is not None:
            geom.friction = [opts.friction, 0.0, 0.0]


def _enum(enum_type, prefix: str, name: str):
    try:
        return getattr(enum_type, prefix + name.upper())
    except AttributeError:
        valid = [n.removeprefix(prefix).lower() for n in enum_type.__members__]
        raise ValueError(f"unknown {prefix.strip('_')} {name!r}; valid: {valid}") from None


def check_parameters(**values: float) -> None:
    """Raise ValueError unless every value is finite and > 0, and a >= b when both are given."""
    for name, value in values.items():
        if not isinstance(value, int | float | np.floating) or not math.isfinite(value) or value <= 0:
            raise ValueError(f"{name} must be a finite number > 0 (SI units), got {value!r}")
    if "a" in values and "b" in values and values["a"] < values["b"]:
        raise ValueError(f"a (semi-major axis) must be >= b, got a={values['a']} < b={values['b']}")


class Physics:
    """MjModel + MjData with one-line accessors by XML name (dm_control style)."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self._x = model.joint("slide_x").qposadr[0]
        self._z = model.joint("slide_z").qposadr[0]
        self._roll = model.joint("roll").qposadr[0]
        self._vx = model.joint("slide_x").dofadr[0]
        self._vz = model.joint("slide_z").dofadr[0]
        self._omega = model.joint("roll").dofadr[0]
        self._act = model.actuator("torque").id

    @property
    def tau_max(self) -> float:
        """The torque limit, read from the actuator's ctrlrange (it lives only there)."""
        lo, hi = self.model.actuator_ctrlrange[self._act]
        return float(min(-lo, hi))

    @property
    def theta(self) -> float:
        return float(self.data.qpos[self._roll])

    @property
    def omega(self) -> float:
        return float(self.data.qvel[self._omega])

    @property
    def center(self) -> tuple[float, float]:
        """(x, z) of the cylinder's center [m]."""
        return float(self.data.qpos[self._x]), float(self.data.qpos[self._z])

    @property
    def time(self) -> float:
        return float(self.data.time)

    def penetration(self) -> float:
        """Deepest contact penetration [m] (0 without contact)."""
        d = self.data
        return max([0.0] + [-d.contact[i].dist for i in range(d.ncon)])

    def bad_qacc(self) -> bool:
        """MuJoCo met a non-finite acceleration (it then resets mjData itself)."""
        return self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0

    def set_state(self, theta: float, omega: float, x: float, z: float, vx: float, vz: float) -> None:
        mujoco.mj_resetData(self.model, self.data)
        d = self.data
        d.qpos[[self._x, self._z, self._roll]] = x, z, theta
        d.qvel[[self._vx, self._vz, self._omega]] = vx, vz, omega
        mujoco.mj_forward(self.model, d)

    def step(self, tau: float, duration: float) -> None:
        """Hold the actuator at τ for `duration` seconds of physics steps."""
        self.data.ctrl[self._act] = tau
        mujoco.mj_step(self.model, self.data, nstep=max(1, round(duration / self.model.opt.timestep)))
