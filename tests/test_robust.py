"""The robust training config's pieces: the previous action as an input (vector env, controller,
plain-data reading), the randomized/sensor training env, and the evaluation on held-out cylinders."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from stable_baselines3 import DQN

from mjcyl.control.base import Reading
from mjcyl.control.trained import INFERENCE_ONLY, DQNController, load_policy
from mjcyl.training import train
from mjcyl.training.config import ROBUST, get_config
from mjcyl.vec_env import AnalyticVectorEnv


def test_the_previous_action_is_the_last_torque_in_tau_max_and_zero_at_a_start():
    venv = AnalyticVectorEnv(3, "h2v", previous_action=True, episode_steps=4, ranges={"tau_max": (8e-4, 1.2e-3)})
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (3, 4) and np.all(obs[:, 3] == 0)
    for step in range(4):
        actions = np.array([0, 1, 2])
        obs, _, _, truncated, info = venv.step(actions)
        if step < 3:
            np.testing.assert_array_equal(obs[:, 3], actions - 1)
    assert truncated.all() and np.all(obs[:, 3] == 0)  # restarted: no action yet
    np.testing.assert_array_equal(np.stack(info["final_obs"])[:, 3], [-1, 0, 1])  # an object array, as Gymnasium's
    plain, _ = AnalyticVectorEnv(3, "h2v").reset(seed=0)
    np.testing.assert_array_equal(plain, obs[:, :3] * 0 + plain)  # 3 entries without it
    assert plain.shape == (3, 3)


@pytest.mark.slow
def test_a_robust_policy_is_read_as_plain_data_and_plays_its_last_action(tmp_path):
    # one evaluation on the lab's cylinders (it picks best.zip; each costs ~20 s, whatever the number of cylinders)
    config = ROBUST.replace(learning_starts=200, eval_freq=800, n_envs=4, buffer_size=2000, checkpoint_freq=10**6)
    train("h2v", config=config, timesteps=800, out=tmp_path, progress=False)
    plain = load_policy(tmp_path / "best.zip", "h2v", np.pi / 2)
    assert plain.previous_action
    trusted = DQNController(DQN.load(tmp_path / "best.zip", device="cpu", custom_objects=INFERENCE_ONLY), np.pi / 2)
    rng = np.random.default_rng(0)
    for theta, omega in rng.normal(size=(50, 2)):
        now = Reading(theta, omega, 0.0, np.pi / 2)
        assert plain.act(now) == trusted.act(now)  # each follows its own last action
    obs = torch.tensor([[0.3, 0.1, np.pi / 2, 1.0]])
    assert torch.equal(plain.model.q_net(obs), trusted.model.q_net(obs))


def test_the_robust_config_trains_on_the_lab_distribution():
    config = get_config("robust")
    assert dict((n, (lo, hi)) for n, lo, hi in config.ranges)["actuator_lag"] == (0.005, 0.005)
    assert config.sensor_noise == (2e-3, 0.05) and config.latency == 1 and config.previous_action
    assert config.override(["sensor_noise=0.001,0.02"]).sensor_noise == (0.001, 0.02)
