"""Evolution strategies on a TD3 actor (mjcyl.training.es): the search gradient on a function whose
minimum is known, the batched episodes against the env's own rollout, the objective by hand, and
the phase inside mjcyl train, killed and resumed."""

import csv
import json

import numpy as np
import pytest
import torch

from mjcyl.control.trained import make_policy_controller
from mjcyl.env import EllipticCylinderEnv, make_plant
from mjcyl.rollout import rollout
from mjcyl.tasks import TASKS
from mjcyl.timing import CONTROL_DT
from mjcyl.training import es as es_module
from mjcyl.training import get_config, train
from mjcyl.training.callbacks import Checkpoint, Evaluation
from mjcyl.training.es import (
    HOLD,
    SETTLE_WEIGHT,
    ActorEpisodes,
    SearchGradient,
    centred_ranks,
    objective,
    roughness,
)
from mjcyl.training.train import make_model, make_vec_env
from mjcyl.wrappers import Latency

H2V = TASKS["h2v"]
TINY = get_config("td3-es").replace(
    n_envs=4, net_arch=(32, 32), learning_starts=200, eval_freq=400, checkpoint_freq=400, buffer_size=5000,
    patience=-1, batch_size=64,
    es_directions=4, es_generations=6, es_eval_every=2, es_horizon=60 * 0.01 / 0.68,
)  # fmt: skip


def points(es: SearchGradient) -> np.ndarray:
    eps = es.ask()
    return np.concatenate([es.w + es.sigma * eps, es.w - es.sigma * eps])


@pytest.mark.parametrize("segments", [None, [(5, 6), 5, (1, 5), 1]])
def test_the_search_gradient_finds_a_known_minimum(segments):
    target = np.linspace(-1.0, 1.0, 41)
    es = SearchGradient(np.zeros(41), directions=16, sigma=0.05, learning_rate=0.02, seed=0, segments=segments)
    for _ in range(300):
        x = points(es)
        es.tell(np.sum((x - target) ** 2, axis=1))
    assert np.linalg.norm(es.w - target) < 0.05 * np.linalg.norm(target)


def test_rank_one_directions_have_the_covariance_of_gaussian_ones():
    es = SearchGradient(np.zeros(12 + 4), directions=20_000, sigma=1.0, learning_rate=1.0, seed=0, segments=[(3, 4), 4])
    eps = es.ask()
    np.testing.assert_allclose(eps.T @ eps / eps.shape[0], np.eye(16), atol=0.06)
    u, v = es.factors[0]
    np.testing.assert_array_equal(eps[7, :12].reshape(3, 4), np.outer(u[7], v[7]))  # u vᵀ, row by row


def test_only_the_order_of_the_scores_counts():
    """Centred ranks: any increasing map of the scores takes the same step."""
    steps = []
    for transform in (lambda f: f, lambda f: 1e3 * f**3 + 7.0):
        es = SearchGradient(np.ones(5), directions=3, sigma=0.1, learning_rate=0.01, seed=1)
        es.tell(transform(np.sum(points(es) ** 2, axis=1)))
        steps.append(es.w.copy())
    np.testing.assert_array_equal(steps[0], steps[1])
    np.testing.assert_array_equal(centred_ranks(np.array([3.0, -1.0, 2.0])), [0.5, -0.5, 0.0])


def test_the_objective_by_hand():
    ref = 1.0
    e = np.array([0.1, -0.03, 0.0015, 0.0005])
    settle_by = 2 * CONTROL_DT  # the hinges act on samples 2 and 3
    got = objective(ref + e, ref, settle_by, hold_weight=4.0)
    hand = CONTROL_DT * (np.sum(e**2) + 4.0 * (0.0015 - HOLD))  # sample 3 is within HOLD, both within 20 mrad
    assert got == pytest.approx(hand, rel=1e-12)
    late = objective(ref + e, ref, 0.0, hold_weight=0.0)  # from sample 0: 0.1 and 0.03 are beyond 20 mrad
    assert late == pytest.approx(CONTROL_DT * (np.sum(e**2) + SETTLE_WEIGHT * (0.08 + 0.01)), rel=1e-12)


def test_the_roughness_by_hand():
    """Σ (a_k − a_(k−1))² Δt over each env's first episode: env 1's ended after 2 steps, so its jump
    from 1 to −1 (its next episode's first action) is not charged."""
    actions = np.array([[0.0, 1.0], [0.5, 1.0], [0.5, -1.0], [1.0, 0.0]])
    got = roughness(actions, np.array([4, 2]))
    np.testing.assert_allclose(got, [CONTROL_DT * (0.25 + 0.0 + 0.25), 0.0], rtol=1e-12)


