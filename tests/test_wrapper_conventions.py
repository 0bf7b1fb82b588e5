"""Gymnasium's conventions for the project's wrappers, as its own checker sees them (issue 28 §1): each
wrapper and a stack of them pass check_env with every check on, and gym.make(env.spec) rebuilds them."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mjcyl
from mjcyl.wrappers import AngleOnly, Latency, RandomPlant, SensorNoise

WRAPPERS = {
    "noise": lambda env: SensorNoise(env, 2e-3, 0.05),
    "angle only": AngleOnly,
    "random plant": lambda env: RandomPlant(env, {"mass": (0.015, 0.025), "viscous": (0.0, 3e-5)}),
    "latency 1": lambda env: Latency(env, 1),
    "latency 2": lambda env: Latency(env, 2),
    "stack": lambda env: Latency(AngleOnly(SensorNoise(RandomPlant(env, {"a": (0.028, 0.036)}), 2e-3, 0.05)), 2),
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
