"""The shipped DQN policies: each plays its task on both backends within 10 % of the DP optimum's ISE
and beats the paper's DQN (settling time, and ISE where the paper gives one); the robust ones hold
lab cylinders with the lab's sensor, and the nominal one near the DP."""

import pytest

from mjcyl.control import make_controller
from mjcyl.control.dp import cached_solve
from mjcyl.env import EllipticCylinderEnv
from mjcyl.paper import PAPER_RL, beats_paper_rl
from mjcyl.robustness import lab_cases, run_case
from mjcyl.rollout import rollout
from mjcyl.tasks import TASKS

# The robust policies' nominal ISE against the DP's: the goal is 1.15 (measured: docs/robustness.md)
NOMINAL_ISE_LIMIT = {"v2v": 1.15, "h2v": 1.15, "h2h": 1.15, "v2h": 1.15}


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


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
@pytest.mark.parametrize("task", sorted(TASKS))
def test_shipped_robust_policy_holds_lab_cylinders_and_the_nominal_one(task, backend, dp_ise):
    """The robust DQN (mjcyl/policies/<task>-robust.zip), played as shipped: on the nominal cylinder
    without noise within 15 % of the DP's ISE, and settled by 3 s on two lab cylinders with the lab's
    sensor (2 mrad, 0.05 rad/s, 1 step late) and actuator lag (the whole lab set: mjcyl robustness)."""
    env = EllipticCylinderEnv(task=task, backend=backend)
    controller = make_controller("dqn", env, policy="robust")
    assert controller.meta["task"] == task and controller.meta["config"].startswith("robust")  # h2v: "robust-b"
    assert rollout(env, controller).metrics()["ise"] <= NOMINAL_ISE_LIMIT[task] * dp_ise(task, backend)
    for case in lab_cases("dqn", task, backend, policy=str(controller.path))[:2]:
        result = run_case(case)
        assert result["success"], (case, result)
