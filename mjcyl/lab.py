"""The bench every controller is scored for: the cylinder it is designed for (`NOMINAL`), the lab
set of cylinders and sensors it meets (`LAB`, and a fresh draw `FRESH_LAB`), the random-target set
(`TARGETS`: any cylinder, start and target), and what counts as a success (`SUCCESS_BY`). Training,
the robustness study and the studies to come read them here, below all of them."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from analytic import Plant

NOMINAL = Plant()  # what every controller is designed for: the paper's ideal cylinder
SUCCESS_BY = 3.0  # s: a success has settled within mjcyl.metrics.SETTLE_BAND by then, and stays to the end


@dataclass(frozen=True)
class LabSet:
    """The lab set: `n` cylinders drawn once (uniformly, from `seed`), each with the lab's sensor
    (noise σθ, σω; `latency` control steps) and actuator lag."""

    n: int = 100
    seed: int = 16
    ranges: tuple[tuple[str, float, float], ...] = (
        ("mass", 0.015, 0.025),
        ("a", 0.028, 0.036),
        ("tau_max", 0.8e-3, 1.2e-3),
        ("viscous", 0.0, 3e-5),
        ("rolling_resistance", 0.0, 2e-4),
    )
    sensor_noise: tuple[float, float] = (2e-3, 0.05)
    latency: int = 1
    actuator_lag: float = 0.005

    def cylinders(self) -> list[dict[str, float]]:
        """The n cylinders' plant values (the same every time: the draw is seeded)."""
        rng = np.random.default_rng(self.seed)
        drawn = {name: rng.uniform(low, high, self.n) for name, low, high in self.ranges}
        return [{name: float(values[i]) for name, values in drawn.items()} for i in range(self.n)]


LAB = LabSet()


# The bench's "any cylinder" (issue 31): the lab set's ranges with the minor axis, the friction down to
# where slipping is a real constraint, and the actuator's lag from none to 10 ms.
BENCH_RANGES: tuple[tuple[str, float, float], ...] = (
    *LAB.ranges,
    ("b", 0.022, 0.026),
    ("friction", 0.5, 1.0),
    ("actuator_lag", 0.0, 0.010),
)
# A second draw of 100 from the lab set's ranges and the minor axis, with another seed: what a controller
# tuned on LAB's 100 (as the robust DQN's best.zip was picked on) meets for the first time.
FRESH_LAB = LabSet(seed=31, ranges=(*LAB.ranges, ("b", 0.022, 0.026)))


class Triple(NamedTuple):
    """One random-target case: the cylinder's plant values, the start (θ0 rad, ω0 rad/s) and θ_ref."""

    cylinder: dict[str, float]
    theta0: float
    omega0: float
    theta_ref: float


@dataclass(frozen=True)
class RandomTargets:
    """`n` (cylinder, start, target) triples, drawn once from `seed`: a cylinder from `ranges`; θ0
    uniform on [0, π) (the cylinder is the same turned by π); half the starts at rest, the others
    moving at ω0 uniform on ±`omega_max`; θ_ref an equilibrium kπ/2 (k even: lying on its minor axis,
    stable; odd: on its major axis, upright) drawn uniformly from those within `reach` of θ0, at least
    0.1 rad off it. The lab's sensor and, from `ranges`, each cylinder's own actuator lag."""

    n: int = 200
    seed: int = 41
    ranges: tuple[tuple[str, float, float], ...] = BENCH_RANGES
    reach: float = 2 * math.pi  # rad: targets up to a revolution away (issue 31)
    omega_max: float = 6.0  # rad/s: chosen, a quarter of the nominal cylinder's hop speed (22 rad/s)
    sensor_noise: tuple[float, float] = LAB.sensor_noise
    latency: int = LAB.latency

    def triples(self) -> list[Triple]:
        rng = np.random.default_rng(self.seed)
        drawn = {name: rng.uniform(low, high, self.n) for name, low, high in self.ranges}
        theta0, omega0, theta_ref = self.draw(rng, self.n)
        return [
            Triple(
                {name: float(v[i]) for name, v in drawn.items()},
                float(theta0[i]),
                float(omega0[i]),
                float(theta_ref[i]),
            )
            for i in range(self.n)
        ]

    def draw(self, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """n starts and targets (θ0, ω0, θ_ref) as the triples' are drawn (a training env's episodes too)."""
        theta0 = rng.uniform(0.0, math.pi, n)
        omega0 = np.where(rng.random(n) < 0.5, 0.0, rng.uniform(-self.omega_max, self.omega_max, n))
        pick = rng.random(n)
        quarter = 0.5 * math.pi
        theta_ref = np.empty(n)
        for i in range(n):
            lo, hi = math.ceil((theta0[i] - self.reach) / quarter), math.floor((theta0[i] + self.reach) / quarter)
            ks = [k for k in range(lo, hi + 1) if abs(k * quarter - theta0[i]) >= 0.1]
            theta_ref[i] = ks[min(int(pick[i] * len(ks)), len(ks) - 1)] * quarter
        return theta0, omega0, theta_ref


TARGETS = RandomTargets()
