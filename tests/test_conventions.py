"""Gymnasium's and SB3's conventions, as their own checkers and tools see them (issue 28 §1): the
vector entry point steps as Gymnasium's
SyncVectorEnv (SAME_STEP) does over the env, and a broken contact ends every path alike, as a
failure whose return is below every full episode's."""

import math
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import mjcyl
from analytic import Plant
from mjcyl.control.base import Controller, Reading
from mjcyl.env import EllipticCylinderEnv
from mjcyl.vec_env import AnalyticVectorEnv, Starts
from mjcyl.vec_mujoco import MujocoVectorEnv
from mjcyl.vectors import vector_env

# -- the vector entry point against Gymnasium's SyncVectorEnv --------------------------------------
EXACT = {"tau", "time", "theta", "omega", "x"}  # the same arithmetic as the env's floats, bit for bit here


def same_info(mine: dict, theirs: dict, where: str = "info") -> None:
    """Key for key: the same keys and masks, final_obs alike, the values equal (to 1e-15 relative)."""
    assert set(mine) == set(theirs), (where, sorted(set(mine) ^ set(theirs)))
    for key, value in mine.items():
        if isinstance(value, dict):
            same_info(value, theirs[key], f"{where}.{key}")
        elif key == "final_obs":
            assert [v is None for v in value] == [v is None for v in theirs[key]], where
            for a, b in zip(value, theirs[key], strict=True):
                assert a is None or np.array_equal(a, b), where
        else:
            assert value.dtype == theirs[key].dtype and value.shape == theirs[key].shape, (where, key)
            if value.dtype.kind in "bOi" or key in EXACT:
                assert np.array_equal(value, theirs[key]), (where, key, value, theirs[key])
            else:
                np.testing.assert_allclose(value, theirs[key], rtol=1e-15, atol=1e-17, err_msg=f"{where}.{key}")


@pytest.mark.parametrize(
    "kwargs",
    [
        {"task": "v2v"},
        {"task": "v2v", "reward_floor": -10.0, "reward": "graded"},
        {"task": "v2h", "reward": "ise", "rolling_resistance": 2e-4},
        {"task": "h2h", "action_type": "continuous", "actuator_lag": 0.005},
        {"task": "h2v", "actuation": "field", "magnet_angle": 0.3},
    ],
    ids=["v2v", "floor+graded", "ise+rolling", "continuous+lag", "field"],
)
@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_the_vector_env_steps_as_gymnasiums_sync_vector_env(kwargs, backend):
    """Two envs push with full torque (on v2v and v2h they slip near step 75: terminated), two play at random
    (truncated at 90): episodes that end at different steps, on both ways, then start again. MuJoCo's
    vector env steps each env's own MjData on 2 threads: its states and rewards are the env's, bit for bit."""
    n, kwargs = 4, {**kwargs, "episode_steps": 90}
    mine = vector_env(n, backend=backend, **({"threads": 2} if backend == "mujoco" else {}), **kwargs)
    assert isinstance(mine, MujocoVectorEnv if backend == "mujoco" else AnalyticVectorEnv)
    theirs = SyncVectorEnv(
        [lambda: gym.make(mjcyl.ENV_ID, backend=backend, **kwargs) for _ in range(n)],
        autoreset_mode=AutoresetMode.SAME_STEP,
    )
    assert mine.metadata["autoreset_mode"] == theirs.metadata["autoreset_mode"]
    for a, b in zip(mine.reset(seed=0), theirs.reset(seed=0), strict=True):
        same_info(a, b) if isinstance(a, dict) else np.testing.assert_array_equal(a, b)
    rng = np.random.default_rng(0)
    push = np.arange(n) < 2
    ends = {"terminated": 0, "truncated": 0}
    for _ in range(200):
        if kwargs.get("action_type") == "continuous":
            actions = np.where(push, 1e-3, rng.uniform(-1e-3, 1e-3, n))[:, None].astype(np.float32)
        else:
            actions = np.where(push, 2, rng.integers(0, 3, n))
        got, want = mine.step(actions), theirs.step(actions)
        np.testing.assert_array_equal(got[0], want[0])
        assert got[1].dtype == want[1].dtype
        np.testing.assert_allclose(got[1], want[1], rtol=1e-12 if backend == "analytic" else 0.0)
        for k, name in ((2, "terminated"), (3, "truncated")):
            np.testing.assert_array_equal(got[k], want[k])
            ends[name] += int(got[k].sum())
        same_info(got[4], want[4])
    assert ends["truncated"] >= 4
    if kwargs["task"] in ("v2v", "v2h"):
        assert ends["terminated"] >= 4  # the pushed envs slipped, each more than once


