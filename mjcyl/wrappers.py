"""What a real sensor and a real cylinder do to the env's observation, as Gymnasium wrappers.

Every draw comes from the env's own generator (`np_random`, seeded by `reset(seed=...)`), so the
same seed gives the same episode; `info` keeps the true state, and the metrics are computed on it.
The sensor wrappers also put what they measured into `info["measured"]`, (θ, θ̇) in float64 (θ̇
None where it is not measured): that is what `mjcyl.rollout` gives the controllers, so every
controller acts on what the sensor gives (without a sensor wrapper: the true state, as before).

- `SensorNoise`: Gaussian noise on the measured θ (σθ rad) and θ̇ (σω rad/s), fresh every step.
- `Latency`: the observation of k control steps ago (Gymnasium's `DelayObservation`, with the first
  observation held until k have passed, instead of zeros: a zero θ_ref would be a wrong target).
- `AngleOnly`: the sensor gives θ and θ_ref only; θ̇ must be estimated.
- `BoundedObservation`: the observation as numbers in [−1, 1] (cos and sin of the error, the speed
  through tanh), for learners that want bounded inputs; outermost, over the sensor's reading.
- `RandomPlant`: at each reset, plant values drawn uniformly from ranges (mass, a, tau_max, viscous,
  ...), passed to the env as `reset(options={"parameters": ...})`.

Each records its arguments (`gymnasium.utils.RecordConstructorArgs`), so `gym.make(env.spec)` builds
the same stack again, and Gymnasium's `check_env` passes over any stack of them.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import RecordConstructorArgs
from gymnasium.wrappers import DelayObservation

from analytic import Plant


def measured(info: dict) -> tuple[float, float | None]:
    """What the sensor measured, (θ, θ̇): the sensor wrappers' reading, else the true state."""
    return info.get("measured", (info["theta"], info["omega"]))


class SensorNoise(gym.Wrapper, RecordConstructorArgs):
    """Adds N(0, sigma_theta²) to θ and N(0, sigma_omega²) to θ̇ of each observation."""

    def __init__(self, env: gym.Env, sigma_theta: float, sigma_omega: float) -> None:
        for name, value in (("sigma_theta", sigma_theta), ("sigma_omega", sigma_omega)):
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        RecordConstructorArgs.__init__(self, sigma_theta=sigma_theta, sigma_omega=sigma_omega)  # gym.make(spec)
        gym.Wrapper.__init__(self, env)
        self.sigma = (float(sigma_theta), float(sigma_omega))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        return self._measure(*self.env.reset(seed=seed, options=options))

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        return (*self._measure(observation, info)[:1], reward, terminated, truncated, info)

    def _measure(self, observation: np.ndarray, info: dict):
        noise = self.np_random.normal(0.0, 1.0, 2) * self.sigma
        theta, omega = measured(info)
        info["measured"] = (theta + noise[0], None if omega is None else omega + noise[1])
        observation = observation.copy()
        observation[:2] = (observation[:2] + noise).astype(observation.dtype)
        return observation, info


MAX_LATENCY = 100  # control steps: a reading 1 s old is no sensor for a swing-up of 0.7 s


class Latency(DelayObservation):
    """The observation `steps` control steps old (10 ms each); the first is held until then."""

    def __init__(self, env: gym.Env, steps: int) -> None:
        if not (isinstance(steps, int | np.integer) and not isinstance(steps, bool) and 0 <= steps <= MAX_LATENCY):
            raise ValueError(
                f"latency must be an integer from 0 to {MAX_LATENCY} control steps of 10 ms (a reading a second "
                f"old is no sensor for a swing-up of 0.7 s), got {steps!r}"
            )
        RecordConstructorArgs.__init__(self, steps=steps)  # first: DelayObservation would record `delay`
        super().__init__(env, delay=int(steps))
        self._readings: deque = deque()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        observation, info = self.env.reset(seed=seed, options=options)
        self.observation_queue.clear()
        self.observation_queue.extend(observation.copy() for _ in range(self.delay))  # each step its own array
        self._readings.clear()
        self._readings.extend([measured(info)] * self.delay)
        return self.observation(observation), self._delay_reading(info)

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        return self.observation(observation), reward, terminated, truncated, self._delay_reading(info)

    def _delay_reading(self, info: dict) -> dict:
        self._readings.append(measured(info))
        info["measured"] = self._readings.popleft()
        return info


