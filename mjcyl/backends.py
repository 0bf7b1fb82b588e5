"""Two models of the same plant behind one small interface.

A backend holds the state, advances it by one control period with the actuator's command held,
and reports θ, θ̇, the center (x, z), the contact forces (N, F), what the contact does and
diagnostics. The analytic one integrates the Linden ODE with the plant's terms (RK4, 1 ms
substeps); the MuJoCo one steps an ellipsoid-on-plane contact model built for the same plant.
"""

from __future__ import annotations

import math
from typing import cast

import numpy as np

from analytic import Plant
from mjcyl.model import ContactOptions, Physics, load_model

# MuJoCo's contact labels (measured: docs/validation.md). Rolling, its soft contact slides by at most
# 6e-7 m per control step (SU and DQN on every task), while a slip of even one step slides it
# 1.5e-5 m or more: a reading at the step's end alone would miss a slip that the contact, let go for
# that physics step, shows as N = 0. Its friction force sits on the cone's edge from the first
# physics step of a lasting slip. The contact flickers off for single physics steps in fast rolling
# with gaps below 1e-7 m (7e-6 m with rolling resistance 1e-3 m at 11 rad/s: its rolling friction
# makes the contact chatter), while a real flight opens a gap of a millimetre within 20 ms.
# With rolling resistance MuJoCo's (elliptic) cone is saturated by the rolling couple, and its
# contact creeps while it rolls: by up to 0.6 % (μ_r 3e-4 m) and 2.2 % (1e-3 m) of the distance
# rolled, about (μ_r / b) / 2 of it; it is allowed for below.
SLIP_STEP = 5e-6  # m: the contact point slid this far (+ μ_r / b of the distance rolled) within the step: slipping ...
SLIP_SATURATION = 0.999  # ... as where |F| ≥ this × μ N
AIRBORNE_GAP = 1e-5  # m: the center this far above h(θ): airborne


CONTACTS = np.array(["rolling", "slipping", "airborne"], dtype=object)  # object dtype: Gymnasium batches strings so


def contact_labels(plant: Plant, normal: np.ndarray, friction: np.ndarray) -> np.ndarray:
    """Plant.contact over arrays: "airborne" where N ≤ 0, "slipping" where |F| > μ N, else "rolling"."""
    return CONTACTS[np.where(normal > 0.0, np.abs(friction) > plant.friction * normal, 2)]


def mujoco_contacts(
    plant: Plant, gap: np.ndarray, slid: np.ndarray, rolled: np.ndarray, normal: np.ndarray, friction: np.ndarray
) -> np.ndarray:
    """MujocoBackend.contact over arrays (the MJX vector env's): "airborne" where the center is gap > AIRBORNE_GAP
    above h(θ), "slipping" where the contact slid `slid` beyond SLIP_STEP and the creep of rolling `rolled`
    with rolling resistance, or its friction is at the cone's edge, else "rolling"."""
    slipping = (slid > SLIP_STEP + plant.rolling_resistance / plant.b * rolled) | (
        (normal > 0.0) & (np.abs(friction) >= SLIP_SATURATION * plant.friction * normal)
    )
    return CONTACTS[np.where(gap > AIRBORNE_GAP, 2, np.where(slipping, 1, 0))]


class AnalyticBackend:
    """The rolling model holds while N > 0 and |F| ≤ μ N; `contact` says when it stopped holding."""

    name = "analytic"

    def __init__(self, plant: Plant, control_dt: float, substeps: int = 10) -> None:
        self.control_dt = control_dt
        self.substeps = substeps
        self.set_plant(plant)
        self.reset(0.0, 0.0)

    def set_plant(self, plant: Plant) -> None:
        """Another plant from the next reset on."""
        self.plant, self.tau_max = plant, plant.tau_max
        self.safe_speed = plant.safe_speed  # below it a step needs no contact check within

    def reset(self, theta: float, omega: float) -> None:
        self.theta, self.omega, self.x, self.time = float(theta), float(omega), 0.0, 0.0
        self.actuator = self.plant.off()
        self.broke: str | None = None  # what the contact did where the rolling model stopped holding

    def step(self, command: tuple[float, ...]) -> None:
        p = self.plant
        start = (self.theta, self.omega, self.x, self.actuator)
        theta, omega, x, self.actuator = p.advance(*start[:3], command, start[3], self.control_dt, self.substeps)
        self.theta, self.omega, self.x = float(theta), float(omega), float(x)
        self.time += self.control_dt
        if max(abs(start[1]), abs(self.omega)) >= self.safe_speed:
            self.broke = self._check_substeps(start, command)

    def _check_substeps(self, start: tuple, command: tuple) -> str | None:
        """Step again, one substep at a time (only for the labels: the state is the whole step's),
        and return the first contact that is not rolling, if any."""
        theta, omega, x, actuator = start
        dt = self.control_dt / self.substeps
        for _ in range(self.substeps):
            theta, omega, x, actuator = self.plant.advance(theta, omega, x, command, actuator, dt, 1)
            normal, friction = self.plant.contact_forces(theta, omega, actuator)
            label = self.plant.contact(float(normal), float(friction))
            if label != "rolling":
                return label
        return None

    @property
    def z(self) -> float:
        return float(self.plant.cylinder.center_height(self.theta))

    @property
    def actuator_torque(self) -> float:
        return float(self.plant.applied_torque(self.theta, self.actuator))

    @property
    def contact_force(self) -> tuple[float, float]:
        normal, friction = self.plant.contact_forces(self.theta, self.omega, self.actuator)
        return float(normal), float(friction)

    def contact(self, normal: float, friction: float) -> str:
        """What the contact does at the end of the step, or where it first stopped rolling within it."""
        return self.broke or self.plant.contact(normal, friction)

    def diagnostics(self) -> dict:
        return {}

    def diverged(self) -> bool:
        return not (math.isfinite(self.theta) and math.isfinite(self.omega) and math.isfinite(self.x))


