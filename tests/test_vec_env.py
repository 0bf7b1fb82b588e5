"""AnalyticVecEnv: the same transitions as the env's analytic backend, SB3's time-limit contract, starts."""

import math

import numpy as np
import pytest

from analytic import EllipticCylinder
from mjcyl.env import EllipticCylinderEnv
from mjcyl.tasks import TASKS
from mjcyl.vec_env import AnalyticVecEnv, Starts


@pytest.mark.parametrize("task", sorted(TASKS))
@pytest.mark.parametrize("reward", ["normalized", "basic", "ise"])
def test_each_copy_steps_like_the_analytic_env(task, reward):
    rng = np.random.default_rng(1)
    actions = rng.integers(0, 3, size=(200, 4))
    venv = AnalyticVecEnv(4, task, reward=reward)
    obs = venv.reset()
    envs = [EllipticCylinderEnv(task=task, backend="analytic", reward=reward) for _ in range(4)]
    single = np.array([env.reset()[0] for env in envs])
    np.testing.assert_array_equal(obs, single)
    for step in actions:
        obs, rewards, dones, _ = venv.step(step)
        results = [env.step(int(a)) for env, a in zip(envs, step, strict=True)]
        np.testing.assert_allclose(obs, np.array([r[0] for r in results]), rtol=0, atol=1e-6)
        np.testing.assert_allclose(rewards, [r[1] for r in results], rtol=1e-6, atol=1e-6)
        assert not dones.any()


def test_time_limit_is_a_truncation_that_bootstraps_and_restarts():
    venv = AnalyticVecEnv(3, "h2v", episode_steps=5)
    venv.reset()
    for _ in range(4):
        _, _, dones, infos = venv.step(np.full(3, 2))
        assert not dones.any() and infos == [{}, {}, {}]
    obs, _, dones, infos = venv.step(np.full(3, 2))
    assert dones.all()
    for info in infos:
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"][0] > 0.0  # pushed forward from θ0 = 0 for 5 steps
    np.testing.assert_array_equal(obs[:, :2], 0.0)  # restarted at the task's start, at rest


def test_exploring_starts_cover_the_region_within_the_energy_bound():
    cylinder = EllipticCylinder(0.020, 0.034, 0.026)
    e_max = cylinder.potential_energy(math.pi / 2) + 1e-3 * math.pi / 2
    starts = Starts(-0.3, math.pi / 2 + 0.3, e_max, p_task=0.25)
    venv = AnalyticVecEnv(4000, "h2v", starts=starts)
    venv.seed(3)
    obs = venv.reset()
    theta, omega = obs[:, 0].astype(float), obs[:, 1].astype(float)
    at_task = (theta == 0.0) & (omega == 0.0)
    assert 0.2 < at_task.mean() < 0.3
    assert theta.min() >= -0.3 - 1e-6 and theta.max() <= math.pi / 2 + 0.3 + 1e-6
    assert np.all(cylinder.energy(theta, omega) <= e_max * (1 + 1e-6))
    assert np.abs(omega).max() > 0.8 * math.sqrt(2 * (e_max - cylinder.potential_energy(0.0)) / cylinder.inertia(0.0))
    venv.seed(3)
    np.testing.assert_array_equal(venv.reset(), obs)  # the seed fixes the starts


def test_bad_input_raises():
    with pytest.raises(ValueError, match="n_envs must be a positive int"):
        AnalyticVecEnv(0)
    with pytest.raises(ValueError, match="unknown reward"):
        AnalyticVecEnv(2, reward="dense")
    venv = AnalyticVecEnv(2)
    venv.reset()
    with pytest.raises(ValueError, match="invalid actions"):
        venv.step(np.array([0, 3]))
    with pytest.raises(NotImplementedError, match="shared by all its envs"):
        venv.set_attr("reward_scale", 0.5, indices=[0])
    venv.set_attr("reward_scale", 0.5)
    assert venv.get_attr("reward_scale") == [0.5, 0.5]
