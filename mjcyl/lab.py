"""The bench every controller is scored for: the cylinder it is designed for (`NOMINAL`), the lab
set of cylinders and sensors it meets (`LAB`), and what counts as a success (`SUCCESS_BY`). Training,
the robustness study and the studies to come read them here, below all of them."""

from __future__ import annotations

from dataclasses import dataclass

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
