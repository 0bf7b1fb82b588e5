"""SearchTD3 (mjcyl.training.td3): the actor-loss terms that take TD3 out of a bang-bang local optimum,
each checked on a critic whose shape is known, then trained, resumed and played through mjcyl train."""

import json

import numpy as np
import pytest
import torch

from mjcyl.control.policy_file import read_policy
from mjcyl.env import EllipticCylinderEnv
from mjcyl.training import get_config, train
from mjcyl.training.td3 import SATURATION, SearchTD3
from mjcyl.training.train import algorithm

OBS = torch.tensor([[0.0, 0.0, np.pi / 2], [0.3, -1.0, np.pi / 2], [1.2, 2.0, np.pi / 2]])


def actor_at(pre_activation: float, **terms) -> SearchTD3:
    """A SearchTD3 whose actor outputs tanh(pre_activation) for every observation, learning fast."""
    env = EllipticCylinderEnv(task="h2v", action_type="continuous")
    model = SearchTD3("MlpPolicy", env, policy_kwargs={"net_arch": [16]}, seed=0, device="cpu", **terms)
    last = model.actor.mu[-2]
    torch.nn.init.zeros_(last.weight)
    torch.nn.init.constant_(last.bias, pre_activation)
    for group in model.actor.optimizer.param_groups:
        group["lr"] = 0.05
    return model


def descend(model: SearchTD3, q, steps: int) -> float:
    """`steps` of the actor's update on the critic Q1(s, a) = q(a); the mean pre-activation after."""
    model.critic.q1_forward = lambda obs, action: q(action)
    for _ in range(steps):
        model.actor.optimizer.zero_grad()
        model.actor_loss(OBS).backward()
        model.actor.optimizer.step()
    actor = model.actor
    with torch.no_grad():
        return float(actor.mu[:-1](actor.extract_features(OBS, actor.features_extractor)).mean())


def test_the_saturation_penalty_keeps_the_pre_activation_at_the_knee():
    """On a critic that always wants more torque, plain TD3's pre-activation runs off (tanh's slope,
    the actor's only gradient, underflows there); with the penalty it stays near SATURATION."""
    assert descend(actor_at(2.0), lambda a: a, 300) > 3 * SATURATION
    held = descend(actor_at(2.0, saturation_penalty=1.0), lambda a: a, 300)
    assert abs(held - SATURATION) < 0.3
    assert abs(descend(actor_at(9.0, saturation_penalty=1.0), lambda a: a, 300) - held) < 0.3  # pulled back in


def test_the_action_search_crosses_the_valley_to_the_better_end():
    """Q(a) = 2a² − a: maxima at a = +1 (Q 1) and a = −1 (Q 3). From +1 gradient ascent stays at
    +1; with the search (5 torques) the actor goes to −1."""
    q = lambda a: 2 * a**2 - a  # noqa: E731
    assert np.tanh(descend(actor_at(2.0, saturation_penalty=1.0), q, 300)) > 0.99
    assert np.tanh(descend(actor_at(2.0, saturation_penalty=1.0, action_search=5), q, 300)) < -0.99
    # where the actor already sits at the better end the search adds nothing
    assert np.tanh(descend(actor_at(-2.0, saturation_penalty=1.0, action_search=5), q, 300)) < -0.99


def test_search_finds_the_grids_best_torque_and_where_it_beats_the_actor():
    model = actor_at(0.0, action_search=9)
    model.critic.q1_forward = lambda obs, action: -((action - obs[:, :1]) ** 2)  # best torque: θ, clipped
    q_actor = lambda actions: model.critic.q1_forward(OBS, torch.tensor(actions))  # noqa: E731
    best, better = model.search(OBS, q_actor([[0.0], [0.25], [1.0]]))
    np.testing.assert_allclose(best.numpy().ravel(), [0.0, 0.25, 1.0])  # 0.3 → nearest of 9 (step 0.25)
    np.testing.assert_array_equal(better.numpy().ravel(), [0.0, 0.0, 0.0])  # each actor already there
    best, better = model.search(OBS, q_actor([[0.5], [-1.0], [0.0]]))
    np.testing.assert_array_equal(better.numpy().ravel(), [1.0, 1.0, 1.0])


@pytest.mark.slow
def test_with_both_terms_off_its_training_step_is_sb3s_td3():
    """SearchTD3.train restates SB3's TD3.train around actor_loss: with both terms at 0 it must train
    the same networks as SB3's own, from the same seed."""
    from stable_baselines3 import TD3

    def weights(cls):
        env = EllipticCylinderEnv(task="h2v", action_type="continuous")
        model = cls("MlpPolicy", env, policy_kwargs={"net_arch": [16]}, learning_starts=100, batch_size=32, seed=3)
        model.learn(400)
        return [p.detach().clone() for p in model.policy.parameters()]

    ours, sb3 = weights(SearchTD3), weights(TD3)
    assert len(ours) == len(sb3)
    for a, b in zip(ours, sb3, strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)


def test_td3_without_the_terms_is_sb3s_and_the_terms_are_td3s_only():
    from stable_baselines3 import TD3

    assert algorithm(get_config("td3")) is TD3 and algorithm(get_config("td3-latency")) is TD3
    assert algorithm(get_config("td3").replace(saturation_penalty=1.0)) is SearchTD3
    swing = get_config("td3-swing")  # td3-latency with both terms
    assert algorithm(swing) is SearchTD3 and swing.replace(
        name="td3-latency", saturation_penalty=0.0, action_search=0
    ) == get_config("td3-latency")
    with pytest.raises(ValueError, match="for td3"):
        get_config("sac").replace(saturation_penalty=1.0)
    with pytest.raises(ValueError, match="at least 2"):
        get_config("td3").replace(action_search=1)


@pytest.mark.slow
def test_mjcyl_train_runs_resumes_and_saves_a_plain_td3_policy(tmp_path):
    config = get_config("td3-swing").replace(
        n_envs=4, learning_starts=200, eval_freq=600, checkpoint_freq=600, buffer_size=5000, patience=-1,
        batch_size=64,
    )  # fmt: skip
    first = train("h2v", config=config, timesteps=600, out=tmp_path, progress=False)
    summary = train("h2v", config=config, timesteps=1200, out=tmp_path, resume=True, progress=False)
    assert summary["timesteps"] >= 1200 > first["timesteps"]
    used = json.loads((tmp_path / "config.json").read_text())["config"]
    assert used["saturation_penalty"] == 1.0 and used["action_search"] == 5
    safe = read_policy(tmp_path / "best.zip")  # no unpickling: the network of any TD3 policy
    assert safe.spec.algo == "td3" and safe.mjcyl["algo"] == "td3"
    action, _ = safe.policy.predict(np.array([0.0, 0.0, np.pi / 2], dtype=np.float32), deterministic=True)
    assert action.shape == (1,) and abs(float(action[0])) <= 1.0
