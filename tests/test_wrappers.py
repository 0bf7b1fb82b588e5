"""Sensing and uncertainty: parameter resets as a rebuilt env, seeded noise, exact latency."""

import numpy as np
import pytest

from analytic import Plant
from mjcyl.control.base import Controller
from mjcyl.env import EllipticCylinderEnv
from mjcyl.wrappers import AngleOnly, Latency, RandomPlant, SensorNoise

CHANGED = {"mass": 0.025, "a": 0.030, "tau_max": 1.2e-3, "viscous": 1e-5, "actuator_lag": 5e-3, "friction": 0.8}


def thetas(env, actions, **reset):
    env.reset(**reset)
    return np.array([env.step(int(a))[4]["theta"] for a in actions])


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_a_parameter_reset_is_a_rebuilt_env(backend):
    actions = np.random.default_rng(0).integers(0, 3, 200)
    nominal = EllipticCylinderEnv(task="h2v", backend=backend)
    rebuilt = EllipticCylinderEnv(task="h2v", backend=backend, **CHANGED)
    got = thetas(nominal, actions, options={"parameters": CHANGED})
    assert nominal.plant == rebuilt.plant and nominal.tau_max == pytest.approx(1.2e-3)
    np.testing.assert_allclose(got, thetas(rebuilt, actions), rtol=0, atol=1e-12)
    back = thetas(nominal, actions)  # a reset without parameters: the env's own plant again
    np.testing.assert_allclose(back, thetas(EllipticCylinderEnv(task="h2v", backend=backend), actions), atol=1e-12)
    assert np.abs(back - got).max() > 0.05  # the parameters changed the dynamics


def test_bad_parameters_are_refused_by_name():
    env = EllipticCylinderEnv(task="h2v", backend="analytic")
    with pytest.raises(ValueError, match="unknown parameters"):
        env.reset(options={"parameters": {"damping": 1e-5}})
    with pytest.raises(ValueError, match="actuation cannot change"):
        env.reset(options={"parameters": {"actuation": "field"}})
    with pytest.raises(ValueError, match="mass must be a finite number > 0"):
        env.reset(options={"parameters": {"mass": -1.0}})


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_sensor_noise_is_seeded_and_has_its_spread(backend):
    def observed(seed):
        env = SensorNoise(EllipticCylinderEnv(task="h2v", backend=backend), 2e-3, 0.05)
        obs, info = env.reset(seed=seed)
        out = [(obs, info)]
        for _ in range(300):
            obs, _, _, _, info = env.step(1)
            out.append((obs, info))
        return np.array([o for o, _ in out]), np.array([[i["theta"], i["omega"]] for _, i in out])

    first, truth = observed(3)
    again, _ = observed(3)
    other, _ = observed(4)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)
    error = first[:, :2] - truth  # info keeps the true state
    assert np.std(error[:, 0]) == pytest.approx(2e-3, rel=0.15)
    assert np.std(error[:, 1]) == pytest.approx(0.05, rel=0.15)
    assert np.all(first[:, 2] == np.float32(np.pi / 2))  # θ_ref is not measured: no noise on it


@pytest.mark.parametrize("steps", [1, 3])
def test_latency_shifts_observations_by_exactly_k_steps(steps):
    env = EllipticCylinderEnv(task="h2v", backend="analytic")
    late = Latency(EllipticCylinderEnv(task="h2v", backend="analytic"), steps)
    actions = np.random.default_rng(1).integers(0, 3, 50)
    now = [env.reset()[0]] + [env.step(int(a))[0] for a in actions]
    delayed = [late.reset()[0]] + [late.step(int(a))[0] for a in actions]
    np.testing.assert_array_equal(delayed[steps:], now[: len(now) - steps])
    for k in range(steps):
        np.testing.assert_array_equal(delayed[k], now[0])  # the first reading held, not zeros