def test_the_vector_env_ends_where_each_cylinders_env_does_over_the_top():
    """Drawn cylinders rolled over the top near their hop speed: the vector env's contact check, within
    the step past each one's safe speed, ends each episode at the step, with the label, reward and info
    of an env built for that cylinder and started there."""
    theta0 = math.pi / 2 - 0.8
    cylinder = Plant().cylinder
    hop = math.sqrt(cylinder.g * cylinder.a / (cylinder.a**2 - cylinder.b**2))
    energy = cylinder.energy(math.pi / 2, 1.15 * hop)
    ranges = {"mass": (0.015, 0.025), "a": (0.030, 0.036), "friction": (0.5, 1.5)}
    venv = AnalyticVectorEnv(12, "h2v", starts=Starts(theta0, theta0, energy), ranges=ranges, episode_steps=50)
    _, start = venv.reset(seed=1)
    envs = [EllipticCylinderEnv(task="h2v", backend="analytic", plant=p, episode_steps=50) for p in venv.plants]
    for i, env in enumerate(envs):
        env.reset(options={"theta0": float(start["theta"][i]), "omega0": float(start["omega"][i])})
    live, labels = np.ones(12, dtype=bool), set()
    while live.any():
        _, reward, terminated, truncated, info = venv.step(np.ones(12, dtype=int))
        for i in np.flatnonzero(live):
            _, r, term, trunc, single = envs[i].step(1)
            assert (term, trunc) == (terminated[i], truncated[i]), i
            step = info["final_info"] if term or trunc else info
            assert step["contact"][i] == single["contact"] and reward[i] == pytest.approx(r, rel=1e-12)
            assert step["theta"][i] == pytest.approx(single["theta"], abs=1e-12)
            if term:
                labels.add(single["contact"])
            live[i] = not (term or trunc)
    assert labels  # some hopped or slipped: a test of the check, not of rolling alone


