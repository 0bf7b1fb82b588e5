"""AnalyticVectorEnv / AnalyticVecEnv: the same transitions as the env's analytic backend (per-env
cylinders, both action types), the sensor's noise and latency, SB3's time-limit contract, starts, make_vec."""

import math
import os

import gymnasium as gym
import numpy as np
import pytest

from analytic import EllipticCylinder
from mjcyl import ENV_ID
from mjcyl.env import EllipticCylinderEnv
from mjcyl.lab import RandomTargets
from mjcyl.tasks import TASKS
from mjcyl.vec_env import NOISE_FREE, AnalyticVecEnv, AnalyticVectorEnv, Starts
from mjcyl.vec_mujoco import MujocoVectorEnv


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
    with pytest.raises(ValueError, match="give latency >= 1 too"):
        AnalyticVecEnv(2, latency_mix=True)
    venv = AnalyticVecEnv(2)
    venv.reset()
    with pytest.raises(ValueError, match="invalid actions"):
        venv.step(np.array([0, 3]))
    with pytest.raises(NotImplementedError, match="shared by all its envs"):
        venv.set_attr("reward_scale", 0.5, indices=[0])
    venv.set_attr("reward_scale", 0.5)
    assert venv.get_attr("reward_scale") == [0.5, 0.5]


def test_random_targets_each_env_steps_like_an_env_built_for_its_start_and_target():
    """With `targets`, each env's episode starts and aims where the set's draw says: env i against a
    single env with that start, target and the rewards' quarter-turn span (its θ0 a quarter turn off
    the target, its start given at reset), action for action; a time limit draws anew."""
    targets = RandomTargets(omega_max=4.0)
    venv = AnalyticVectorEnv(64, "h2v", targets=targets, episode_steps=60, action_type="continuous")
    obs, info = venv.reset(seed=9)
    theta0, omega0, theta_ref = targets.draw(np.random.default_rng(9), 64)  # the env's generator, seeded so
    np.testing.assert_array_equal(info["theta"], theta0)
    np.testing.assert_array_equal(info["omega"], omega0)
    np.testing.assert_array_equal(obs[:, 2], theta_ref.astype(np.float32))
    assert len(set(np.round(theta_ref / (np.pi / 2)))) > 6 and (omega0 == 0).any() and (omega0 != 0).any()
    envs = []
    for i in range(64):
        env = EllipticCylinderEnv(
            task="h2v",
            backend="analytic",
            action_type="continuous",
            theta0=theta_ref[i] - np.pi / 2,
            theta_ref=theta_ref[i],
            episode_steps=60,
        )
        env.reset(options={"theta0": theta0[i], "omega0": omega0[i]})
        envs.append(env)
    actions = np.random.default_rng(4).uniform(-1, 1, size=(59, 64))
    for step in actions:
        obs, reward, _, _, info = venv.step(step)
        single = [env.step(np.array([a]))[:2] for env, a in zip(envs, step, strict=True)]
        np.testing.assert_allclose(obs[:, :2], [o[:2] for o, _ in single], atol=1e-5)
        np.testing.assert_allclose(reward, [r for _, r in single], rtol=1e-9)
    obs, _, _, truncated, info = venv.step(np.zeros(64))
    assert truncated.all() and not np.array_equal(obs[:, 2], theta_ref.astype(np.float32))  # new targets
    with pytest.raises(ValueError, match="give starts or targets, not both"):
        AnalyticVectorEnv(2, targets=targets, starts=Starts(0.0, 1.0, 1e-3))


LAB_RANGES = {"mass": (0.015, 0.025), "a": (0.028, 0.036), "tau_max": (0.8e-3, 1.2e-3), "viscous": (0.0, 3e-5)}


