"""RL Zoo's recipes (issue 28 §3): the hyperparams/ files build the env RL Zoo builds (its env_kwargs,
then its env_wrapper list, innermost first), that env passes Gymnasium's checker, the files' values are
the project's configs', and a model trained behind the wrappers plays the same actions once exported
for mjcyl (python -m mjcyl.zoo). RL Zoo itself is not needed: its loading is a few lines, done here."""

from __future__ import annotations

import importlib
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
import yaml
from gymnasium.utils.env_checker import check_env

import mjcyl
from mjcyl.control.trained import load_policy, policy_actions
from mjcyl.training.config import get_config
from mjcyl.zoo import to_mjcyl

HYPERPARAMS = Path(__file__).resolve().parents[1] / "hyperparams"
RECIPE = {"dqn": "fast", "td3": "td3-latency"}  # what each file translates


def recipe(algo: str) -> dict:
    return yaml.safe_load((HYPERPARAMS / f"{algo}.yml").read_text())[mjcyl.ENV_ID]


def zoo_env(algo: str, task: str) -> gym.Env:
    """As rl_zoo3's ExperimentManager makes it: gym.make with env_kwargs, then each wrapper by its path."""
    entry = recipe(algo)
    env = gym.make(mjcyl.ENV_ID, **{**entry["env_kwargs"], "task": task})
    for wrapper in entry["env_wrapper"]:
        ((path, kwargs),) = wrapper.items()
        module, name = path.rsplit(".", 1)
        env = getattr(importlib.import_module(module), name)(env, **(kwargs or {}))
    return env


@pytest.mark.parametrize("algo", ["dqn", "td3"])
def test_the_recipes_values_are_the_projects_configs(algo):
    entry, config = recipe(algo), get_config(RECIPE[algo])
    for name in ("learning_rate", "gamma", "batch_size", "buffer_size", "learning_starts", "train_freq",
                 "gradient_steps", "n_steps", "tau", "n_envs"):  # fmt: skip
        assert entry[name] == getattr(config, name), name
    assert entry["env_kwargs"]["reward"] == config.reward and entry["env_kwargs"]["reward_floor"] == config.reward_floor
    assert entry["env_kwargs"]["episode_steps"] == config.episode_steps
    assert f"net_arch=[{', '.join(map(str, config.net_arch))}]" in entry["policy_kwargs"]
    wrappers = {k: v for w in entry["env_wrapper"] for k, v in w.items()}
    starts = wrappers["mjcyl.zoo.ExploringStarts"]
    assert (starts["explore_fraction"], starts["explore_margin"], starts["reward_scale"]) == (
        config.explore_fraction, config.explore_margin, config.reward_scale)  # fmt: skip
    assert wrappers["mjcyl.zoo.SwitchingInputs"]["inputs"] == config.inputs
    if algo == "td3":
        assert wrappers["mjcyl.zoo.TorqueChangePenalty"]["action_penalty"] == config.action_penalty
        assert wrappers["mjcyl.zoo.LatencyMix"]["latency"] == config.latency and config.latency_mix
        assert entry["noise_std"] == config.action_noise


@pytest.mark.parametrize("algo", ["dqn", "td3"])
def test_the_recipes_env_passes_gymnasiums_checker_and_the_export_plays_the_same(algo, tmp_path):
    from stable_baselines3 import DQN, TD3

    env = zoo_env(algo, "v2v")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*is different from the unwrapped version")
        check_env(env, skip_render_check=True)
    torch.manual_seed(0)
    cls = DQN if algo == "dqn" else TD3
    model = cls("MlpPolicy", env, policy_kwargs={"net_arch": [32, 32]}, buffer_size=500, learning_starts=0, seed=0)
    model.learn(200)
    model.save(tmp_path / "zoo.zip")
    exported = to_mjcyl(tmp_path / "zoo.zip", tmp_path / "mjcyl.zip", "v2v")
    player = load_policy(exported, "v2v", 3 * np.pi / 2, algo=algo)  # read as plain data
    raw = np.random.default_rng(0).uniform([1, -5, 3 * np.pi / 2], [5, 5, 3 * np.pi / 2], (200, 3)).astype(np.float32)
    features = np.stack([env.observation(row) for row in raw])
    zoo_actions = model.predict(features, deterministic=True)[0].reshape(-1).astype(float)
    np.testing.assert_allclose(policy_actions(player.model, raw).reshape(-1), zoo_actions, atol=1e-6)
