"""The Gymnasium environment: API checks over every task and backend, inputs, info, rewards."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
import reference as ref
from gymnasium.utils.env_checker import check_env as gym_check_env

import mjcyl
from mjcyl import rewards
from mjcyl.control import Design
from mjcyl.tasks import TASKS

BACKENDS = ["analytic", "mujoco"]


def make(**kwargs):
    return gym.make(mjcyl.ENV_ID, **kwargs)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("task", sorted(TASKS))
def test_check_env_gymnasium_and_sb3(task, backend):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    for action_type in ("discrete", "continuous"):
        env = make(task=task, backend=backend, action_type=action_type).unwrapped
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # any checker warning fails the test (SB3's advice of a
            # normalized Box included: the continuous default is a torque in τ_max)
            gym_check_env(env, skip_render_check=True)
            sb3_check_env(env, warn=True)


@pytest.mark.parametrize("backend", BACKENDS)
def test_check_env_with_rgb_array_rendering(backend):
    env = make(task="h2v", backend=backend, render_mode="rgb_array", width=64, height=48).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(env)  # includes the render checks
    env.close()


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("task", sorted(TASKS))
def test_same_seed_same_trajectory_and_finite(task, backend):
    def run():
        env = make(task=task, backend=backend)
        env.action_space.seed(7)
        obs, _ = env.reset(seed=3)
        traj = [obs]
        for _ in range(150):
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            assert np.isfinite(obs).all() and np.isfinite(reward)
            assert not terminated and not truncated and not info["diverged"]
            traj.append(obs)
        return np.array(traj)

    first, second = run(), run()
    assert np.array_equal(first, second)
    assert first[0] == pytest.approx([TASKS[task].theta0, 0.0, TASKS[task].theta_ref])


@pytest.mark.parametrize("backend", BACKENDS)
def test_trajectory_and_info_against_reference(backend):
    env = make(task="h2v", backend=backend, theta0=0.2, omega0=1.5)  # a moving start, as a controller is told
    assert Design.of(env).task[1:] == (0.2, TASKS["h2v"].theta_ref, TASKS["h2v"].description, 1.5)
    obs, info = env.reset()
    assert info["theta"] == pytest.approx(0.2) and info["omega"] == pytest.approx(1.5)
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 3, 100)
    want = ref.solve(0.2, 1.5, (actions - 1) * 1e-3)
    for k, action in enumerate(actions):
        obs, _, _, _, info = env.step(int(action))
        assert info["tau"] == (action - 1) * 1e-3
        assert info["time"] == pytest.approx(0.01 * (k + 1))
    tol = 1e-6 if backend == "analytic" else 1e-3
    assert info["theta"] == pytest.approx(want[-1, 0], abs=tol)
    assert obs[0] == pytest.approx(want[-1, 0], abs=tol + 1e-5)  # float32 observation
    assert info["x"] == pytest.approx(want[-1, 2], abs=1e-4)
    assert info["z"] == pytest.approx(ref.height(info["theta"]), abs=2e-5)
    assert isinstance(info["theta"], float) and isinstance(info["omega"], float)
    if backend == "mujoco":
        assert 0 <= info["penetration"] < 1e-5 and abs(info["slip"]) < 1e-4


@pytest.mark.parametrize("backend", BACKENDS)
def test_truncated_after_2048_steps(backend):
    env = make(task="v2h", backend=backend)
    env.reset()
    for k in range(2048):
        _, _, terminated, truncated, _ = env.step(1)
        assert not terminated
        assert truncated == (k == 2047)


def test_unwrapped_angle_is_not_wrapped():
    env = make(task="v2v", backend="analytic", action_type="continuous")
    env.reset(options={"theta0": 3.0, "omega0": 15.0})  # enough energy to roll over the top at 3π/2
    for _ in range(60):
        obs, *_ = env.step(np.array([0.0], dtype=np.float32))
    assert obs[0] > 2 * math.pi  # rolled over more than once, still counting


@pytest.mark.parametrize("backend", BACKENDS)
def test_divergence_truncates_and_says_so(backend):
    # the fastest torque the plant's ranges allow, on a start just under the limit: ω passes 1000 rad/s
    env = make(task="h2v", backend=backend, a=0.026, friction=2.0, tau_max=0.014)
    env.reset(options={"omega0": 990.0})
    for _ in range(20):
        obs, _reward, terminated, truncated, info = env.step(2)
        if truncated:
            break
    assert truncated and info["diverged"] and not terminated
    assert np.isfinite(obs).all()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(2)
    env.reset()
    assert env.step(1)[4]["diverged"] is False


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"mass": 0.0}, "mass"),
        ({"mass": float("nan")}, "mass"),
        ({"a": -0.01}, "a"),
        ({"b": 0.0}, "b"),
        ({"a": 0.02, "b": 0.026}, "a .*>= b"),
        ({"tau_max": 0.0}, "tau_max"),
        ({"tau_max": float("inf")}, "tau_max"),
        ({"task": "up"}, "valid: \\['h2h', 'h2v', 'v2h', 'v2v'\\]"),
        ({"backend": "bullet"}, "valid: \\['mujoco', 'analytic'\\]"),
        ({"reward": "dense"}, "valid: \\['basic', 'graded', 'ise', 'normalized'\\]"),
        ({"action_type": "box"}, "valid: \\['discrete', 'continuous'\\]"),
        pytest.param(  # gym.make warns of it first, then the env refuses it
            {"render_mode": "ansi"}, "render_mode", marks=pytest.mark.filterwarnings("ignore:.*render_mode='ansi'")
        ),
        ({"theta0": 1.0, "theta_ref": 1.0}, "differ"),
    ],
)
def test_bad_arguments_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        make(**kwargs)


@pytest.mark.parametrize("action", [3, -1, 1.0, "2", None, np.array([0, 1])])
def test_invalid_discrete_action_raises(action):
    env = make(task="h2v", backend="analytic")
    env.reset()
    with pytest.raises(ValueError, match="invalid action"):
        env.unwrapped.step(action)


@pytest.mark.parametrize("units, scale", [("normalized", 1.0), ("si", 1e-3)])
def test_continuous_action_saturates_once(units, scale):
    """In units of τ_max by default, Box(-1, 1), or in N m."""
    env = make(task="h2v", backend="analytic", action_type="continuous", action_units=units).unwrapped
    assert env.action_space.low[0] == pytest.approx(-scale) and env.action_space.high[0] == pytest.approx(scale)
    env.reset()
    assert env.step(np.array([5.0 * scale]))[4]["tau"] == 1e-3
    assert env.step(np.array([-0.2 * scale]))[4]["tau"] == pytest.approx(-2e-4)
    with pytest.raises(ValueError, match="invalid action"):
        env.step(np.array([np.nan]))


def test_tau_max_lives_in_the_actuator():
    env = make(backend="mujoco", tau_max=7e-4).unwrapped
    assert env.tau_max == pytest.approx(7e-4)
    assert env.backend.physics.model.actuator("torque").ctrlrange == pytest.approx([-7e-4, 7e-4])


def test_rewards_hand_computed():
    # eq. 2 for h2v (θ0 = 0, θ_ref = π/2): the angle term is (π e / (π/2))² = (2e)²
    r, t = rewards.normalized(1.0, 2.0, 1e-3, math.pi / 2, 0.0)
    e = 1.0 - math.pi / 2
    assert t["reward_angle"] == pytest.approx(-((2 * e) ** 2))
    assert t["reward_velocity"] == pytest.approx(-0.1) and t["reward_torque"] == pytest.approx(-0.004)
    assert r == pytest.approx(-4 * e**2 - 0.1 - 0.004) and t["reward_bonus"] == 0.0
    assert rewards.normalized(math.pi / 2 + 0.0005, 0.0005, 1e-3, math.pi / 2, 0.0)[0] == 2.0
    assert rewards.normalized(math.pi / 2 + 0.015, 3.0, 1e-3, math.pi / 2, 0.0)[0] == 1.0
    # graded: 2 − |e|/0.02 inside 20 mrad at any speed, eq. 2's penalty outside
    assert rewards.graded(math.pi / 2 - 0.005, 3.0, 1e-3, math.pi / 2, 0.0)[0] == pytest.approx(1.75)
    assert rewards.graded(math.pi / 2, 0.0, 0.0, math.pi / 2, 0.0)[0] == 2.0
    assert rewards.graded(1.0, 2.0, 1e-3, math.pi / 2, 0.0)[0] == pytest.approx(-4 * e**2 - 0.1 - 0.004)
    # eq. 1
    assert rewards.basic(1.005, 0.5, 0.0, 1.0, 0.0)[0] == 2.0
    assert rewards.basic(1.04, 5.0, 0.0, 1.0, 0.0)[0] == 1.0
    assert rewards.basic(1.5, 1.0, 1e-3, 1.0, 0.0)[0] == pytest.approx(-(0.25 + 0.1 + 1e-9))


def test_reward_terms_in_info_add_up():
    env = make(task="h2h", backend="analytic", reward="basic")
    env.reset()
    _, reward, _, _, info = env.step(2)
    assert reward == pytest.approx(info["reward_angle"] + info["reward_velocity"] + info["reward_torque"])
