"""Rolling elliptical cylinder: J(θ), τ_p(θ), τ_f(θ, θ̇), V(θ), energy, center position, integrator.

Every method accepts floats or numpy arrays (broadcast together). The equation of motion is

    J(θ) θ̈ = τ − τ_p(θ) − τ_f(θ, θ̇)

with h(θ) = √(a² sin²θ + b² cos²θ) the height of the center, V = m g h, τ_p = dV/dθ,
J = I + m |r|² (inertia about the contact point, r the center-to-contact vector) and
τ_f = ½ J'(θ) θ̇², which is the paper's expression written with α = a sin θ, β = b cos θ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

ArrayLike = float | np.ndarray


@dataclass(frozen=True)
class Bound:
    """A physical value's range, low ≤ value ≤ high in `unit` (high may be inf: no upper end), and why
    it ends there, which its error says in one line with the value. `off`: 0 is allowed too (the term
    switched off)."""

    low: float
    high: float
    unit: str
    why: str
    off: bool = False

    def check(self, name: str, value: object) -> float:
        """`value` as a float, or a ValueError naming `name`, the value, the range and its reason."""
        if not (
            isinstance(value, int | float | np.integer | np.floating)
            and not isinstance(value, bool)
            and math.isfinite(value)
            and (self.low <= value <= self.high or (self.off and value == 0))
        ):
            raise ValueError(self.message(name, value))
        return float(value)

    def message(self, name: str, value: object) -> str:
        unit = f" {self.unit}" if self.unit else ""
        sign = " in" if self.low < 0 else " >= 0" if self.low == 0 or self.off else " > 0"  # what its physics asks
        if self.high == math.inf:
            span = f"at least {self.low:g}"
        else:
            span = f"at most {self.high:g}" if self.low == 0 else f"from {self.low:g} to {self.high:g}"
        span = f"0 or {span}" if self.off else span
        return f"{name} must be a finite number{sign}{unit}: {span}{unit} ({self.why}), got {value!r}"


# The cylinder's ranges: generous for this field (the paper's is m 20 g, a 34 mm, b 26 mm), and far
# from where the terms' products (m a² b² (a² − b²) in τ_f) leave a double's range.
MASS = Bound(1e-6, 10.0, "kg", "a 1 mg micro-robot to a 10 kg bench rig")
LENGTH = Bound(1e-4, 1.0, "m", "a semi-axis of 0.1 mm, a micro-robot, to 1 m, a bench rig")
GRAVITY = Bound(0.0, 100.0, "m/s^2", "from free fall to ten Earth gravities: a centrifuge; Jupiter's is 24.8")
# h(θ) turns from b to a within about b/a rad, which the 1 ms physics step must follow at the speeds a
# control step of full torque may give (≤ 100 rad/s, analytic.plant: 0.1 rad a step); and ∫h's series
# needs ~200 terms at 10:1. Flatter is a plate, not a rolling cylinder.
MAX_ASPECT = 10.0


def _trig(theta: ArrayLike):
    """math for scalars (about 10x faster than numpy on a float), numpy for arrays."""
    return math if isinstance(theta, float | int) else np


@dataclass(frozen=True)
class EllipticCylinder:
    """A solid elliptical cylinder of mass `mass` [kg] and semi-axes a ≥ b [m] on a level plane.

    g is the gravitational acceleration [m/s²]. The moment of inertia about the cylinder axis is
    I = m (a² + b²) / 4 (uniform density).
    """

    mass: float
    a: float
    b: float
    g: float = 9.81
    _fourier: np.ndarray = field(init=False, repr=False, compare=False)
    _series: tuple = field(init=False, repr=False, compare=False)  # ∫h's k and weights c_k / 2k, made once
    _k: tuple = field(init=False, repr=False, compare=False)  # constants of the right-hand side

    def __post_init__(self) -> None:
        for name, bound in (("mass", MASS), ("a", LENGTH), ("b", LENGTH), ("g", GRAVITY)):
            object.__setattr__(self, name, bound.check(name, getattr(self, name)))
        a, b = self.a, self.b
        if a < b:
            raise ValueError(f"a (semi-major axis) must be >= b (θ = 0 rests on the minor axis), got a={a} < b={b}")
        if a > MAX_ASPECT * b * (1.0 + 1e-12):  # a = 10 b as typed, whatever its rounding
            raise ValueError(
                f"a/b must be at most {MAX_ASPECT:g} (a flatter ellipse is a plate, whose shape 1 ms steps do not "
                f"follow), got a/b = {a / b:.4g} (a={a}, b={b})"
            )
        fourier = self._height_fourier_coefficients()
        orders = np.arange(1, len(fourier))
        object.__setattr__(self, "_fourier", fourier)
        object.__setattr__(self, "_series", (orders, fourier[1:] / (2.0 * orders)))
        a2, b2, m = self.a**2, self.b**2, self.mass
        k = (a2, b2, m * a2, m * b2, m * self.g * (a2 - b2), m * a2 * b2 * (a2 - b2), self.inertia_center)
        object.__setattr__(self, "_k", k)

    # -- constants ---------------------------------------------------------------------------
    @property
    def inertia_center(self) -> float:
        """I = m (a² + b²) / 4, the moment of inertia about the cylinder axis [kg m²]."""
        return self.mass * (self.a * self.a + self.b * self.b) / 4.0

    # -- geometry ----------------------------------------------------------------------------
    def center_height(self, theta: ArrayLike) -> ArrayLike:
        """h(θ) = √(a² sin²θ + b² cos²θ): height of the center above the plane [m]."""
        t = _trig(theta)
        s, c = t.sin(theta), t.cos(theta)
        return (self.a**2 * s * s + self.b**2 * c * c) ** 0.5

    def center_height_slope(self, theta: ArrayLike) -> ArrayLike:
        """dh/dθ = (a² − b²) sin θ cos θ / h(θ) [m/rad]."""
        t = _trig(theta)
        s, c = t.sin(theta), t.cos(theta)
        return (self.a**2 - self.b**2) * s * c / self.center_height(theta)

    def rolled_distance(self, theta: ArrayLike, theta0: ArrayLike = 0.0) -> ArrayLike:
        """x(θ) − x(θ0) = ∫ h dθ from θ0 to θ: horizontal travel of the center without slip [m].

        h is even and π-periodic, so ∫h = c₀θ + Σ c_k sin(2kθ)/(2k) with c_k its cosine series,
        computed once by FFT; the series converges geometrically, like ((a − b)/(a + b))^k.
        """
        return self.height_integral(theta) - self.height_integral(theta0)

    def _height_fourier_coefficients(self) -> np.ndarray:
        q = (self.a - self.b) / (self.a + self.b)
        n_terms = 8 if q < 1e-12 else int(min(4096, max(8, math.ceil(math.log(1e-17) / math.log(q)))))
        n = 4 * n_terms
        h = self.center_height(np.arange(n) * math.pi / n)
        c = np.fft.rfft(h).real / n
        c[1:] *= 2.0
        return c[: n_terms + 1]

    def height_integral(self, theta: ArrayLike) -> ArrayLike:
        """∫ h dθ from 0 to θ [m] (see rolled_distance)."""
        theta = np.asarray(theta, dtype=float)
        k, weights = self._series
        series = np.sin(2.0 * np.multiply.outer(theta, k)) @ weights
        out = self._fourier[0] * theta + series
        return float(out) if out.ndim == 0 else out

    def center_velocity(self, theta: ArrayLike, omega: ArrayLike) -> tuple[ArrayLike, ArrayLike]:
        """(ẋ, ż) = (h θ̇, h' θ̇): velocity of the center when rolling without slip [m/s]."""
        return self.center_height(theta) * omega, self.center_height_slope(theta) * omega

    # -- dynamics ----------------------------------------------------------------------------
    def inertia(self, theta: ArrayLike) -> ArrayLike:
        """J(θ) = I + m (a²α² + b²β²)/(α² + β²), inertia about the contact point [kg m²]."""
        t = _trig(theta)
        s, c = t.sin(theta), t.cos(theta)
        a2s2, b2c2 = self.a**2 * s * s, self.b**2 * c * c
        return self.inertia_center + self.mass * (self.a**2 * a2s2 + self.b**2 * b2c2) / (a2s2 + b2c2)

    def potential_energy(self, theta: ArrayLike) -> ArrayLike:
        """V(θ) = m g h(θ) [J], zero when the center is on the plane."""
        return self.mass * self.g * self.center_height(theta)

    def speed_scale(self, tau_max: float) -> float:
        """|θ̇| [rad/s] at rest height with the energy of an upright plus π/2 rad of full torque
        `tau_max`: about the fastest an episode of any task gets."""
        surplus = self.potential_energy(math.pi / 2) - self.potential_energy(0.0) + tau_max * math.pi / 2
        return math.sqrt(2.0 * surplus / self.inertia(0.0))

    def potential_torque(self, theta: ArrayLike) -> ArrayLike:
        """τ_p(θ) = dV/dθ = m g (a/b − b/a) αβ / √(α² + β²) [N m]."""
        return self.mass * self.g * self.center_height_slope(theta)

    def fictitious_torque(self, theta: ArrayLike, omega: ArrayLike) -> ArrayLike:
        """τ_f(θ, θ̇) = m ab(a² − b²) αβ θ̇² / (α² + β²)² = ½ J'(θ) θ̇² [N m]."""
        t = _trig(theta)
        s, c = t.sin(theta), t.cos(theta)
        d = self.a**2 * s * s + self.b**2 * c * c
        a2, b2 = self.a**2, self.b**2
        return self.mass * a2 * b2 * (a2 - b2) * s * c * omega * omega / (d * d)

    def energy(self, theta: ArrayLike, omega: ArrayLike) -> ArrayLike:
        """E = ½ J(θ) θ̇² + V(θ) [J]."""
        return 0.5 * self.inertia(theta) * omega * omega + self.potential_energy(theta)

    def acceleration(self, theta: ArrayLike, omega: ArrayLike, tau: ArrayLike) -> ArrayLike:
        """θ̈ = (τ − τ_p − τ_f) / J [rad/s²]."""
        return self._rates(theta, omega, tau)[1]

    def _rates(self, theta: ArrayLike, omega: ArrayLike, tau: ArrayLike):
        """(θ̇, θ̈, ẋ): the whole right-hand side with one sin/cos and one sqrt (the hot path)."""
        t = math if isinstance(theta, float) else np
        s, c = t.sin(theta), t.cos(theta)
        a2, b2, ma2, mb2, k_p, k_f, i_c = self._k
        a2s2, b2c2 = a2 * s * s, b2 * c * c
        d = a2s2 + b2c2
        h = d**0.5
        sc = s * c
        inertia = i_c + (ma2 * a2s2 + mb2 * b2c2) / d
        return omega, (tau - k_p * sc / h - k_f * sc * omega * omega / (d * d)) / inertia, h * omega

    # -- integration -------------------------------------------------------------------------
    def advance(
        self,
        theta: ArrayLike,
        omega: ArrayLike,
        x: ArrayLike,
        tau: ArrayLike,
        duration: float = 0.01,
        substeps: int = 10,
    ) -> tuple[ArrayLike, ArrayLike, ArrayLike]:
        """Advance (θ, θ̇, x) by `duration` seconds under the held torque τ (zero-order hold).

        Classical RK4 with `substeps` equal steps (default 1 ms), vectorized over arrays. The
        error is about 1e-9 rad per second of motion at 1 ms (see tests/test_analytic.py).
        """
        dt = duration / substeps
        f = self._rates
        for _ in range(substeps):
            k1t, k1w, k1x = f(theta, omega, tau)
            k2t, k2w, k2x = f(theta + 0.5 * dt * k1t, omega + 0.5 * dt * k1w, tau)
            k3t, k3w, k3x = f(theta + 0.5 * dt * k2t, omega + 0.5 * dt * k2w, tau)
            k4t, k4w, k4x = f(theta + dt * k3t, omega + dt * k3w, tau)
            theta = theta + dt / 6.0 * (k1t + 2.0 * (k2t + k3t) + k4t)
            omega = omega + dt / 6.0 * (k1w + 2.0 * (k2w + k3w) + k4w)
            x = x + dt / 6.0 * (k1x + 2.0 * (k2x + k3x) + k4x)
        return theta, omega, x