class AngleOnly(gym.ObservationWrapper, RecordConstructorArgs):
    """Observations [θ, θ_ref] (float32): the angle sensor alone."""

    def __init__(self, env: gym.Env) -> None:
        RecordConstructorArgs.__init__(self)
        gym.ObservationWrapper.__init__(self, env)
        big = np.finfo(np.float32).max
        self.observation_space = gym.spaces.Box(-big, big, shape=(2,), dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        observation, info = self.env.reset(seed=seed, options=options)
        return self.observation(observation), self._angle(info)

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        return self.observation(observation), reward, terminated, truncated, self._angle(info)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return observation[[0, 2]]

    @staticmethod
    def _angle(info: dict) -> dict:
        info["measured"] = (measured(info)[0], None)
        return info


class BoundedObservation(gym.ObservationWrapper, RecordConstructorArgs):
    """Observations in [−1, 1] (float32): [cos e, sin e, tanh(θ̇ / speed_scale)] with e = θ − θ_ref
    (over AngleOnly: [cos e, sin e]). The error is wrapped: turns are not seen, so θ_ref and θ_ref + 2π
    look alike, though the reward tells them apart; the tasks' targets lie within a turn of their
    starts. `speed_scale` [rad/s] defaults to the plant's (EllipticCylinder.speed_scale: about the
    fastest an episode gets), where tanh is 0.76."""

    def __init__(self, env: gym.Env, speed_scale: float | None = None) -> None:
        if speed_scale is not None and not (np.isfinite(speed_scale) and speed_scale > 0):
            raise ValueError(f"speed_scale must be a finite number > 0 rad/s, got {speed_scale!r}")
        RecordConstructorArgs.__init__(self, speed_scale=speed_scale)
        gym.ObservationWrapper.__init__(self, env)
        shape = env.observation_space.shape or ()
        size = shape[0] if len(shape) == 1 else 0
        if size not in (2, 3):
            raise ValueError(f"BoundedObservation reads [θ, θ̇, θ_ref] or [θ, θ_ref]; this env gives {size} numbers")
        plant = env.get_wrapper_attr("plant")
        self.speed_scale = float(speed_scale or plant.cylinder.speed_scale(plant.tau_max))
        self.observation_space = gym.spaces.Box(-1.0, 1.0, shape=(size,), dtype=np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        e = float(observation[0]) - float(observation[-1])
        bounded = [np.cos(e), np.sin(e)] + (
            [np.tanh(observation[1] / self.speed_scale)] if observation.size == 3 else []
        )
        return np.array(bounded, dtype=np.float32)


class RandomPlant(gym.Wrapper, RecordConstructorArgs):
    """At each reset, every plant value in `ranges` ({name: (low, high)}, SI units) drawn uniformly
    from the env's generator; the others are the env's. Values a reset's own options name win."""

    def __init__(self, env: gym.Env, ranges: dict[str, tuple[float, float]]) -> None:
        checked = check_ranges(ranges, env.get_wrapper_attr("base_plant"))
        RecordConstructorArgs.__init__(self, ranges=checked)
        gym.Wrapper.__init__(self, env)
        self.ranges = dict(checked)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:  # seed the env's generator first: the draw comes from it
            self.env.reset(seed=seed)
        drawn = {name: float(self.np_random.uniform(low, high)) for name, (low, high) in self.ranges.items()}
        options = dict(options or {})
        options["parameters"] = {**drawn, **options.get("parameters", {})}
        return self.env.reset(options=options)


def check_ranges(ranges: dict[str, tuple[float, float]], plant: Plant) -> dict[str, tuple[float, float]]:
    """Ranges of plant values, {name: (low, high)}: known names, finite low <= high, and the plant
    valid at both ends (so every draw between them is)."""
    valid = set(Plant.names()) - {"actuation"}
    unknown = set(ranges) - valid
    if unknown:
        raise ValueError(f"unknown parameters {sorted(unknown)}; valid: {sorted(valid)}")
    for name, (low, high) in ranges.items():
        if not (np.isfinite(low) and np.isfinite(high) and low <= high):
            raise ValueError(f"the range of {name} must be finite with low <= high, got ({low}, {high})")
    for end in (0, 1):
        plant.replace(**{name: bounds[end] for name, bounds in ranges.items()})  # raises what is out of range
    return {name: (float(low), float(high)) for name, (low, high) in ranges.items()}


def sensed(env: gym.Env, sensor_noise: tuple[float, float] | None = None, latency: int = 0) -> gym.Env:
    """The env seen through a sensor: noise on each reading (σθ rad, σω rad/s), then `latency` steps late."""
    if sensor_noise is not None and any(sensor_noise):
        env = SensorNoise(env, *sensor_noise)
    return Latency(env, latency) if latency else env
