"""A policy that keeps a history (mjcyl.control.features.BenchInputs): the vector env's observation is
the sensor's late readings and the torques asked for, the controller builds the same one from what it
is told and forgets it at reset(), and the file is read without unpickling, refusing what is not its own."""

import math
from pathlib import Path

import numpy as np
import pytest
import torch
from test_hostile_policies import with_data

from mjcyl.control.features import BenchInputs, bench_kwargs
from mjcyl.control.policy_file import UnsafePolicyError, read_policy
from mjcyl.control.trained import load_policy, policy_actions
from mjcyl.env import EllipticCylinderEnv
from mjcyl.lab import NOMINAL
from mjcyl.rollout import rollout
from mjcyl.tasks import TASKS
from mjcyl.vec_env import AnalyticVecEnv, AnalyticVectorEnv, play
from mjcyl.wrappers import sensed

HISTORY, LATENCY = 4, 2


def test_the_history_is_the_late_readings_and_the_torques_asked_for():
    """Against the true trajectory of a single env: each observation holds θ_ref, the angles of
    LATENCY, LATENCY + 1, ... steps ago (the start's before the episode began) and the torques of the
    last HISTORY steps (0 before the first), last first."""
    venv = AnalyticVectorEnv(1, "h2v", action_type="continuous", history=HISTORY, latency=LATENCY, episode_steps=40)
    env = EllipticCylinderEnv(task="h2v", backend="analytic", action_type="continuous", episode_steps=40)
    obs, _ = venv.reset(seed=0)
    _, info = env.reset()
    angles, torques = [info["theta"]], []
    actions = np.random.default_rng(3).uniform(-1, 1, 30)
    for k, a in enumerate(actions):
        late = [angles[max(len(angles) - 1 - LATENCY - j, 0)] for j in range(HISTORY)]
        asked = [torques[-1 - j] if j < len(torques) else 0.0 for j in range(HISTORY)]
        np.testing.assert_allclose(obs[0], [TASKS["h2v"].theta_ref, *late, *asked], atol=1e-6, err_msg=f"step {k}")
        obs, *_ = venv.step(np.array([a]))
        info = env.step(np.array([a]))[4]
        angles.append(info["theta"])
        torques.append(float(np.clip(a, -1, 1)))
    with pytest.raises(ValueError, match=r"history: 0 \(off\) or 2 to 32"):
        AnalyticVectorEnv(1, history=1)


@pytest.fixture(scope="module")
def policy_file(tmp_path_factory) -> str:
    """A small untrained TD3 on BenchInputs, saved as mjcyl train saves one: what is checked is the
    playing of the file, not what it learnt (its weights are random and its actions far from zero)."""
    from stable_baselines3 import TD3

    torch.manual_seed(0)
    venv = AnalyticVecEnv(2, "v2h", action_type="continuous", history=HISTORY)
    policy_kwargs = {
        "net_arch": [16, 16],
        "features_extractor_class": BenchInputs,
        "features_extractor_kwargs": bench_kwargs(NOMINAL, HISTORY, 0.01),
    }
    model = TD3("MlpPolicy", venv, policy_kwargs=policy_kwargs, buffer_size=10, seed=0, device="cpu")
    path = tmp_path_factory.mktemp("history") / "bench.zip"
    model.save(path)
    return str(path)


def test_a_history_policy_plays_in_the_loop_as_on_the_vector_env_and_forgets_at_reset(policy_file):
    """rollout (a Reading a step, the sensor LATENCY steps late) against the vector env's history:
    the same torques, step for step; and a second episode with the same controller the same again."""
    controller = load_policy(policy_file, "v2h", TASKS["v2h"].theta_ref)  # the safe reader
    assert controller.history == HISTORY
    env = EllipticCylinderEnv(task="v2h", backend="analytic", action_type="continuous", episode_steps=120)
    played = rollout(sensed(env, (0.0, 0.0), LATENCY), controller).tau / env.tau_max
    again = rollout(sensed(env, (0.0, 0.0), LATENCY), controller).tau / env.tau_max
    venv = AnalyticVectorEnv(1, "v2h", action_type="continuous", history=HISTORY, latency=LATENCY, episode_steps=120)
    obs, info = venv.reset(seed=0)
    model = read_policy(policy_file)
    _, tau, _ = play(venv, obs, info, lambda o: policy_actions(model, o).reshape(1, 1), 120)
    assert np.abs(played).max() > 0.1 and np.std(played) > 0.01  # it acts, and not one torque throughout
    np.testing.assert_allclose(played, tau[:, 0] / env.tau_max, atol=1e-6)
    np.testing.assert_array_equal(played, again)


def test_a_history_policy_file_that_is_not_its_own_is_refused(policy_file, tmp_path):
    def edited(name: str, edit) -> str:
        return str(with_data(tmp_path / name, edit, Path(policy_file)))

    def kwargs(data: dict) -> dict:
        return data["policy_kwargs"]["features_extractor_kwargs"]

    long_history = edited("long.zip", lambda d: kwargs(d).update(history=40))
    hostile = edited("hostile.zip", lambda d: kwargs(d).update(dt="__import__('os')"))
    negative = edited("negative.zip", lambda d: kwargs(d).update(omega_scale=-1.0))
    unknown = edited("unknown.zip", lambda d: kwargs(d).update(gain=2.0))
    for path, says in [
        (long_history, "are not its own"),
        (hostile, "are not all > 0"),
        (negative, "are not all > 0"),
        (unknown, "are not its own"),
    ]:
        with pytest.raises(UnsafePolicyError, match=says):
            read_policy(path)
    assert math.isfinite(read_policy(policy_file).spec.features_kwargs["dt"])


def test_a_history_policy_takes_an_angle_only_sensor_as_it_is(policy_file):
    """It reads no rate: with the angle alone it plays as with both (no Kalman filter put before it),
    where a controller that reads the rate is handed the filter's estimate."""
    from mjcyl.evaluate import designed, evaluate

    kwargs = {"task": "v2h", "backend": "analytic", "episode_steps": 80, "sensor_noise": (2e-3, 0.05)}
    both = evaluate("td3", policy=policy_file, progress=False, **kwargs)[1]
    angle = evaluate("td3", policy=policy_file, progress=False, angle_only=True, **kwargs)[1]
    np.testing.assert_array_equal(both.tau, angle.tau)
    _, su = designed("su", task="v2h", backend="analytic", angle_only=True, sensor_noise=(2e-3, 0.05))
    _, bench = designed("td3", policy=policy_file, task="v2h", backend="analytic", angle_only=True)
    assert type(su).__name__ == "Estimated" and su.estimator is not None and not bench.reads_rate


def test_a_history_policy_exports_to_every_form(policy_file, tmp_path):
    """ONNX, numpy alone and C compute BenchInputs' features and the actor as mjcyl plays the file."""
    from test_export import assert_forms_agree

    from mjcyl import export

    model = read_policy(policy_file)
    net = export.network(model, NOMINAL.tau_max)
    obs = export.check_states(net, TASKS["v2h"].theta0, TASKS["v2h"].theta_ref, 16.6, n=2000)
    assert net.features == "bench" and obs.shape == (2000, 1 + 2 * HISTORY)
    reference = policy_actions(model, obs)
    assert np.std(reference) > 0.02  # the states reach what the actor tells apart (untrained: small torques)
    assert_forms_agree(net, reference, obs, tmp_path, "bench")
