"""The MJX vector env (mjcyl.vec_mjx) against the C engine's (mjcyl.vec_mujoco), on the CPU: the same model,
the same actions, each step's state, contact labels and reward beside the C engine's."""

import importlib.util
import math
import sys

import numpy as np
import pytest

from analytic import Plant
from mjcyl.vec_env import Starts
from mjcyl.vec_mujoco import MujocoVectorEnv
from mjcyl.vectors import vector_env

# found, not imported: JAX takes seconds to import, and only the worker that runs this file should pay them
pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("mujoco.mjx") is None, reason="the MJX backend is optional: pip install 'mjcyl[gpu]'"
)

N = 6


@pytest.fixture(scope="module")
def pair():
    """An MJX vector env and the C one on the ideal plant (MJX compiles its step once: about 15 s here)."""
    return vector_env(N, "h2v", backend="mjx"), MujocoVectorEnv(N, "h2v", threads=1)


@pytest.mark.slow
def test_a_bang_bang_episode_follows_the_c_engine_within_1e_6_rad(pair):
    """Two envs bang-bang (full torque 30 steps each way, three times), four at random, 90 steps from
    h2v's start: every step's θ within 1e-6 rad of the C engine's (measured: 7e-13), the same labels."""
    mjx, c = pair
    mjx.starts = c.starts = None
    for env in pair:
        env.reset(seed=0)
    rng, worst = np.random.default_rng(0), 0.0
    for k in range(90):
        bang = 2 if (k // 30) % 2 == 0 else 0
        actions = np.where(np.arange(N) < 2, bang, rng.integers(0, 3, N))
        (*_, reward, _, _, info), (*_, c_reward, _, _, c_info) = mjx.step(actions), c.step(actions)
        worst = max(worst, float(np.abs(info["theta"] - c_info["theta"]).max()))
        assert list(info["contact"]) == list(c_info["contact"]), k
        np.testing.assert_allclose(reward, c_reward, rtol=1e-6, atol=1e-9)
        for name in ("omega", "x", "z"):
            np.testing.assert_allclose(info[name], c_info[name], rtol=0, atol=1e-6, err_msg=name)
    assert worst <= 1e-6, worst


@pytest.mark.slow
def test_hops_and_slips_start_within_a_control_step_of_the_c_engines(pair):
    """Started 0.3 rad before the top with up to 1.5 x the hop speed's energy, full torque on: one env
    lifts off at once, three slip later (at steps 27-33); each episode ends (its label, its step) within one
    control step of the C engine's."""
    cylinder = Plant().cylinder
    hop = math.sqrt(cylinder.g * cylinder.a / (cylinder.a**2 - cylinder.b**2))
    theta0 = math.pi / 2 - 0.3
    for env in pair:
        env.starts = Starts(theta0, theta0, cylinder.energy(math.pi / 2, 1.5 * hop))
        env.reset(seed=2)
    ends: list[dict] = [{}, {}]
    for k in range(60):
        for env, seen in zip(pair, ends, strict=True):
            _, _, terminated, _, info = env.step(np.full(N, 2))
            for i in np.flatnonzero(terminated):
                seen.setdefault(int(i), (k, info["final_info"]["contact"][i]))
    assert set(ends[0]) == set(ends[1]) and {label for _, label in ends[1].values()} == {"airborne", "slipping"}
    for i, (c_k, c_label) in ends[1].items():
        k, label = ends[0][i]
        assert abs(k - c_k) <= 1 and label == c_label, (i, ends)


def test_what_mjx_refuses_it_says(monkeypatch):
    with pytest.raises(ValueError, match="batches one model: no ranges"):
        vector_env(2, backend="mjx", ranges={"mass": (0.015, 0.025)})
    with pytest.raises(ValueError, match="no slew-limited torque"):
        vector_env(2, backend="mjx", tau_rate_max=0.05)
    monkeypatch.setitem(sys.modules, "mujoco.mjx", None)  # as where it is not installed
    with pytest.raises(ImportError, match=r'pip install "mjcyl\[gpu\]"'):
        vector_env(2, backend="mjx")