@pytest.mark.parametrize(
    "extra",
    [
        {},
        {"rolling_resistance": (0.0, 2e-4), "actuator_lag": (0.0, 0.02)},
        {"magnet_angle": (-0.5, 0.5)},
        {"tau_rate_max": (0.02, 0.2)},
    ],
    ids=["lab", "rolling+lag", "field", "slew"],
)
def test_each_env_steps_like_an_env_built_for_its_drawn_cylinder(extra):
    """Per-env plants: env i of the vector, with the values it drew, against a single env made with them."""
    field = "magnet_angle" in extra
    ranges = {**LAB_RANGES, **extra}
    venv = AnalyticVectorEnv(6, "h2v", ranges=ranges, episode_steps=400, actuation="field" if field else "torque")
    venv.reset(seed=5)
    plants = list(venv.plants)
    assert len({p.mass for p in plants}) == 6  # drawn, one each
    for name, (low, high) in ranges.items():
        assert all(low <= getattr(p, name) <= high for p in plants)
    envs = [EllipticCylinderEnv(task="h2v", backend="analytic", plant=p) for p in plants]
    for env in envs:
        env.reset()
    actions = np.random.default_rng(2).integers(0, 3, size=(150, 6))
    worst = 0.0
    for step in actions:
        _, _, _, _, info = venv.step(step)
        single = [env.step(int(a))[4] for env, a in zip(envs, step, strict=True)]
        truth = np.array([[i["theta"], i["omega"]] for i in single])
        worst = max(worst, np.abs(np.stack([info["theta"], info["omega"]], axis=1) - truth).max())
    assert worst < 1e-10, worst


@pytest.mark.slow
def test_sensor_noise_is_seeded_and_has_its_sigma_latency_shifts_by_k_steps():
    sigma, k = (2e-3, 0.05), 3
    actions = np.random.default_rng(0).integers(0, 3, size=(300, 64))

    def run(seed, **sensor):
        venv = AnalyticVectorEnv(64, "v2v", **sensor)
        obs, info = venv.reset(seed=seed)
        seen, true = [obs[:, :2]], [np.stack([info["theta"], info["omega"]], axis=1)]
        for step in actions:
            obs, _, _, _, info = venv.step(step)
            seen.append(obs[:, :2])
            true.append(np.stack([info["theta"], info["omega"]], axis=1))
        return np.array(seen, dtype=float), np.array(true)

    seen, true = run(1, sensor_noise=sigma)
    again, _ = run(1, sensor_noise=sigma)
    other, _ = run(2, sensor_noise=sigma)
    np.testing.assert_array_equal(seen, again)
    assert not np.array_equal(seen, other)
    error = seen - true
    for j in (0, 1):
        assert abs(error[..., j].std() / sigma[j] - 1) < 0.03 and abs(error[..., j].mean()) < 0.03 * sigma[j]
    late, true = run(1, latency=k)
    np.testing.assert_array_equal(late[k:], true[:-k].astype(np.float32))  # exactly k steps old
    np.testing.assert_array_equal(late[:k], np.broadcast_to(true[0].astype(np.float32), late[:k].shape))
    mixed, true = run(1, latency=k, latency_mix=True)  # no episode ends in 300 steps: one lag per env
    np.testing.assert_array_equal(true, run(1)[1])  # the draw of lags leaves the plant's trajectory alone
    lags = []
    for i in range(64):  # each env's readings are exactly some lag in 0…k old, the first held until then
        lag = next(d for d in range(k + 1) if np.array_equal(mixed[d:, i], true[: len(true) - d, i].astype(np.float32)))
        np.testing.assert_array_equal(mixed[:lag, i], np.broadcast_to(true[0, i].astype(np.float32), (lag, 2)))
        lags.append(lag)
    assert set(lags) == set(range(k + 1))  # every lag occurs among 64 envs


def test_noise_mix_gives_a_share_of_episodes_a_perfect_sensor():
    """With noise_mix, NOISE_FREE of the episodes read the true state exactly; the others read it with
    noise of every size up to sensor_noise (by the readings against the true state, 20 steps of 4000 envs)."""
    sigma = (2e-3, 0.05)
    venv = AnalyticVectorEnv(4000, "v2v", sensor_noise=sigma, noise_mix=True)
    obs, info = venv.reset(seed=0)
    errors = [obs[:, 0] - info["theta"].astype(np.float32)]
    for _ in range(20):
        obs, _, _, _, info = venv.step(np.ones(4000, dtype=int))
        errors.append(obs[:, 0] - info["theta"].astype(np.float32))
    spread = np.std(errors, axis=0) / sigma[0]  # each env's σ over its 21 readings, in sensor_noise's
    exact = np.all(np.array(errors) == 0.0, axis=0)
    assert abs(exact.mean() - NOISE_FREE) < 0.025, exact.mean()
    assert spread[~exact].min() < 0.1 and 0.8 < spread[~exact].max() < 1.6  # from nearly none to the full σ


