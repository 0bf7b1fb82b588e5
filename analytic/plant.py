"""The plant: the rolling cylinder with its losses, contact and actuator, as one frozen value.

The ideal plant (no losses, no lag, a perfect torque source) is `EllipticCylinder.advance` itself.
Each realism term adds to the Linden equation, written for the angle θ about the contact point:

    (J + μ_r m h' s) θ̈ = τ(t, θ) − τ_p − τ_f − c θ̇ − μ_r m (g + h'' θ̇²) s

- viscous c: a couple −c θ̇ (drag of the medium, bearing-like losses);
- rolling resistance μ_r: a couple −μ_r N s with the normal force N = m (g + z̈), z = h(θ), so
  z̈ = h'' θ̇² + h' θ̈ and θ̈ is solved from the linear equation above; s = sgn θ̇ while rolling. At
  rest the cylinder sticks (s = 0, θ̈ = 0) while |τ − τ_p(θ)| ≤ μ_r m g; a substep in which θ̇
  reverses is cut at the stop (θ̇ = 0 found by linear interpolation, the part re-integrated), and
  the rest of it starts from rest under the stick test;
- actuator lag T: the actuator's state q follows its command u held over the step as
  T dq/dt = u − q, which is integrated exactly, q(t) = u + (q₀ − u) e^(−t/T), at every RK4 stage;
- slew limit r (tau_rate_max): the torque q moves toward its command u at the rate r until it
  gets there, q(t) = q₀ + clip(u − q₀, −r t, r t), exact at every RK4 stage (a torque source only,
  and not with lag: one actuator model at a time);
- actuation: "torque" (q is the torque [N m]) or "field": q = (B_x, B_z) is a uniform field in units
  of full strength acting on a magnet at angle φ_m from the semi-major axis, τ = −τ_max (B_x sin(θ + φ_m)
  + B_z cos(θ + φ_m)), which is τ_max sin(ψ − θ − φ_m) for the full field at angle ψ, (B_x, B_z) =
  (cos ψ, −sin ψ) (angles turn like θ, about +y: from +x towards −z).

Contact: the model holds while N > 0 and |F| ≤ μ N, F = m ẍ the plane's horizontal force on the
cylinder (ẍ = h' θ̇² + h θ̈); `contact` says which of "rolling", "slipping", "airborne" a state is.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from analytic.cylinder import ArrayLike, Bound, EllipticCylinder

ACTUATIONS = ("torque", "field")
CONTACTS = ("rolling", "slipping", "airborne")

# The steps the plant is simulated at: mjcyl.timing's CONTROL_DT and its analytic substep (MuJoCo's
# 0.1 ms is finer), repeated here because analytic imports nothing of mjcyl; a test holds them equal.
CONTROL_PERIOD = 0.01  # s
PHYSICS_STEP = 0.001  # s
# Full torque from rest turns the cylinder at most this far in one control period (the paper's: 2.2 mrad):
# beyond, one held action sweeps a good part of a half-turn and 10 ms sampling controls nothing; it also
# keeps the speed one step gives at 100 rad/s, 0.1 rad a physics step. So τ_max / J(0) ≤ 1e4 rad/s².
MAX_TURN_PER_STEP = 0.5  # rad
# The fastest rate of the plant's linear dynamics (the rocking about the minor axis, viscous damping)
# that 1 ms RK4 steps resolve: at ω h = 0.25 a step loses 1.7e-6 of an oscillation's amplitude, 3.4 %
# over a 20 s episode (the paper's cylinder rocks at 12.6 rad/s: 3e-14 a step). A 0.1 mm cylinder of the
# paper's shape rocks at 204 rad/s; a/b = 10 needs b ≥ 0.6 mm.
MAX_RATE = 250.0  # 1/s
# An actuator that takes longer than a second (100 control steps) to answer its command, by lag or
# slew limit, is not one that controls a swing-up of 0.7 s.
MAX_RESPONSE = 1.0  # s

TAU_MAX = Bound(1e-12, 10.0, "N m", "1 pN m, a magnetic micro-robot's torque, to 10 N m, a bench rig's motor")
FRICTION = Bound(
    1e-3,
    2.0,
    "",
    "a Coulomb coefficient: below ice on ice, 0.02, to above rubber on dry concrete, 1; "
    "beyond 2 MuJoCo's pyramidal cone turns soft, 1e-6 m deep at 5",
)
LAG = Bound(0.0, MAX_RESPONSE, "s", "a coil's L/R is micro- to tens of milliseconds; a second is 100 control steps")
MAGNET_ANGLE = Bound(
    -2 * math.pi,
    2 * math.pi,
    "rad",
    "an angle on the cylinder, within a turn either way; beyond, sin(θ + φ_m) loses θ's precision",
)


@dataclass(frozen=True)
class Plant:
    """The physical plant, validated once (SI units): the cylinder (mass [kg], semi-axes a ≥ b [m]),
    the torque limit tau_max [N m] (with field actuation: the magnet's torque in the full field),
    viscous c [N m s/rad], rolling_resistance μ_r [m], friction μ (plane–cylinder Coulomb friction),
    actuator_lag T [s], the torque's slew limit tau_rate_max r [N m/s] (0: none), actuation
    ("torque" | "field") and magnet_angle φ_m [rad] (field only). The defaults are the paper's
    ideal plant. Each value has a physical range (the Bounds above and in analytic.cylinder, some
    derived from the cylinder so that the steps it is simulated at resolve its motion); an error
    names the value, its range and why."""

    mass: float = 0.020
    a: float = 0.034
    b: float = 0.026
    tau_max: float = 1e-3
    viscous: float = 0.0
    rolling_resistance: float = 0.0
    friction: float = 1.0
    actuator_lag: float = 0.0
    tau_rate_max: float = 0.0
    actuation: str = "torque"
    magnet_angle: float = 0.0
    g: float = 9.81
    cylinder: EllipticCylinder = field(init=False, repr=False, compare=False)
    _ideal: bool = field(init=False, repr=False, compare=False)
    _lagged: bool = field(init=False, repr=False, compare=False)  # some actuator_lag > 0
    _slewed: bool = field(init=False, repr=False, compare=False)  # some tau_rate_max > 0
    _rolling: bool = field(init=False, repr=False, compare=False)  # some rolling_resistance > 0

    def __post_init__(self) -> None:
        cylinder = EllipticCylinder(self.mass, self.a, self.b, self.g)  # checks its own four values
        for name in ("mass", "a", "b", "g"):
            object.__setattr__(self, name, getattr(cylinder, name))
        object.__setattr__(self, "cylinder", cylinder)
        for name, bound in (("tau_max", TAU_MAX), ("friction", FRICTION), ("actuator_lag", LAG)):
            object.__setattr__(self, name, bound.check(name, getattr(self, name)))
        if self.actuation not in ACTUATIONS:
            raise ValueError(f"unknown actuation {self.actuation!r}; valid: {list(ACTUATIONS)}")
        object.__setattr__(self, "magnet_angle", MAGNET_ANGLE.check("magnet_angle", self.magnet_angle))
        if self.actuation == "torque" and self.magnet_angle != 0.0:
            raise ValueError("magnet_angle is for actuation='field'; a torque source has no magnet")
        for name, bound in self._derived_bounds().items():
            object.__setattr__(self, name, bound.check(name, getattr(self, name)))
        if self.tau_rate_max and (self.actuation != "torque" or self.actuator_lag):
            raise ValueError("tau_rate_max limits a torque source without actuator_lag (one actuator model at a time)")
        self._check_rocking()
        self._flag()

    def _derived_bounds(self) -> dict[str, Bound]:
        """The ranges that follow from the cylinder: what its lightest inertia J(0) = I + m b² lets the
        torque and damping do within the steps it is simulated at, and its size the rolling couple's arm."""
        inertia = float(self.cylinder.inertia(0.0))  # J(θ) of a float is a float
        here = f"this cylinder's J(0) is {inertia:.3g} kg m^2"
        alpha = 2.0 * MAX_TURN_PER_STEP / CONTROL_PERIOD**2
        return {
            "tau_max": Bound(
                TAU_MAX.low,
                min(TAU_MAX.high, alpha * inertia),
                "N m",
                f"{TAU_MAX.why}; and full torque turning it at most {MAX_TURN_PER_STEP:g} rad from rest in one "
                f"{1e3 * CONTROL_PERIOD:g} ms control step: {here}",
            ),
            "viscous": Bound(
                0.0,
                MAX_RATE * inertia,
                "N m s/rad",
                f"a damping rate c/J of at most {MAX_RATE:g}/s, which {1e3 * PHYSICS_STEP:g} ms physics steps "
                f"resolve: {here}",
            ),
            "rolling_resistance": Bound(
                0.0,
                0.3 * self.b,
                "m",
                "0.3 b: a rolling coefficient mu_r/b of 0.3 is a tyre in sand, and the "
                "couple's arm must lie within the contact",
            ),
            "tau_rate_max": Bound(
                2.0 * self.tau_max / MAX_RESPONSE,
                math.inf,
                "N m/s",
                f"0: none; else a full swing from -tau_max to +tau_max within {MAX_RESPONSE:g} s; any faster rate "
                "is exact on both backends",
                off=True,
            ),
        }

    def _check_rocking(self) -> None:
        """The rocking about the minor axis, sqrt(τ_p'(0) / J(0)), is the plant's fastest motion under
        gravity (τ_p'/J peaks at θ = 0); the field's pull, sqrt(τ_max / J) ≤ 100 rad/s, is slower."""
        a, b, g = self.a, self.b, self.g
        rate = math.sqrt(self.mass * g * (a * a - b * b) / b / self.cylinder.inertia(0.0))
        if rate > MAX_RATE:
            raise ValueError(
                f"a, b and g make the cylinder rock about its minor axis at {rate:.4g} rad/s, beyond the {MAX_RATE:g} "
                f"rad/s that {1e3 * PHYSICS_STEP:g} ms physics steps resolve: make it larger or rounder "
                f"(a={a}, b={b}, g={g})"
            )

    def _flag(self) -> None:
        lagged, rolling = bool(np.any(self.actuator_lag > 0.0)), bool(np.any(self.rolling_resistance > 0.0))
        slewed = bool(np.any(self.tau_rate_max > 0.0))
        lossless = not rolling and not np.any(self.viscous > 0.0)
        object.__setattr__(self, "_lagged", lagged)
        object.__setattr__(self, "_slewed", slewed)
        object.__setattr__(self, "_rolling", rolling)
        object.__setattr__(self, "_ideal", lossless and not lagged and not slewed and self.actuation == "torque")

    # -- many plants as one ----------------------------------------------------------------------
    @classmethod
    def stack(cls, plants: Sequence[Plant]) -> Plant:
        """n plants as one batch: each value an array of n (the actuation, which sets what an action
        means, must be shared). `advance`, `applied_torque`, `discrete_command`, `contact_forces` and
        the cylinder's functions broadcast over it, one element per plant (the vector env's per-env
        cylinders); each plant was validated on its own."""
        if not plants or len({p.actuation for p in plants}) != 1:
            raise ValueError("stack wants one or more plants that share their actuation")
        values = {n: np.array([getattr(p, n) for p in plants]) for n in cls.names() if n != "actuation"}
        k = tuple(np.array(v) for v in zip(*(p.cylinder._k for p in plants), strict=True))
        return cls._batch(plants[0].actuation, values, k)

    @classmethod
    def _batch(cls, actuation: str, values: dict, k: tuple) -> Plant:
        batch = object.__new__(cls)
        for name, value in values.items():
            object.__setattr__(batch, name, value)
        object.__setattr__(batch, "actuation", actuation)
        cylinder = object.__new__(EllipticCylinder)  # the same numbers, as arrays: no per-element checks again
        for name in ("mass", "a", "b", "g"):
            object.__setattr__(cylinder, name, values[name])
        object.__setattr__(cylinder, "_k", k)
        object.__setattr__(batch, "cylinder", cylinder)
        batch._flag()
        return batch

    @property
    def size(self) -> int | None:
        """How many plants a batch (`stack`) holds; None for one plant."""
        return self.mass.size if isinstance(self.mass, np.ndarray) else None

    def take(self, index: np.ndarray) -> Plant:
        """The plants at `index` of a batch (one plant: itself, which serves every element)."""
        if self.size is None:
            return self
        values = {n: getattr(self, n)[index] for n in self.names() if n != "actuation"}
        return self._batch(self.actuation, values, tuple(v[index] for v in self.cylinder._k))

    # -- what the plant is ---------------------------------------------------------------------
    @property
    def ideal(self) -> bool:
        """No losses, no lag or slew limit, a torque source: EllipticCylinder.advance is the whole step."""
        return self._ideal

    @property
    def stateful(self) -> bool:
        """The actuator has a state of its own (lag or a slew limit): its output is not its command."""
        return self._lagged or self._slewed

    @property
    def actuator_size(self) -> int:
        """Components of the actuator's command and state: 1 (a torque) or 2 (a field vector)."""
        return 1 if self.actuation == "torque" else 2

    def replace(self, **changes) -> Plant:
        """A copy with some values changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.init}

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls) if f.init)

    # -- the actuator ----------------------------------------------------------------------------
    def off(self) -> tuple[float, ...]:
        """The actuator's state (and command) when it gives no torque."""
        return (0.0,) * self.actuator_size

    def field_toward(self, psi: ArrayLike) -> tuple[ArrayLike, ArrayLike]:
        """The full field at angle ψ [rad] (measured like θ): the command (B_x, B_z)."""
        t = np if isinstance(psi, np.ndarray) else math
        return t.cos(psi), -t.sin(psi)

    def discrete_command(self, level: ArrayLike, theta: ArrayLike) -> tuple:
        """The actuator's command for a discrete action, its torque level in τ_max (−1, 0, +1), with
        θ measured at the step's start: the torque, or the full field 90° ahead of (+1) or behind
        (−1) the magnet, off for 0. Floats or arrays (the env's, the vector env's and the DP's)."""
        if self.actuation == "torque":
            return (level * self.tau_max,)
        b_x, b_z = self.field_toward(theta + self.magnet_angle + level * (math.pi / 2))
        if isinstance(level, np.ndarray) or isinstance(theta, np.ndarray):
            return np.where(level == 0, 0.0, b_x), np.where(level == 0, 0.0, b_z)
        return (0.0, 0.0) if level == 0 else (b_x, b_z)

    def applied_torque(self, theta: ArrayLike, state: tuple) -> ArrayLike:
        """The torque [N m] the actuator's state gives at angle θ."""
        if self.actuation == "torque":
            return state[0]
        t = np if isinstance(theta, np.ndarray) or isinstance(state[0], np.ndarray) else math
        phase = theta + self.magnet_angle
        return self.tau_max * (-state[1] * t.cos(phase) - state[0] * t.sin(phase))

    # -- contact -----------------------------------------------------------------------------------
    def contact_forces(self, theta: ArrayLike, omega: ArrayLike, state: tuple) -> tuple[ArrayLike, ArrayLike]:
        """(N, F) [N]: the plane's normal and horizontal (+x) force on the cylinder while it rolls,
        N = m (g + z̈) and F = m ẍ, at the state (θ, θ̇) with the actuator in `state`."""
        return self._forces(theta, omega, self.applied_torque(theta, state))

    def _forces(self, theta: ArrayLike, omega: ArrayLike, tau: ArrayLike) -> tuple[ArrayLike, ArrayLike]:
        accel = self._rates(theta, omega, tau, self._direction(theta, omega, tau))[1]
        h, h1, h2 = self._heights(theta)
        w2 = omega * omega
        return self.mass * (self.g + h2 * w2 + h1 * accel), self.mass * (h1 * w2 + h * accel)

    @functools.cached_property
    def safe_speed(self) -> float:
        """|θ̇| [rad/s] below which the rolling model holds at every angle and any actuator torque
        within ±τ_max, with margins (N above 0.1 m g, |F| below 0.9 μ N): below it a step needs no
        contact check within; above it the backend checks every substep (safe_speeds)."""
        return float(safe_speeds(self)[0])

    def contact(self, normal: float, friction: float) -> str:
        """ "airborne" if N ≤ 0, "slipping" if |F| > μ N, else "rolling": where the model holds."""
        if not normal > 0.0:
            return "airborne"
        return "slipping" if abs(friction) > self.friction * normal else "rolling"

    # -- the step --------------------------------------------------------------------------------
    def advance(
        self,
        theta: ArrayLike,
        omega: ArrayLike,
        x: ArrayLike,
        command: tuple,
        state: tuple | None = None,
        duration: float = 0.01,
        substeps: int = 10,
    ) -> tuple[ArrayLike, ArrayLike, ArrayLike, tuple]:
        """Advance (θ, θ̇, x) and the actuator's state by `duration` seconds with the actuator's
        command held (RK4, `substeps` equal steps). `command` and `state` are tuples of
        `actuator_size` floats or arrays: a torque [N m], or a field (B_x, B_z) in units of full
        strength. Without lag or slew limit the state is the command, and `state` may be None."""
        if self._ideal:
            theta, omega, x = self.cylinder.advance(theta, omega, x, command[0], duration, substeps)
            return theta, omega, x, command
        dt = duration / substeps
        state = command if state is None or not self.stateful else state
        if all(isinstance(v, float | int) for v in (theta, omega, x, *command, *state)):
            # floats: plain math, about 20x faster than numpy on arrays of one (the env's case)
            theta, omega, x = float(theta), float(omega), float(x)
            for k in range(substeps):
                theta, omega, x = self._substep(theta, omega, x, command, state, k * dt, dt)
            return theta, omega, x, self._actuator(command, state, duration)
        shape = np.broadcast_shapes(*(np.shape(v) for v in (theta, omega, x, *command, *state)))
        # flat inside (the stick-slip stops index elements), the caller's shape outside
        theta, omega, x = (np.array(np.broadcast_to(v, shape), dtype=float).reshape(-1) for v in (theta, omega, x))
        command, state = (
            tuple(np.broadcast_to(np.asarray(q, dtype=float), shape).reshape(-1) for q in v) for v in (command, state)
        )
        for k in range(substeps):
            theta, omega, x = self._substep(theta, omega, x, command, state, k * dt, dt)
        end = self._actuator(command, state, duration)
        return (
            np.reshape(theta, shape),
            np.reshape(omega, shape),
            np.reshape(x, shape),
            tuple(np.reshape(q, shape) for q in end),
        )

    def _actuator(self, command: tuple, state: tuple, t: ArrayLike) -> tuple:
        """The actuator's state t seconds into the step: exact first-order lag, or the slew-limited
        ramp (a batch may hold both, in different elements; neither: q = u)."""
        out = command
        if self._lagged:
            lag = self.actuator_lag
            if isinstance(lag, np.ndarray):  # a batch, where some may have no lag: q = u there
                decay = np.exp(-t / np.where(lag > 0.0, lag, 1.0)) * (lag > 0.0)
            else:
                decay = math.exp(-t / lag) if isinstance(t, float | int) else np.exp(-t / lag)
            out = tuple(u + (q - u) * decay for u, q in zip(command, state, strict=True))
        if self._slewed:
            rate = self.tau_rate_max
            (u,), (q,) = command, state  # a torque source: one component
            reach = rate * t
            if isinstance(u, float) and isinstance(q, float) and isinstance(reach, float):
                return (q + min(max(u - q, -reach), reach),)
            ramp = q + np.clip(u - q, -reach, reach)
            out = (np.where(rate > 0.0, ramp, out[0]) if isinstance(rate, np.ndarray) else ramp,)
        return out

    def _substep(self, theta, omega, x, command, state, t0, dt):
        def torque(th, t):
            return self.applied_torque(th, self._actuator(command, state, t))

        direction = self._direction(theta, omega, torque(theta, t0))
        t1, w1, x1 = self._rk4(theta, omega, x, torque, direction, t0, dt)
        if not self._rolling:
            return t1, w1, x1
        # θ̇ reached 0 within the substep: stop there (θ̇ = 0 by linear interpolation), then go on from rest
        if isinstance(theta, float):
            if direction == 0.0 or w1 * direction > 0.0:
                return t1, w1, x1
            frac = min(1.0, max(0.0, omega / (omega - w1)))
            ts, _, xs = self._rk4(theta, omega, x, torque, direction, t0, frac * dt)
            t_stop = t0 + frac * dt
            again = self._direction(ts, 0.0, torque(ts, t_stop))
            return self._rk4(ts, 0.0, xs, torque, again, t_stop, (1.0 - frac) * dt)
        stop = np.flatnonzero((direction != 0) & (w1 * direction <= 0.0) & (self.rolling_resistance > 0.0))
        if stop.size:
            w0 = omega[stop]
            frac = np.clip(w0 / (w0 - w1[stop]), 0.0, 1.0)
            sub = self.take(stop)  # a batch's plants at those elements
            command_sub, state_sub = tuple(v[stop] for v in command), tuple(v[stop] for v in state)

            def torque_sub(th, t):
                return sub.applied_torque(th, sub._actuator(command_sub, state_sub, t))

            ts, _, xs = sub._rk4(theta[stop], w0, x[stop], torque_sub, direction[stop], t0, frac * dt)
            ws = np.zeros_like(ts)
            t_stop = t0 + frac * dt
            again = sub._direction(ts, ws, torque_sub(ts, t_stop))
            ts, ws, xs = sub._rk4(ts, ws, xs, torque_sub, again, t_stop, (1.0 - frac) * dt)
            t1, w1, x1 = t1.copy(), w1.copy(), x1.copy()
            t1[stop], w1[stop], x1[stop] = ts, ws, xs
        return t1, w1, x1

    def _rk4(self, theta, omega, x, torque, direction, t0, dt):
        def f(th, w, t):
            return self._rates(th, w, torque(th, t), direction)

        k1t, k1w, k1x = f(theta, omega, t0)
        k2t, k2w, k2x = f(theta + 0.5 * dt * k1t, omega + 0.5 * dt * k1w, t0 + 0.5 * dt)
        k3t, k3w, k3x = f(theta + 0.5 * dt * k2t, omega + 0.5 * dt * k2w, t0 + 0.5 * dt)
        k4t, k4w, k4x = f(theta + dt * k3t, omega + dt * k3w, t0 + dt)
        theta = theta + dt / 6.0 * (k1t + 2.0 * (k2t + k3t) + k4t)
        omega = omega + dt / 6.0 * (k1w + 2.0 * (k2w + k3w) + k4w)
        x = x + dt / 6.0 * (k1x + 2.0 * (k2x + k3x) + k4x)
        return theta, omega, x

    def _direction(self, theta: ArrayLike, omega: ArrayLike, tau: ArrayLike) -> ArrayLike:
        """s: sgn θ̇ while moving; at rest the way the net torque turns it, or 0 if it sticks (written
        with comparisons only, so it serves floats and arrays alike)."""
        direction = (omega > 0.0) * 1.0 - (omega < 0.0)
        if not self._rolling:
            return direction
        net = tau - self.cylinder.potential_torque(theta)
        # cast: mypy joins abs() of a float | ndarray to object; abs (not np.abs) keeps floats plain floats
        breaks = cast(ArrayLike, abs(net)) > self.rolling_resistance * self.mass * self.g
        start = ((net > 0.0) * 1.0 - (net < 0.0)) * breaks
        return direction + (omega == 0.0) * start

    def _heights(self, theta):
        """h, h', h'' of the center's height [m, m/rad, m/rad²]."""
        t = np if isinstance(theta, np.ndarray) else math
        s, c = t.sin(theta), t.cos(theta)
        k = self.a * self.a - self.b * self.b
        h = (self.a * self.a * s * s + self.b * self.b * c * c) ** 0.5
        h1 = k * s * c / h
        h2 = k * (c * c - s * s) / h - h1 * h1 / h
        return h, h1, h2

    def _rates(self, theta, omega, tau, direction):
        """(θ̇, θ̈, ẋ) with every term, with one sin/cos and one sqrt; where the cylinder sticks
        (direction 0 at rest) all are 0."""
        t = np if isinstance(theta, np.ndarray) else math
        s, c = t.sin(theta), t.cos(theta)
        a2, b2, ma2, mb2, k_p, k_f, i_c = self.cylinder._k
        a2s2, b2c2 = a2 * s * s, b2 * c * c
        d = a2s2 + b2c2
        h = d**0.5
        sc = s * c
        w2 = omega * omega
        drive = tau - k_p * sc / h - k_f * sc * w2 / (d * d) - self.viscous * omega
        inertia = i_c + (ma2 * a2s2 + mb2 * b2c2) / d
        if self._rolling:
            k = a2 - b2
            h1 = k * sc / h
            h2 = k * (c * c - s * s) / h - h1 * h1 / h
            mu_s = self.rolling_resistance * self.mass * direction
            moving = (direction != 0.0) | (omega != 0.0)
            return omega, moving * (drive - mu_s * (self.g + h2 * w2)) / (inertia + mu_s * h1), h * omega
        return omega, drive / inertia, h * omega


SAFE_ANGLES = np.linspace(0.0, math.pi, 361)  # the safe speed's grid of θ (every 0.5°) ...
SAFE_SPEEDS = (0.25, 199.75)  # ... and the first and last speed it would scan, 0.25 rad/s apart


def safe_speeds(plant: Plant) -> np.ndarray:
    """The safe speed of each plant of a batch (one plant: an array of one): 0.9 × (the first speed
    on SAFE_SPEEDS' 0.25 rad/s scan at which a margin fails, less a step), at most 0.225 rad/s
    below what the scan gives, in milliseconds instead of its 0.2-0.5 s (which the vector env would
    pay at each drawn cylinder). At fixed θ, torque and sign of θ̇, N and F are quadratics in θ̇
    (the Linden equation's θ̈ is), so the first speed of a margin failing is a root.
    tests/reference.py has the scan."""
    u = np.array([1.0, 2.0, 3.0])[:, None, None, None]  # three speeds fix each quadratic
    theta = SAFE_ANGLES[None, :, None, None]
    tau = np.array([-1.0, 1.0])[:, None] * np.reshape(plant.tau_max, -1)  # (torque sign, plant)
    # θ̇ > 0 only: (θ, −θ̇, −τ) mirrors (π − θ, θ̇, τ) with N alike and F reversed, and the grid is symmetric
    normal, friction = (np.asarray(f) for f in plant._forces(theta, u, tau))  # (3 speeds, θ, torque sign, plant)
    margin = 0.9 * plant.friction * normal
    first = np.full(normal.shape[1:], np.inf)
    for q in (normal - 0.1 * plant.mass * plant.g, margin - friction, margin + friction):  # each must stay > 0
        c = 0.5 * (q[0] - 2.0 * q[1] + q[2])
        b = q[1] - q[0] - 3.0 * c
        first = np.minimum(first, _first_negative(q[0] - b - c, b, c, SAFE_SPEEDS[0]))
    worst = first.reshape(-1, tau.shape[-1]).min(axis=0)  # the last axis: the plants
    return np.where(worst > SAFE_SPEEDS[1], np.inf, np.maximum(0.0, 0.9 * (worst - SAFE_SPEEDS[0])))


def _first_negative(a: np.ndarray, b: np.ndarray, c: np.ndarray, lo: float) -> np.ndarray:
    """The least u ≥ lo where a + b u + c u² < 0 (inf if none): lo, or the first root past it (the
    sign changes there), with the roots in the form that does not cancel."""
    disc = b * b - 4.0 * a * c
    q = -0.5 * (b + np.copysign(np.sqrt(np.maximum(disc, 0.0)), b))
    with np.errstate(divide="ignore", invalid="ignore"):
        roots = np.stack([q / c, a / q])
    roots = np.where((disc > 0.0) & np.isfinite(roots) & (roots > lo), roots, np.inf).min(axis=0)
    return np.where(a + lo * (b + lo * c) < 0.0, lo, roots)
