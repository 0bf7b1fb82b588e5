"""What a real sensor and a real cylinder do to the env's observation, as Gymnasium wrappers.

Every draw comes from the env's own generator (`np_random`, seeded by `reset(seed=...)`), so the
same seed gives the same episode; `info` keeps the true state, and the metrics are computed on it.

- `SensorNoise`: Gaussian noise on the measured θ (σθ rad) and θ̇ (σω rad/s), fresh every step.
- `Latency`: the observation of k control steps ago (Gymnasium's `DelayObservation`, with the first
  observation held until k have passed, instead of zeros: a zero θ_ref would be a wrong target).
- `AngleOnly`: the sensor gives θ and θ_ref only; θ̇ must be estimated.
- `RandomPlant`: at each reset, plant values drawn uniformly from ranges (mass, a, tau_max, viscous,
  ...), passed to the env as `reset(options={"parameters": ...})`.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import DelayObservation

from analytic import Plant


class SensorNoise(gym.ObservationWrapper):
    """Adds N(0, sigma_theta²) to θ and N(0, sigma_omega²) to θ̇ of each observation."""

    def __init__(self, env: gym.Env, sigma_theta: float, sigma_omega: float) -> None:
        for name, value in (("sigma_theta", sigma_theta), ("sigma_omega", sigma_omega)):
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        super().__init__(env)
        self.sigma = np.array([sigma_theta, sigma_omega, 0.0])

    def observation(self, observation: np.ndarray) -> np.ndarray:
        noise = self.np_random.normal(0.0, 1.0, 3) * self.sigma
        return (observation + noise).astype(observation.dtype)


class Latency(DelayObservation):
    """The observation `steps` control steps old (10 ms each); the first is held until then."""

    def __init__(self, env: gym.Env, steps: int) -> None:
        super().__init__(env, delay=steps)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        observation, info = self.env.reset(seed=seed, options=options)
        self.observation_queue.clear()
        self.observation_queue.extend([observation] * self.delay)
        return self.observation(observation), info


class AngleOnly(gym.ObservationWrapper):
    """Observations [θ, θ_ref] (float32): the angle sensor alone."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        big = np.finfo(np.float32).max
        self.observation_space = gym.spaces.Box(-big, big, shape=(2,), dtype=np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return observation[[0, 2]]


class RandomPlant(gym.Wrapper):
    """At each reset, every plant value in `ranges` ({name: (low, high)}, SI units) drawn uniformly
    from the env's generator; the others are the env's. Values a reset's own options name win."""

    def __init__(self, env: gym.Env, ranges: dict[str, tuple[float, float]]) -> None:
        unknown = set(ranges) - (set(Plant.names()) - {"actuation"})
        if unknown:
            raise ValueError(
                f"unknown parameters {sorted(unknown)}; valid: {sorted(set(Plant.names()) - {'actuation'})}"
            )
        for name, (low, high) in ranges.items():
            if not (np.isfinite(low) and np.isfinite(high) and low <= high):
                raise ValueError(f"the range of {name} must be finite with low <= high, got ({low}, {high})")
        super().__init__(env)
        self.ranges = dict(ranges)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:  # seed the env's generator first: the draw comes from it
            self.env.reset(seed=seed)
        drawn = {name: float(self.np_random.uniform(low, high)) for name, (low, high) in self.ranges.items()}
        options = dict(options or {})
        options["parameters"] = {**drawn, **options.get("parameters", {})}
        return self.env.reset(options=options)
