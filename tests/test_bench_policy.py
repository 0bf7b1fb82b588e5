"""The shipped bench policy (mjcyl/policies/bench.zip, issue 31): one file for every task and target.
It is read as plain data and acts as SB3's own load of it does; played as `--controller bench`, it holds a
lab-set cylinder with the lab's sensor on a paper task, and a random target of mjcyl.lab.TARGETS more
than half a turn away. (The goals' figures over the whole sets: scripts/bench_goals.py, docs/bench-goals.)"""

import math

import numpy as np
import pytest

from mjcyl.control import make_controller
from mjcyl.control.policy_file import read_policy
from mjcyl.control.shipped import BENCH, shipped_policy
from mjcyl.control.trained import INFERENCE_ONLY, algorithm_class, policy_actions
from mjcyl.env import EllipticCylinderEnv
from mjcyl.lab import LAB, TARGETS
from mjcyl.study.robustness import lab_cases, run_case, target_cases

PATH = shipped_policy("h2v", BENCH)


def test_the_bench_policy_is_read_as_plain_data_and_acts_as_sb3_loads_it():
    """Bit for bit on 4000 observations (θ_ref, 8 angle readings, 8 torques in τ_max): the plain reading
    against TD3's own load, which unpickles (the file is ours)."""
    safe = read_policy(PATH)
    trusted = algorithm_class("td3").load(PATH, device="cpu", custom_objects=INFERENCE_ONLY)
    assert safe.spec.features == "bench" and safe.mjcyl == trusted.mjcyl and safe.mjcyl["config"] == "bench"
    history = safe.spec.features_kwargs["history"]
    rng = np.random.default_rng(2)
    refs = rng.uniform(-2 * math.pi, 3 * math.pi, (4000, 1))
    angles = refs + rng.normal(0.0, 1.0, (4000, 1)) + np.cumsum(rng.normal(0.0, 0.05, (4000, history)), axis=1)
    obs = np.hstack([refs, angles, rng.uniform(-1.0, 1.0, (4000, history))]).astype(np.float32)
    wanted = trusted.predict(obs, deterministic=True)[0][:, 0]
    np.testing.assert_array_equal(policy_actions(safe, obs), wanted)


def test_controller_bench_is_the_shipped_file_on_any_task():
    """`--controller bench` plays bench.zip on every task, reads no rate (it differences its readings),
    and is TD3's controller of that file: `--controller td3 --policy bench` is the same."""
    for task in ("v2v", "h2h"):
        env = EllipticCylinderEnv(task=task, backend="analytic", action_type="continuous")
        controller = make_controller(BENCH, env)
        assert controller.path == PATH and controller.history > 0 and not controller.reads_rate
        assert make_controller("td3", env, policy=BENCH).path == PATH
    with pytest.raises(ValueError, match="robust"):
        make_controller(BENCH, env, policy="robust")


@pytest.mark.slow
def test_the_bench_policy_holds_a_lab_cylinder_and_a_far_random_target():
    """The lab set's first cylinder on h2v with its sensor (2 mrad, 0.05 rad/s, one step late) and 5 ms of
    lag, and the first random target over half a turn from its start (the set's own cylinder, sensor and
    lag): each within 0.02 rad of its target from 3 s to the end, by the true state, contact kept."""
    lab = lab_cases(BENCH, "h2v", "analytic", lab=LAB, policy=str(PATH))[0]
    far = next(c for c in target_cases(BENCH, "h2v", "analytic", TARGETS, policy=str(PATH))
               if abs(c.theta_ref - c.theta0) > math.pi)  # fmt: skip
    for case in (lab, far):
        result = run_case(case)
        assert result["success"] and not result["broke"], (case, result)