def test_angle_only_gives_theta_and_the_target():
    env = AngleOnly(EllipticCylinderEnv(task="h2h", backend="analytic"))
    obs, _ = env.reset()
    assert env.observation_space.shape == (2,) and obs.shape == (2,)
    obs, *_, info = env.step(2)
    assert obs[0] == np.float32(info["theta"]) and obs[1] == np.float32(np.pi)


def test_random_plant_draws_from_the_seeded_generator_within_the_ranges():
    ranges = {"mass": (0.015, 0.025), "a": (0.028, 0.036), "viscous": (0.0, 3e-5)}

    def plants(seed):
        env = RandomPlant(EllipticCylinderEnv(task="h2v", backend="analytic"), ranges)
        env.reset(seed=seed)
        out = [env.unwrapped.plant]
        for _ in range(5):
            env.reset()
            out.append(env.unwrapped.plant)
        return out

    first = plants(7)
    assert first == plants(7) and first != plants(8)
    for plant in first:
        for name, (low, high) in ranges.items():
            assert low <= getattr(plant, name) <= high
        assert plant.b == Plant().b and plant.tau_max == Plant().tau_max
    assert len({p.mass for p in first}) == len(first)  # a fresh draw at every reset
    env = RandomPlant(EllipticCylinderEnv(task="h2v", backend="analytic"), ranges)
    env.reset(seed=0, options={"parameters": {"mass": 0.02}})
    assert env.unwrapped.plant.mass == 0.02  # the reset's own value wins
    with pytest.raises(ValueError, match="unknown parameters"):
        RandomPlant(env, {"damping": (0, 1)})


class Recorder(Controller):
    """A controller that records what it was given and plays a fixed sequence."""

    action_type = "discrete"

    def __init__(self, actions):
        self.actions, self.seen = list(actions), []

    def reset(self):
        self.seen.clear()

    def act(self, reading):
        self.seen.append((reading.theta, reading.omega))
        return int(self.actions[len(self.seen) - 1])


@pytest.mark.parametrize("steps", [0, 2])
def test_controllers_act_on_what_the_sensor_gives(steps):
    from mjcyl.rollout import rollout

    actions = np.random.default_rng(2).integers(0, 3, 2048)
    env = EllipticCylinderEnv(task="h2v", backend="analytic")
    plain, sensed = Recorder(actions), Recorder(actions)
    truth = rollout(env, plain)
    noisy = rollout(Latency(SensorNoise(env, 1e-3, 0.02), steps) if steps else SensorNoise(env, 1e-3, 0.02), sensed)
    np.testing.assert_array_equal(noisy.theta, truth.theta)  # the same actions: the same true trajectory
    seen, true = np.array(sensed.seen), np.stack([truth.theta, truth.omega], axis=1)[: len(sensed.seen)]
    shifted = np.concatenate([np.repeat(true[:1], steps, axis=0), true[: len(true) - steps]]) if steps else true
    error = seen - shifted
    assert np.std(error[:, 0]) == pytest.approx(1e-3, rel=0.1) and np.std(error[:, 1]) == pytest.approx(0.02, rel=0.1)
    np.testing.assert_array_equal(np.array(plain.seen), true)  # no sensor wrapper: the true state, float64


def test_an_angle_only_sensor_gives_no_speed_and_ours_say_they_need_an_estimator():
    from mjcyl.control import make_controller
    from mjcyl.rollout import rollout

    env = AngleOnly(EllipticCylinderEnv(task="h2v", backend="analytic"))
    recorder = Recorder([1] * 2048)
    assert rollout(env, recorder).failed is None
    assert len(recorder.seen) == 2048 and all(omega is None for _, omega in recorder.seen)
    traj = rollout(env, make_controller("su", env))  # SU, quantized: it needs θ̇
    assert traj.failed is not None and traj.failed.startswith("at step 0") and "estimator" in traj.failed
    assert len(traj.tau) == 0 and traj.metrics()["settling_time"] is None