@pytest.fixture(scope="module")
def model():
    config, plant = get_config("td3-es").replace(buffer_size=1000), make_plant(None)
    model = make_model(config, make_vec_env(config, H2V, "analytic", plant), H2V, plant, 0, None)
    with torch.no_grad():
        model.actor.mu[-2].weight.mul_(30.0)  # a random actor that pushes hard enough to move
    return model


@pytest.mark.parametrize("lag", [0, 1])
def test_the_batched_episodes_are_the_envs_own(model, lag):
    """play_around plays w ± σ ε_i and w together on the vector env, each layer's product shared;
    each must give the angles the env's rollout gives for the actor with those weights (one step
    late through the Latency wrapper)."""
    episodes = ActorEpisodes(model, H2V, make_plant(None), (0, 1), steps=150)
    w0 = episodes.weights
    es = SearchGradient(w0, directions=2, sigma=0.02, learning_rate=1e-3, seed=0, segments=episodes.segments)
    eps = es.ask()
    angles = episodes.play_around(w0, es.factors, es.sigma)
    assert angles.shape == (151, 5, 2)
    for i, w in ((0, w0 + es.sigma * eps[0]), (3, w0 - es.sigma * eps[1]), (4, w0)):
        episodes.load(w)
        env = EllipticCylinderEnv(task="h2v", backend="analytic", action_type="continuous")
        controller = make_policy_controller(model, env.theta_ref, env.tau_max)
        theta = rollout(Latency(env, lag) if lag else env, controller).theta[:151]
        assert np.ptp(theta) > 0.05  # it moved
        np.testing.assert_allclose(angles[:, i, lag], theta, atol=1e-5)
    assert np.abs(angles[:, 0, lag] - angles[:, 4, lag]).max() > 1e-3  # and the perturbations matter
    episodes.load(w0)


def test_drawn_episodes_are_the_same_draws_for_every_policy_and_each_the_envs_own():
    """A history actor on a config that draws every episode (cylinders, lags 0-2, random targets):
    each policy of a generation meets the same `scenarios` draws, and the unperturbed one's episode
    on draw j is what the env built for that cylinder, start, target and lag gives the controller;
    each scored toward its own target, and the next generation draws anew."""
    from mjcyl.lab import LAB

    config = get_config("bench").replace(
        buffer_size=1000, net_arch=(32, 32), ranges=LAB.ranges, sensor_noise=(0.0, 0.0), noise_mix=False, latency=2
    )
    plant = make_plant(None)
    model = make_model(config, make_vec_env(config, H2V, "analytic", plant), H2V, plant, 0, None)
    with torch.no_grad():
        model.actor.mu[-2].weight.mul_(30.0)
    draws = config.env_kwargs()
    episodes = ActorEpisodes(model, H2V, plant, (0,), steps=120, draws=draws, scenarios=6)
    es = SearchGradient(episodes.weights, 2, 0.02, 1e-3, seed=0, segments=episodes.segments)
    es.ask()
    angles = episodes.play_around(episodes.weights, es.factors, es.sigma)
    assert angles.shape == (121, 5, 6) and np.all(angles[0] == angles[0, :1])  # the same starts for all
    env = es_module.AnalyticVectorEnv(6, H2V, plant, action_type="continuous", episode_steps=121, **draws)
    _, info = env.reset(seed=0)  # generation 0's draw, as the episodes drew it
    assert np.array_equal(episodes.refs, env.theta_refs) and len(set(np.round(env.theta_refs, 6))) > 1
    for j in range(6):
        one = EllipticCylinderEnv(
            task="h2v", backend="analytic", action_type="continuous", plant=env.plants[j],
            theta0=float(info["theta"][j]), omega0=float(info["omega"][j]), theta_ref=float(env.theta_refs[j]),
        )  # fmt: skip
        controller = make_policy_controller(model, one.theta_ref, one.tau_max)
        lag = int(env.lag[j])
        traj = rollout(Latency(one, lag) if lag else one, controller)
        # the shared products sum in float32 in another order than one actor's: 1e-7 apart, grown to ~3e-5 rad
        np.testing.assert_allclose(angles[:, 4, j], traj.theta[:121], atol=1e-4)  # where an actor spins it to 12 rad
        if len(traj.tau) >= 120:  # the roughness of the torques it asked for, in τ_max (none ended early)
            steps = np.diff(np.asarray(traj.tau[:120]) / one.tau_max)
            # the angles' ~3e-5 rad through the 30 x weights: 0.2 % apart (a step off or a wrong mask: far more)
            assert episodes.roughness[4, j] == pytest.approx(CONTROL_DT * np.sum(steps**2), rel=1e-2, abs=1e-6)
    scores = episodes.score(angles, hold_weight=1.0)
    by_hand = objective(angles, env.theta_refs, episodes.settle_by - es_module.SETTLE_MARGIN, 1.0).mean(axis=1)
    np.testing.assert_array_equal(scores, by_hand)
    episodes.generation = 1
    assert not np.array_equal(episodes.play_around(episodes.weights, es.factors, es.sigma)[0], angles[0])


