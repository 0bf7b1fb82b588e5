"""The shipped policies. The DQNs: each plays its task on both backends within 10 % of the DP
optimum's ISE and beats the paper's DQN (settling time, and ISE where the paper gives one); the
robust ones hold lab cylinders with the lab's sensor, and the nominal one near the DP. The smooth
(continuous-torque) ones meet the goals of docs/training.md on both backends."""

import pytest

from mjcyl.control import make_controller
from mjcyl.control.dp import cached_solve
from mjcyl.control.shipped import shipped_continuous
from mjcyl.env import EllipticCylinderEnv
from mjcyl.lab import SUCCESS_BY
from mjcyl.paper import PAPER_RL, beats_paper_rl
from mjcyl.rollout import rollout
from mjcyl.study.robustness import lab_cases, run_case
from mjcyl.tasks import TASKS
from mjcyl.wrappers import Latency

# The robust policies' nominal ISE against the DP's: the goal is 1.15 (measured: docs/robustness.md)
NOMINAL_ISE_LIMIT = {"v2v": 1.15, "h2v": 1.15, "h2h": 1.15, "v2h": 1.15}
# The smooth policies' goal is 1.05 x the DP with 21 torque levels, whose ISE is within 0.05 % of the
# three-level DP's on every task (docs/controllers.md: 0.9996-1.0001): the three-level table, which
# the DQN tests solve anyway, stands in for it at the lowest of those ratios.
SMOOTH_ISE_LIMIT = 1.05 * 0.9996
SMOOTH_BAND = 0.002  # rad: the error band in the hold


@pytest.fixture(scope="module")
def dp_ise():
    """The DP's ISE per (task, backend), from the run's shared cache (conftest.py)."""
    cache = {}

    def ise(task: str, backend: str) -> float:
        if (task, backend) not in cache:
            env = EllipticCylinderEnv(task=task, backend=backend)
            solution = cached_solve(env.plant, env.theta0, env.theta_ref, progress=False)
            from mjcyl.control.dp import DPController

            cache[task, backend] = rollout(env, DPController(solution)).metrics()["ise"]
        return cache[task, backend]

    return ise


@pytest.fixture(scope="module")
def dqn_episode():
    """The shipped DQN's episode per (task, backend): its controller and metrics, played once."""
    cache = {}

    def episode(task: str, backend: str) -> tuple:
        if (task, backend) not in cache:
            env = EllipticCylinderEnv(task=task, backend=backend)
            controller = make_controller("dqn", env)
            cache[task, backend] = controller, rollout(env, controller).metrics()
        return cache[task, backend]

    return episode


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
@pytest.mark.parametrize("task", sorted(TASKS))
@pytest.mark.slow
def test_shipped_policy_is_near_the_optimum_and_beats_the_paper(task, backend, dp_ise, dqn_episode):
    controller, metrics = dqn_episode(task, backend)
    assert controller.meta["task"] == task and controller.meta["config"] in ("fast", "paper")
    assert metrics["ise"] <= 1.10 * dp_ise(task, backend), metrics
    assert beats_paper_rl(task, metrics), (metrics, PAPER_RL[task])


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
@pytest.mark.parametrize("task", sorted(TASKS))
@pytest.mark.slow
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


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
@pytest.mark.parametrize("task", sorted(TASKS))
@pytest.mark.slow
def test_shipped_smooth_policy_meets_its_goals(task, backend, dp_ise, dqn_episode):
    """The continuous-torque policy shipped for the task (the best algorithm's): ISE within 5 % of
    the optimum, a hold within 2 mrad, settled no later than the paper's RL, a tenth of the shipped
    DQN's torque variation or less, and still held with one step of sensor latency (by 3 s, as the
    lab set's success)."""
    algo = shipped_continuous(task)
    assert algo is not None, f"no continuous policy is shipped for {task}"
    env = EllipticCylinderEnv(task=task, backend=backend, action_type="continuous")
    controller = make_controller(algo, env)
    assert controller.meta["task"] == task and controller.meta["algo"] == algo
    metrics = rollout(env, controller).metrics()
    assert metrics["ise"] <= SMOOTH_ISE_LIMIT * dp_ise(task, backend), metrics
    assert metrics["error_band"] <= SMOOTH_BAND, metrics
    assert metrics["settling_time"] is not None and metrics["settling_time"] <= PAPER_RL[task].settling_time, metrics
    dqn = dqn_episode(task, backend)[1]
    assert metrics["torque_variation"] <= dqn["torque_variation"] / 10, (metrics, dqn["torque_variation"])
    late = rollout(Latency(env, 1), controller).metrics()
    assert late["settling_time"] is not None and late["settling_time"] <= SUCCESS_BY, late
