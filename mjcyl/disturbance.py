"""What a real actuator does to the torque it is asked for, the same on both backends: a response
factor, Gaussian noise, and Gaussian pulses (RealAIGym's torque perturbations).

The env asks for τ (its one saturation, ±τ_max), and the actuator gives over control step k

    τ_applied(k) = clip(response · τ + n(k) + p(k), −τ_max, τ_max)

- response: the torque given per torque asked (a coil's or a motor's gain error);
- n(k) ~ N(0, noise²) [N m], drawn afresh for each control step;
- p(k): the mean over step k of a sum of pulses A_j exp(−(t − μ_j)² / (2 σ_j²)), drawn at reset:
  `pulses` of them, centres μ_j at least PULSE_SPACING apart within the episode, widths σ_j in
  PULSE_WIDTH, sizes |A_j| in PULSE_SIZE × τ_max with either sign (RealAIGym draws 3 pulses 1 s
  apart, σ 10–50 ms, as here; its sizes are up to the full limit, ours up to half of it). The mean
  over a step keeps each pulse's impulse exactly, whatever its width beside the 10 ms step.

The actuator's limit holds whatever perturbs it: these are the actuator's own errors (a field
source's ripple and gain), not pushes from outside. Every draw comes from the env's generator, so a
seed gives the same episode. The env's `tau` stays what was asked; `tau_applied` is what was given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from analytic.cylinder import Bound

PULSE_SPACING = 1.0  # s: the least time between two pulses' centres (RealAIGym's)
PULSE_WIDTH = (0.01, 0.05)  # s: a pulse's σ, drawn uniformly (RealAIGym's)
PULSE_SIZE = (0.1, 0.5)  # × τ_max: a pulse's |A|, drawn uniformly, its sign by a coin
MAX_PULSES = 10  # an episode's pulses, at most

RESPONSE = Bound(0.0, 10.0, "", "the torque given per torque asked: 0 (a dead actuator) to ten times it")
NOISE = Bound(0.0, 10.0, "N m", "the noise's σ, up to a bench motor's whole torque")


@dataclass(frozen=True)
class Disturbance:
    """The actuator's errors (module doc): its response factor, its noise σ [N m] and how many
    pulses an episode has."""

    response: float = 1.0
    noise: float = 0.0
    pulses: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "response", RESPONSE.check("response", self.response))
        object.__setattr__(self, "noise", NOISE.check("noise", self.noise))
        if not (isinstance(self.pulses, int) and not isinstance(self.pulses, bool) and 0 <= self.pulses <= MAX_PULSES):
            raise ValueError(f"pulses must be an integer from 0 to {MAX_PULSES}, got {self.pulses!r}")

    def offsets(self, rng: np.random.Generator, steps: int, dt: float, tau_max: float) -> np.ndarray:
        """n(k) + p(k) for the k = 0 … steps − 1 control steps of an episode [N m]."""
        noise = rng.normal(0.0, self.noise, steps) if self.noise else np.zeros(steps)
        if not self.pulses:
            return noise
        centres, widths, sizes = draw_pulses(rng, self.pulses, steps * dt, tau_max)
        return noise + pulse_means(centres, widths, sizes, steps, dt)

    def applied(self, tau: float, offset: float, tau_max: float) -> float:
        """The torque the actuator gives for τ asked, with this step's offset [N m]."""
        return min(tau_max, max(-tau_max, self.response * tau + offset))


def draw_pulses(
    rng: np.random.Generator, n: int, duration: float, tau_max: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n pulses' centres [s] (in [0, duration], PULSE_SPACING apart where the episode has room, drawn
    again until they are), widths σ [s] and signed sizes [N m]."""
    spacing = min(PULSE_SPACING, duration / (2 * n))
    while True:
        centres = np.sort(rng.uniform(0.0, duration, n))
        if n < 2 or np.min(np.diff(centres)) >= spacing:
            break
    widths = rng.uniform(*PULSE_WIDTH, n)
    sizes = rng.uniform(*PULSE_SIZE, n) * tau_max * rng.choice((-1.0, 1.0), n)
    return centres, widths, sizes


def pulse_means(centres: np.ndarray, widths: np.ndarray, sizes: np.ndarray, steps: int, dt: float) -> np.ndarray:
    """The mean over each control step [k dt, (k+1) dt) of Σ_j A_j exp(−(t − μ_j)² / (2 σ_j²)):
    A_j σ_j √(π/2) (erf(z₁) − erf(z₀)) / dt, z = (t − μ_j) / (√2 σ_j)."""
    edges = dt * np.arange(steps + 1)
    total = np.zeros(steps)
    for centre, width, size in zip(centres, widths, sizes, strict=True):
        z = (edges - centre) / (math.sqrt(2.0) * width)
        erf = np.array([math.erf(v) for v in z])
        total += size * width * math.sqrt(math.pi / 2.0) * np.diff(erf) / dt
    return total
