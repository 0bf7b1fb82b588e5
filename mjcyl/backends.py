"""Two models of the same rolling cylinder behind one small interface.

A backend holds the state, advances it by one control period under a held torque, and reports
θ, θ̇, the center (x, z) and diagnostics. The analytic one integrates the Linden ODE (RK4, 1 ms
substeps); the MuJoCo one steps an ellipsoid-on-plane contact model.
"""

from __future__ import annotations

import math

from analytic import EllipticCylinder
from mjcyl.model import ContactOptions, Physics, load_model


class AnalyticBackend:
    name = "analytic"

    def __init__(self, cylinder: EllipticCylinder, tau_max: float, control_dt: float, substeps: int = 10) -> None:
        self.cylinder = cylinder
        self.tau_max = tau_max
        self.control_dt = control_dt
        self.substeps = substeps
        self.reset(0.0, 0.0)

    def reset(self, theta: float, omega: float) -> None:
        self.theta, self.omega, self.x, self.time = float(theta), float(omega), 0.0, 0.0

    def step(self, tau: float) -> None:
        self.theta, self.omega, self.x = self.cylinder.advance(
            self.theta, self.omega, self.x, tau, self.control_dt, self.substeps
        )
        self.time += self.control_dt

    @property
    def z(self) -> float:
        return self.cylinder.center_height(self.theta)

    def diagnostics(self) -> dict:
        return {}

    def diverged(self) -> bool:
        return not (math.isfinite(self.theta) and math.isfinite(self.omega) and math.isfinite(self.x))


class MujocoBackend:
    name = "mujoco"

    def __init__(
        self, cylinder: EllipticCylinder, tau_max: float, control_dt: float, contact: ContactOptions | None = None
    ) -> None:
        self.cylinder = cylinder
        self.physics = Physics(load_model(cylinder.mass, cylinder.a, cylinder.b, tau_max, contact))
        self.tau_max = self.physics.tau_max  # read back from the actuator's ctrlrange
        self.control_dt = control_dt
        n = control_dt / self.physics.model.opt.timestep
        if abs(n - round(n)) > 1e-9:
            timestep = self.physics.model.opt.timestep
            raise ValueError(f"control period {control_dt} s is not a multiple of the timestep {timestep} s")
        self.reset(0.0, 0.0)

    def reset(self, theta: float, omega: float) -> None:
        # Start touching the plane and rolling without slip, so no impact or slip transient.
        vx, vz = self.cylinder.center_velocity(theta, omega)
        self.physics.set_state(theta, omega, 0.0, self.cylinder.center_height(theta), vx, vz)
        self._theta0 = float(theta)

    def step(self, tau: float) -> None:
        self.physics.step(tau, self.control_dt)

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

    def diagnostics(self) -> dict:
        """Penetration [m] and slip [m]: x minus the no-slip rolled distance since reset."""
        return {
            "penetration": self.physics.penetration(),
            "slip": self.x - self.cylinder.rolled_distance(self.theta, self._theta0),
        }

    def diverged(self) -> bool:
        values = (self.theta, self.omega, self.x, self.z)
        return self.physics.bad_qacc() or not all(math.isfinite(v) for v in values)