@pytest.mark.parametrize("actuation", ["torque", "field"])
def test_continuous_actions_step_like_the_env(actuation):
    venv = AnalyticVectorEnv(3, "h2v", action_type="continuous", actuation=actuation, actuator_lag=0.005)
    venv.reset(seed=0)
    envs = [
        EllipticCylinderEnv(
            task="h2v", backend="analytic", action_type="continuous", actuation=actuation, actuator_lag=0.005
        )
        for _ in range(3)
    ]
    for env in envs:
        env.reset()
    high = venv.single_action_space.high[0]
    actions = np.random.default_rng(3).uniform(-1.3 * high, 1.3 * high, size=(100, 3, 1))  # some saturate
    for step in actions:
        _, rewards, _, _, info = venv.step(step)
        single = [env.step(a.astype(np.float32)) for env, a in zip(envs, step, strict=True)]
        np.testing.assert_allclose(info["theta"], [s[4]["theta"] for s in single], rtol=0, atol=1e-6)
        np.testing.assert_allclose(rewards, [s[1] for s in single], rtol=1e-5, atol=1e-6)


def test_make_vec_returns_it_and_same_step_autoreset():
    venv = gym.make_vec(ENV_ID, num_envs=5, vectorization_mode="vector_entry_point", task="h2h", episode_steps=4)
    assert isinstance(venv, AnalyticVectorEnv) and venv.num_envs == 5
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (5, 3) and venv.observation_space.contains(obs)
    for _ in range(3):
        *_, truncated, info = venv.step(np.full(5, 2))
        assert not truncated.any() and "final_obs" not in info
    obs, _, terminated, truncated, info = venv.step(np.full(5, 2))
    assert truncated.all() and not terminated.any() and info["_final_obs"].all()
    final = np.stack(info["final_obs"])  # Gymnasium's: an object array of each env's last observation
    assert np.all(final[:, 0] > 0) and np.all(obs[:, :2] == 0)  # the last state, then the start
    mujoco = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", backend="mujoco")
    assert isinstance(mujoco, MujocoVectorEnv) and mujoco.threads == min(2, os.cpu_count() or 1)
    with pytest.raises(ValueError, match="unknown backend 'bullet'"):
        gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", backend="bullet")
    with pytest.raises(ValueError, match="steps the analytic backend, got backend='mujoco'"):
        AnalyticVectorEnv(2, backend="mujoco")
    with pytest.raises(ValueError, match="threads must be an int >= 1"):
        MujocoVectorEnv(2, threads=0)
    with pytest.raises(ValueError, match="unknown parameters"):
        AnalyticVectorEnv(2, ranges={"colour": (0, 1)})
    with pytest.raises(ValueError, match="mass must be"):
        AnalyticVectorEnv(2, ranges={"mass": (-0.01, 0.02)})


def test_mujoco_vector_env_draws_each_cylinder_and_steps_it_as_its_own_env():
    """Lab ranges drawn per env on MuJoCo, exploring starts, a sensor that lags a step: each env's true
    state is, bit for bit, that of a MuJoCo env built for its drawn cylinder and started where it was,
    and what it observes is that state a step late."""
    ranges = {"mass": (0.015, 0.025), "a": (0.028, 0.036), "rolling_resistance": (0.0, 2e-4)}
    venv = MujocoVectorEnv(6, "h2v", ranges=ranges, latency=1, starts=Starts(-0.5, 0.5, 2e-3), threads=2)
    obs, start = venv.reset(seed=3)
    assert len({p.a for p in venv.plants}) == 6 and all(
        b.plant == p for b, p in zip(venv.backends, venv.plants, strict=True)
    )
    envs = [EllipticCylinderEnv(task="h2v", backend="mujoco", plant=p) for p in venv.plants]
    for i, env in enumerate(envs):
        env.reset(options={"theta0": float(start["theta"][i]), "omega0": float(start["omega"][i])})
    rng = np.random.default_rng(0)
    before = start["theta"]
    for _ in range(60):
        actions = rng.integers(0, 3, 6)
        obs, reward, terminated, truncated, info = venv.step(actions)
        assert not (terminated.any() or truncated.any())
        np.testing.assert_array_equal(obs[:, 0], before.astype(np.float32))  # the reading of a step ago
        for i, env in enumerate(envs):
            _, r, *_, single = env.step(int(actions[i]))
            assert (info["theta"][i], info["omega"][i], info["slip"][i], reward[i]) == (
                single["theta"], single["omega"], single["slip"], r,
            ), i  # fmt: skip
        before = info["theta"]
    venv.close()
