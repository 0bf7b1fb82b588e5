"""The shipped DQN policies: each plays its task on both backends within 10 % of the DP optimum's ISE
and beats the paper's DQN (settling time, and ISE where the paper gives one)."""

import pytest

from mjcyl.control import make_controller
from mjcyl.control.dp import cached_solve
from mjcyl.env import EllipticCylinderEnv
from mjcyl.paper import PAPER_RL, beats_paper_rl
from mjcyl.rollout import rollout
from mjcyl.tasks import TASKS


@pytest.fixture(scope="module")
def dp_ise(tmp_path_factory):
    directory = tmp_path_factory.mktemp("dp-cache")
    cache = {}

    def ise(task: str, backend: str) -> float:
        if (task, backend) not in cache:
            env = EllipticCylinderEnv(task=task, backend=backend)
            solution = cached_solve(env.plant, env.theta0, env.theta_ref, progress=False, directory=directory)
            from mjcyl.control.dp import DPController

            cache[task, backend] = rollout(env, DPController(solution)).metrics()["ise"]
        return cache[task, backend]

    return ise


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
@pytest.mark.parametrize("task", sorted(TASKS))
def test_shipped_policy_is_near_the_optimum_and_beats_the_paper(task, backend, dp_ise):
    env = EllipticCylinderEnv(task=task, backend=backend)
    controller = make_controller("dqn", env)
    assert controller.meta["task"] == task and controller.meta["config"] in ("fast", "paper")
    metrics = rollout(env, controller).metrics()
    assert metrics["ise"] <= 1.10 * dp_ise(task, backend), metrics
    assert beats_paper_rl(task, metrics), (metrics, PAPER_RL[task])
