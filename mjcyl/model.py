"""The MJCF model: where it lives, loading it for a plant, and named physics accessors."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from analytic import Plant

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


ROLLING_IMPRATIO = 100.0  # the elliptic cone's impratio with rolling resistance (see load_spec)
FIELD_POLE = 0.01  # m: the magnet's poles sit this far either side of the center (only their torque matters)
FIELD_ACTUATORS = ("field_x_north", "field_z_north", "field_x_south", "field_z_south")


def load_spec(plant: Plant | None = None, contact: ContactOptions | None = None) -> mujoco.MjSpec:
    """Read ellipse.xml and set the plant into it (SI units): the cylinder's mass, inertia and
    semi-axes, the actuator, and the losses, each with MuJoCo's own mechanism:
    viscous → the roll joint's damping; rolling_resistance → the contact's rolling friction
    (condim 6); friction → the contact's sliding friction; actuator_lag → dyntype filterexact;
    tau_rate_max → dyntype integrator (the activation is the torque, limited to ±τ_max by its
    actrange, and the control its rate, limited to ±tau_rate_max: Physics.step ramps it);
    actuation "field" → the torque motor replaced by a magnet (see _field_actuators)."""
    plant = plant or Plant()
    mass, a, b = plant.mass, plant.a, plant.b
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
    motor = spec.actuator("torque")
    motor.ctrlrange = [-plant.tau_max, plant.tau_max]
    if plant.tau_rate_max:
        motor.dyntype = mujoco.mjtDyn.mjDYN_INTEGRATOR
        motor.actlimited, motor.actrange = True, [-plant.tau_max, plant.tau_max]
        motor.ctrlrange = [-plant.tau_rate_max, plant.tau_rate_max]
    if plant.viscous:
        spec.joint("roll").damping = [plant.viscous, 0.0, 0.0]  # linear; MuJoCo 4 adds polynomial terms
    for name in CONTACT_GEOMS:  # MuJoCo mixes the two geoms' friction by their maximum
        geom = spec.geom(name)
        if plant.friction != 1.0:
            geom.friction[0] = plant.friction
        if plant.rolling_resistance:
            geom.condim = 6
            geom.friction[2] = plant.rolling_resistance
    if plant.rolling_resistance:
        # The pyramidal cone's rolling friction acts like a viscous one near rest (no sticking: 10-17 %
        # late to rest); the elliptic cone with a high impratio sticks, creeping 3e-4 rad in 5 s
        # (scripts/validate_models.py, docs/validation.md).
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.impratio = ROLLING_IMPRATIO
    actuators = [motor]
    if plant.actuation == "field":
        spec.delete(motor)
        actuators = _field_actuators(spec, plant)
    if plant.actuator_lag:
        for actuator in actuators:
            actuator.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT
            actuator.dynprm[0] = plant.actuator_lag
    _apply_contact(spec, contact or ContactOptions())
    return spec


def _field_actuators(spec: mujoco.MjSpec, plant: Plant) -> list:
    """A magnet in a uniform field, from MuJoCo's own actuators: the field's force on each pole of
    a dipole along the magnet axis (angle φ_m in the body), written as four site actuators whose
    gear is a force in the world frame (refsite at the world origin): at the north pole +F (B_x, B_z),
    at the south pole −F (B_x, B_z), with ctrl = (B_x, B_z, B_x, B_z) in units of full strength.
    The forces cancel, and the couple is 2 r F sin(ψ − θ − φ_m) = τ_max sin(ψ − θ − φ_m)."""
    force = plant.tau_max / (2.0 * FIELD_POLE)
    axis = np.array([math.cos(plant.magnet_angle), 0.0, -math.sin(plant.magnet_angle)])
    body = spec.body("cylinder")
    for pole, sign in (("north", 1.0), ("south", -1.0)):
        body.add_site(name=f"pole_{pole}", pos=sign * FIELD_POLE * axis, size=[0.001, 0, 0], group=4)
    spec.worldbody.add_site(name="field", pos=[0, 0, 0], size=[0.001, 0, 0], group=4)
    actuators = []
    for name in FIELD_ACTUATORS:
        component, pole = name.split("_")[1:]
        gear = [0.0] * 6
        gear[0 if component == "x" else 2] = force if pole == "north" else -force
        actuators.append(
            spec.add_actuator(
                name=name,
                trntype=mujoco.mjtTrn.mjTRN_SITE,
                target=f"pole_{pole}",
                refsite="field",
                gear=gear,
                ctrlrange=[-1.0, 1.0],
            )
        )
    return actuators


def load_model(plant: Plant | None = None, contact: ContactOptions | None = None) -> mujoco.MjModel:
    """Compile ellipse.xml for the given plant; see load_spec."""
    return load_spec(plant, contact).compile()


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


_BAD_STATE = [
    int(w)
    for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQACC)
]


class Physics:
    """MjModel + MjData with one-line accessors by XML name (dm_control style)."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self._x = int(model.joint("slide_x").qposadr[0])
        self._z = int(model.joint("slide_z").qposadr[0])
        self._roll = int(model.joint("roll").qposadr[0])
        self._vx = int(model.joint("slide_x").dofadr[0])
        self._vz = int(model.joint("slide_z").dofadr[0])
        self._omega = int(model.joint("roll").dofadr[0])
        names = [model.actuator(i).name for i in range(model.nu)]
        self.field = names == list(FIELD_ACTUATORS)  # a magnet in a field, else the torque motor
        self._act = np.arange(model.nu) if self.field else np.array([model.actuator("torque").id])
        # a slew-limited torque: its activation is the torque and its control the torque's rate
        self.slewed = not self.field and model.actuator_dyntype[self._act[0]] == mujoco.mjtDyn.mjDYN_INTEGRATOR
        # views into mjData's own memory, made once: each read below is then an index, not a new array
        # (the vector env reads every env's state each step, under the GIL)
        d = self.data
        self._qpos, self._qvel, self._qfrc, self._warnings = d.qpos, d.qvel, d.qfrc_constraint, d.warning.number

    @property
    def tau_max(self) -> float:
        """The torque limit, read from the actuator's ctrlrange (it lives only there); for a field,
        the magnet's torque in the full field, read from the poles' gear."""
        if self.field:
            north = self.model.site("pole_north").pos
            return float(2.0 * np.linalg.norm(north) * abs(self.model.actuator_gear[self._act[0], 0]))
        limits = self.model.actuator_actrange if self.slewed else self.model.actuator_ctrlrange
        lo, hi = limits[self._act[0]]
        return float(min(-lo, hi))

    def set_command(self, command: tuple[float, ...]) -> None:
        """The actuator's command: a torque [N m], or a field (B_x, B_z) in units of full strength."""
        self.data.ctrl[self._act] = self.controls(np.asarray(command, dtype=float))

    def controls(self, command: np.ndarray) -> np.ndarray:
        """The actuators' controls for a command along the last axis (a row per env allowed): a
        field's (B_x, B_z) drives both of its pairs of actuators."""
        return np.concatenate([command, command], axis=-1) if self.field else command

    @property
    def actuator_state(self) -> tuple[float, ...]:
        """The actuator's state now: with lag its activation (MuJoCo's act, at the end of the step),
        else its command; a torque, or the field (B_x, B_z)."""
        values = self.data.act if self.model.na else self.data.ctrl[self._act]
        return (float(values[0]), float(values[1])) if self.field else (float(values[0]),)

    @property
    def contact_force(self) -> tuple[float, float]:
        """(N, F) [N]: the plane's normal and horizontal (+x) force on the cylinder, the constraint
        forces on the two slide joints (the contact is the model's only constraint), as solved at
        the start of the last physics step."""
        return float(self._qfrc[self._vz]), float(self._qfrc[self._vx])

    @property
    def theta(self) -> float:
        return float(self._qpos[self._roll])

    @property
    def omega(self) -> float:
        return float(self._qvel[self._omega])

    @property
    def center(self) -> tuple[float, float]:
        """(x, z) of the cylinder's center [m]."""
        return float(self._qpos[self._x]), float(self._qpos[self._z])

    @property
    def time(self) -> float:
        return float(self.data.time)

    def penetration(self) -> float:
        """Deepest contact penetration [m] (0 without contact)."""
        dist = self.data.contact.dist  # the ncon contacts' distances, one array
        return max(0.0, -float(dist.min())) if dist.size else 0.0

    def bad_state(self) -> bool:
        """MuJoCo met a position, speed or acceleration it cannot step on (non-finite, or past its 1e10
        limit): it then resets mjData to rest itself, so the episode would go on from a state it never had."""
        warnings = self._warnings
        return any(warnings[w] > 0 for w in _BAD_STATE)

    def set_state(self, theta: float, omega: float, x: float, z: float, vx: float, vz: float) -> None:
        mujoco.mj_resetData(self.model, self.data)
        d = self.data
        d.qpos[[self._x, self._z, self._roll]] = x, z, theta
        d.qvel[[self._vx, self._vz, self._omega]] = vx, vz, omega
        mujoco.mj_forward(self.model, d)

    def step(self, command: tuple[float, ...], duration: float) -> None:
        """Hold the actuator's command for `duration` seconds of physics steps. A slew-limited
        torque ramps toward it: the full rate for the whole physics steps the ramp takes, the rest
        of the way in one step, then held (the integrator's act += h ctrl is exact for each)."""
        steps = max(1, round(duration / self.model.opt.timestep))
        if not self.slewed:
            self.set_command(command)
            mujoco.mj_step(self.model, self.data, nstep=steps)
            return
        h, act, actuator = self.model.opt.timestep, self.model.actuator_actadr[self._act[0]], self._act[0]
        rate = float(self.model.actuator_ctrlrange[actuator, 1])
        gap = float(command[0]) - float(self.data.act[act])
        ramp = min(steps, int(abs(gap) / (rate * h)))
        if ramp:
            self.data.ctrl[actuator] = math.copysign(rate, gap)
            mujoco.mj_step(self.model, self.data, nstep=ramp)
        if ramp < steps:
            self.data.ctrl[actuator] = (float(command[0]) - float(self.data.act[act])) / h
            mujoco.mj_step(self.model, self.data)
            if ramp + 1 < steps:
                self.data.ctrl[actuator] = 0.0
                mujoco.mj_step(self.model, self.data, nstep=steps - ramp - 1)