class MujocoBackend:
    """MuJoCo simulates on through slip and flight; `contact` labels what it does."""

    name = "mujoco"

    def __init__(self, plant: Plant, control_dt: float, contact: ContactOptions | None = None) -> None:
        self.control_dt, self.contact_options = control_dt, contact
        self.set_plant(plant)
        n = control_dt / self.physics.model.opt.timestep
        if abs(n - round(n)) > 1e-9:
            timestep = self.physics.model.opt.timestep
            raise ValueError(f"control period {control_dt} s is not a multiple of the timestep {timestep} s")
        self.reset(0.0, 0.0)

    def set_plant(self, plant: Plant) -> None:
        """Another plant from the next reset on: the model compiled again for it (about 3 ms, which
        is what keeps it exactly the model a new env would build)."""
        self.plant = plant
        self.physics = Physics(load_model(plant, self.contact_options))
        self.tau_max = self.physics.tau_max  # read back from the actuator

    def reset(self, theta: float, omega: float) -> None:
        # Start touching the plane and rolling without slip, so no impact or slip transient.
        cylinder = self.plant.cylinder
        vx, vz = cylinder.center_velocity(theta, omega)
        self.physics.set_state(theta, omega, 0.0, float(cylinder.center_height(theta)), float(vx), float(vz))
        # ∫h dθ at the start and after the last step: the rolled distance between two angles is the
        # difference of these (cylinder.rolled_distance), each one's Fourier series (10 µs) summed once
        self._integral0 = self._integral = cast(float, cylinder.height_integral(float(theta)))
        self._slid = self._rolled = self._slipped = 0.0

    def step(self, command: tuple[float, ...]) -> None:
        before, integral = self._slipped, self._integral
        self.physics.step(command, self.control_dt)
        self._integral = cast(float, self.plant.cylinder.height_integral(self.theta))  # a float for a float
        self._slipped = float(self.x - (self._integral - self._integral0))  # x minus the no-slip rolled distance
        self._slid = abs(self._slipped - before)
        self._rolled = abs(self._integral - integral) if self.plant.rolling_resistance else 0.0

    @property
    def theta(self) -> float:
        return self.physics.theta

    @property
    def omega(self) -> float:
        return self.physics.omega

    @property
    def x(self) -> float:
        return self.physics.center[0]

    @property
    def z(self) -> float:
        return self.physics.center[1]

    @property
    def time(self) -> float:
        return self.physics.time

    @property
    def actuator_torque(self) -> float:
        return float(self.plant.applied_torque(self.theta, self.physics.actuator_state))

    @property
    def contact_force(self) -> tuple[float, float]:
        return self.physics.contact_force

    def contact(self, normal: float, friction: float) -> str:
        """ "airborne" where the center is AIRBORNE_GAP above h(θ), "slipping" where the contact
        point slid SLIP_STEP (and the creep rolling resistance brings) within the step or the
        friction force is at the cone's edge, else "rolling"."""
        if self.z - self.plant.cylinder.center_height(self.theta) > AIRBORNE_GAP:
            return "airborne"
        if self._slid > SLIP_STEP + self.plant.rolling_resistance / self.plant.b * self._rolled:
            return "slipping"
        saturated = normal > 0.0 and abs(friction) >= SLIP_SATURATION * self.plant.friction * normal
        return "slipping" if saturated else "rolling"

    def diagnostics(self) -> dict:
        """Penetration [m] and slip [m]: x minus the no-slip rolled distance since reset."""
        return {"penetration": self.physics.penetration(), "slip": self._slipped}

    def diverged(self) -> bool:
        values = (self.theta, self.omega, self.x, self.z)
        return self.physics.bad_state() or not all(math.isfinite(v) for v in values)
