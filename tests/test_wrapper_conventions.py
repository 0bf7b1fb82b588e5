"""Gymnasium's conventions for the project's wrappers, as its own checker sees them (issue 28 §1): each
wrapper and a stack of them pass check_env with every check on, and gym.make(env.spec) rebuilds them."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mjcyl
from mjcyl.wrappers import AngleOnly, BoundedObservation, Latency, RandomPlant, SensorNoise

WRAPPERS = {
    "noise": lambda env: SensorNoise(env, 2e-3, 0.05),
    "angle only": AngleOnly,
    "random plant": lambda env: RandomPlant(env, {"mass": (0.015, 0.025), "viscous": (0.0, 3e-5)}),
    "latency 1": lambda env: Latency(env, 1),
    "latency 2": lambda env: Latency(env, 2),
    "stack": lambda env: Latency(AngleOnly(SensorNoise(RandomPlant(env, {"a": (0.028, 0.036)}), 2e-3, 0.05)), 2),
    "bounded": BoundedObservation,
    "bounded stack": lambda env: BoundedObservation(Latency(SensorNoise(env, 2e-3, 0.05), 1), speed_scale=10.0),
}


def chain(env: gym.Env) -> list[type]:
    types = []
    while isinstance(env, gym.Wrapper):
        types.append(type(env))
        env = env.env
    return [*types, type(env)]


@pytest.mark.parametrize("wrapper", WRAPPERS)
@pytest.mark.parametrize("action_type", ["discrete", "continuous"])
@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_each_wrapper_passes_check_env_and_rebuilds_from_its_spec(backend, action_type, wrapper):
    env = WRAPPERS[wrapper](
        gym.make(mjcyl.ENV_ID, task="h2v", backend=backend, action_type=action_type, width=64, height=48)
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any checker warning fails, but the one that a wrapped env is checked
        warnings.filterwarnings("ignore", message=".*is different from the unwrapped version")
        check_env(env, skip_render_check=False, skip_close_check=False)
    again = gym.make(env.spec)
    assert chain(again) == chain(env)
    actions = [env.action_space.sample() for _ in range(5)]
    for target in (env, again):
        target.action_space.seed(0)
    first, second = env.reset(seed=4)[0], again.reset(seed=4)[0]
    np.testing.assert_array_equal(first, second)
    for action in actions:
        one, other = env.step(action), again.step(action)
        np.testing.assert_array_equal(one[0], other[0])
        assert one[1:4] == other[1:4]


def test_the_bounded_observation_is_the_error_on_the_circle_and_the_speed_through_tanh():
    """By hand: θ = θ_ref + 3π/2 (three quarters of a turn past the target) at 8 rad/s is
    (cos, sin) = (0, −1) and tanh(8 / the plant's speed scale, 16.64 rad/s for the default cylinder)."""
    import math

    env = BoundedObservation(gym.make(mjcyl.ENV_ID, task="h2v", backend="analytic"))
    obs, _ = env.reset(options={"theta0": math.pi / 2 + 3 * math.pi / 2, "omega0": 8.0})
    np.testing.assert_allclose(obs, [0.0, -1.0, math.tanh(8.0 / 16.641)], atol=1e-5)
    assert env.observation_space.contains(obs) and BoundedObservation(AngleOnly(env.env)).observation_space.shape == (
        2,
    )