@pytest.mark.slow
def test_the_vector_env_builds_without_torch_or_sb3_and_the_sb3_adapter_still_loads_them():
    code = (
        "import sys; from mjcyl.vec_env import AnalyticVectorEnv; AnalyticVectorEnv(2).reset(seed=0); "
        "assert not {'torch', 'stable_baselines3'} & set(sys.modules), 'imported'; "
        "from mjcyl.vec_env import AnalyticVecEnv; assert 'stable_baselines3' in sys.modules; "
        "AnalyticVecEnv(2).reset()"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_the_safe_speed_is_the_brute_force_scans_at_most_a_grid_step_below():
    from reference import scan_safe_speed

    from analytic.plant import safe_speeds

    rng = np.random.default_rng(0)
    plants = [Plant(), Plant(friction=0.2), Plant(mass=10.0, a=1.0, b=0.1, tau_max=10.0), Plant(a=0.026, b=0.026)]
    plants += [
        Plant(mass=rng.uniform(0.015, 0.025), a=rng.uniform(0.028, 0.036), friction=rng.uniform(0.3, 1.5),
              rolling_resistance=rng.uniform(0, 2e-4), viscous=rng.uniform(0, 3e-5), actuator_lag=0.005)
        for _ in range(4)
    ]  # fmt: skip
    batch = safe_speeds(Plant.stack(plants))
    for plant, speed in zip(plants, batch, strict=True):
        scanned = scan_safe_speed(plant)
        assert speed == plant.safe_speed
        if math.isinf(scanned) or scanned == 0:
            assert speed == scanned
        else:
            assert scanned - 0.9 * 0.25 <= speed <= scanned  # conservative: it only adds checks


# -- one rule for a broken contact ---------------------------------------------------------------
def full_torque(env: gym.Env) -> tuple[float, int, bool, dict]:
    """Push with +τ_max to the end: the return, the steps, whether it terminated, the last info."""
    env.reset()
    total, steps = 0.0, 0
    while True:
        _, reward, terminated, truncated, info = env.step(2)
        total, steps = total + reward, steps + 1
        if terminated or truncated:
            return total, steps, terminated, info


def zero_torque_return(**kwargs) -> float:
    env = EllipticCylinderEnv(**kwargs)
    env.reset()
    return sum(env.step(1)[1] for _ in range(env.episode_steps))


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_a_broken_contact_terminates_the_episode_on_both_backends(backend):
    """v2v under full torque slips after 74 steps on the analytic model. MuJoCo's soft contact slides
    its 5 µm in a step already at step 63, over the top at 24 rad/s (0.92 x the hop speed) with N at
    0.27 m g, where the rolling model still holds with |F| at 0.66 μ N."""
    total, steps, terminated, info = full_torque(EllipticCylinderEnv(task="v2v", backend=backend))
    assert terminated and info["contact"] == "slipping" and steps == {"analytic": 74, "mujoco": 63}[backend]
    assert info["reward_charge"] < 0 and total < zero_torque_return(task="v2v", backend=backend)


@pytest.mark.parametrize("floor", [-math.inf, -10.0])
@pytest.mark.parametrize("reward", ["normalized", "graded", "basic", "ise"])
def test_a_cut_episode_returns_less_than_a_full_one(reward, floor):
    """The return of the episode cut at 74 steps (once 1536 in the ISE's units against zero torque's
    5055) is below that of doing nothing for the whole episode, for every reward, with or without a floor;
    with a floor (the least per-step reward exactly) it is at most n times it, below every full episode."""
    kwargs = {"task": "v2v", "backend": "analytic", "reward": reward}
    if math.isfinite(floor):
        kwargs["reward_floor"] = floor
    total, steps, terminated, _ = full_torque(EllipticCylinderEnv(**kwargs))
    assert total < zero_torque_return(**kwargs)
    assert terminated and steps == 74
    if math.isfinite(floor):
        assert total <= 2048 * floor
    best = {"ise": 0.0}.get(reward, 2.0)  # each reward's greatest, at the target at rest
    states = np.random.default_rng(0).uniform([-10, -30, -1e-3], [10, 30, 1e-3], (10000, 3)).T
    assert np.max(mjcyl.rewards.REWARDS[reward](*states, 3 * math.pi / 2, math.pi / 2)[0]) <= best


def test_sb3_bootstraps_a_time_limit_but_not_a_broken_contact():
    from mjcyl.vec_env import AnalyticVecEnv

    venv = AnalyticVecEnv(2, "v2v", episode_steps=80)
    venv.reset()
    for step in range(1, 81):
        _, _, dones, infos = venv.step(np.array([2, 1]))
        if step == 74:  # the pushed one slipped: a failure, no value after it
            assert dones.tolist() == [True, False] and infos[0]["TimeLimit.truncated"] is False
    assert dones.tolist() == [False, True] and infos[1]["TimeLimit.truncated"] is True


def test_a_cut_episodes_metrics_are_charged_below_standing_still():
    """The 74-step v2v episode under full torque: its ISE (a sum over 74 steps, 28 x shorter) once
    looked better than doing nothing; charged, its ISE, ITSE and band are at least standing at θ0
    for the whole episode, by hand: n + 1 samples of e0² Δt, and it never settled."""
    from mjcyl.rollout import rollout

    class Push(Controller):
        action_type = "discrete"

        def act(self, reading: Reading) -> int:
            return 2

    env = EllipticCylinderEnv(task="v2v")
    cut = rollout(env, Push()).metrics()
    e0, dt, n = math.pi, 0.01, env.episode_steps
    assert cut["ise"] >= (n + 1) * e0**2 * dt
    assert cut["itse"] >= e0**2 * dt * dt * n * (n + 1) / 2
    assert cut["error_band"] >= e0 and cut["settling_time"] is None


@pytest.mark.slow
def test_the_sensor_evaluation_reads_each_episodes_own_end():
    """The evaluation during training plays every cylinder once: a policy that slips off every one
    of them (pushing v2v) is charged as the metrics charge it, and beats nothing."""
    import types

    import torch

    from mjcyl.training.callbacks import SensorEvaluation

    push = types.SimpleNamespace(q_net=lambda obs: torch.tensor([[0.0, 0.0, 1.0]]).repeat(len(obs), 1))
    evaluation = SensorEvaluation.__new__(SensorEvaluation)
    evaluation.env_kwargs, evaluation.model = {"num_envs": 3, "task": "v2v"}, push
    result = evaluation.evaluate()
    assert result["ise"] >= 2049 * math.pi**2 * 0.01 and result["error_band"] >= math.pi
    assert result["settling_time"] is None and not result["beats_paper"]


def test_es_holds_a_cut_episode_at_the_farther_of_its_end_and_start():
    from mjcyl.training.es import charged

    theta = np.array([[0.0, 0.0], [0.5, 0.1], [9.0, 0.2], [9.0, 0.3]])  # env 0 ended after 1 step
    held = charged(theta, np.array([1, 3]), theta_ref=1.0)
    assert held[:, 0].tolist() == [0.0, 0.5, 0.0, 0.0] and held[:, 1].tolist() == theta[:, 1].tolist()


@pytest.mark.parametrize("steps", [60, 80])
def test_play_records_each_episode_to_its_own_end_as_the_env_plays_it(steps):
    """play (what the evaluations read) against one env per column, pushing v2v either way: it slips
    at step 74 (the episode's length then); in 60 steps it runs to the time limit, whose last state
    comes from final_info, not from the next episode's reset."""
    from mjcyl.vec_env import play

    env = AnalyticVectorEnv(2, "v2v", episode_steps=steps)
    obs, info = env.reset(seed=0)
    theta, tau, lengths = play(env, obs, info, lambda obs: np.array([2, 0]), steps)
    assert lengths.tolist() == [min(steps, 74)] * 2
    for column, action in enumerate((2, 0)):
        one = EllipticCylinderEnv(task="v2v", backend="analytic", episode_steps=steps)
        one.reset()
        for k in range(lengths[column]):
            info = one.step(action)[4]
            assert theta[k + 1, column] == info["theta"] and tau[k, column] == info["tau"]


def test_training_on_mujoco_charges_a_broken_contact_as_the_vector_env_does():
    """The fast config's MuJoCo training envs: a policy pushing v2v slips, and its episode's return
    (before the reward scale) is at most n times the floor, as on the analytic vector env: the floor
    is the env's, not a clip after it that would cancel the charge."""
    from analytic import Plant
    from mjcyl.tasks import TASKS
    from mjcyl.training import get_config
    from mjcyl.training.train import make_vec_env

    config = get_config("fast")
    for backend in ("analytic", "mujoco"):
        venv = make_vec_env(config, TASKS["v2v"], backend, Plant())
        venv.seed(0)
        venv.reset()
        total = np.zeros(venv.num_envs)
        for _ in range(config.episode_steps):
            _, reward, dones, infos = venv.step(np.full(venv.num_envs, 2))
            total += reward / config.reward_scale
            if dones.any():
                break
        first = np.flatnonzero(dones)
        assert first.size and not infos[first[0]]["TimeLimit.truncated"], backend
        assert total[first[0]] <= config.episode_steps * config.reward_floor, backend