def test_every_policy_of_a_generation_reads_the_same_sensor_noise():
    """With the bench's noisy sensor (0-2 x the lab's, drawn per episode): σ = 0 makes every policy of a
    generation the mean, so its episodes on each draw are the same only if each reads the same noise
    as the others on that draw (common random numbers: ES compares policies, not noise)."""
    config = get_config("bench").replace(buffer_size=1000, net_arch=(32, 32), latency=1)
    plant = make_plant(None)
    model = make_model(config, make_vec_env(config, H2V, "analytic", plant), H2V, plant, 0, None)
    episodes = ActorEpisodes(model, H2V, plant, (0,), steps=60, draws=config.env_kwargs(), scenarios=4)
    es = SearchGradient(episodes.weights, 3, 0.02, 1e-3, seed=0, segments=episodes.segments)
    es.ask()
    angles = episodes.play_around(episodes.weights, es.factors, 0.0)
    assert angles.shape == (61, 7, 4) and len(set(np.round(angles[-1, 0], 6))) == 4  # four draws, four episodes
    np.testing.assert_array_equal(angles, np.broadcast_to(angles[:, :1], angles.shape))


def swinging_up(monkeypatch):
    """Every evaluation reports settling by 0.5 s, so the hand-over to ES comes at the first."""
    real = Evaluation.evaluate

    def evaluate(self):
        return {**real(self), "settling_time": 0.5}

    monkeypatch.setattr(Evaluation, "evaluate", evaluate)


@pytest.mark.slow
def test_mjcyl_train_hands_over_to_es_and_a_killed_run_resumes_to_the_same_actor(tmp_path, monkeypatch):
    swinging_up(monkeypatch)
    straight = train("h2v", config=TINY, timesteps=400, out=tmp_path / "a", progress=False)
    per_generation = (2 * 4 + 1) * 2 * 60  # (2N + 1) policies, lags 0 and 1, 60 steps (h2v: 0.68 s to settle)
    assert straight["timesteps"] == 400 + 6 * per_generation
    assert straight["stopped"] == "ES's 6 generations were run"
    evals = list(csv.DictReader((tmp_path / "a" / "eval.csv").open()))
    assert [int(r["timesteps"]) for r in evals] == [400 + g * per_generation for g in (0, 2, 4, 6)]

    real_save = Checkpoint.save

    def save_then_die(self, replay=True):
        real_save(self, replay)
        if "es" in self.parts and self.parts["es"].steps == 4:
            raise KeyboardInterrupt  # a kill right after the checkpoint at generation 4

    monkeypatch.setattr(Checkpoint, "save", save_then_die)
    with pytest.raises(KeyboardInterrupt):
        train("h2v", config=TINY, timesteps=400, out=tmp_path / "b", progress=False)
    monkeypatch.setattr(Checkpoint, "save", real_save)
    saved = json.loads((tmp_path / "b" / "checkpoint" / "checkpoint.json").read_text())
    assert saved["es"]["steps"] == 4 and not any((tmp_path / "b" / "checkpoint").glob("*/replay.pkl"))
    resumed = train("h2v", config=TINY, timesteps=400, out=tmp_path / "b", resume=True, progress=False)
    assert resumed["timesteps"] == straight["timesteps"]
    from stable_baselines3 import TD3

    a, b = (
        TD3.load(
            tmp_path / run / "final.zip", device="cpu", custom_objects={"replay_buffer_class": None}
        ).actor.state_dict()
        for run in ("a", "b")
    )
    for name in a:
        torch.testing.assert_close(a[name], b[name], rtol=0, atol=0)
    resumed_rows = list(csv.DictReader((tmp_path / "b" / "eval.csv").open()))
    assert [r["timesteps"] for r in resumed_rows] == [r["timesteps"] for r in evals]


def test_es_is_for_td3_on_the_nominal_plant_and_needs_the_papers_settling_time():
    with pytest.raises(ValueError, match="TD3 actor"):
        get_config("sac").replace(es_directions=4, es_generations=1)
    with pytest.raises(ValueError, match="es_generations"):
        get_config("td3-swing").replace(es_directions=4)
    with pytest.raises(ValueError, match="settling time"):
        es_module.settle_by(H2V, make_plant(None, mass=0.05))
    assert es_module.settle_by(H2V, make_plant(None)) > 0
