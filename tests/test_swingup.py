"""SU (swing-up + LQR): settles every task on both backends at least as well as the paper's SU."""

import math

import pytest

from mjcyl.control import Quantized, SwingUpLQR
from mjcyl.control.base import Reading
from mjcyl.control.swingup import _next_upright
from mjcyl.env import EllipticCylinderEnv
from mjcyl.rollout import rollout

# The paper's SU, m 20 g, a 34 mm, b 26 mm (Tables 3 and 4): settling time [s] and ISE [rad² s].
PAPER_SETTLING = {"v2v": 0.72, "h2v": 1.45, "h2h": 2.43, "v2h": 1.20}
PAPER_ISE = {"h2v": 3.09, "h2h": 12.87}


@pytest.mark.parametrize("action_type", ["continuous", "discrete"])
@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
@pytest.mark.parametrize("task", sorted(PAPER_SETTLING))
@pytest.mark.slow
def test_su_settles_at_least_as_well_as_the_paper(task, backend, action_type):
    env = EllipticCylinderEnv(task=task, backend=backend, action_type=action_type)
    su = SwingUpLQR(env.plant, env.theta_ref)
    controller = su if action_type == "continuous" else Quantized(su, env.tau_max)
    traj = rollout(env, controller)
    m = traj.metrics()
    assert not traj.diverged and len(traj.tau) == 2048
    assert m["settling_time"] is not None and m["settling_time"] <= PAPER_SETTLING[task]
    if task in PAPER_ISE:
        assert m["ise"] <= PAPER_ISE[task]
    assert max(abs(t) for t in traj.tau) <= env.tau_max


def test_lqr_takes_over_only_inside_its_region():
    env = EllipticCylinderEnv(task="h2v", backend="analytic", action_type="continuous")
    su = SwingUpLQR(env.plant, env.theta_ref)
    assert su.blend(env.theta_ref, 0.0) == 1.0
    assert su.blend(env.theta0, 0.0) == 0.0
    assert su.act(Reading(env.theta_ref, 0.0, 0.0, env.theta_ref)) == pytest.approx(
        0.0, abs=1e-15
    )  # at rest on target: nothing to do


def test_waypoints_are_the_uprights_ahead():
    assert _next_upright(0.0, math.pi) == pytest.approx(math.pi / 2)  # h2h: the barrier
    assert _next_upright(0.0, math.pi / 2) == pytest.approx(math.pi / 2)  # h2v: the target
    assert _next_upright(math.pi / 2, math.pi) is None  # v2h: the start is behind
    assert _next_upright(math.pi / 2, 3 * math.pi / 2) == pytest.approx(3 * math.pi / 2)
    assert _next_upright(2.0, 0.0) == pytest.approx(math.pi / 2)  # backwards
    assert _next_upright(0.5, 1.0) is None


def test_unreachable_target_is_a_clear_error():
    env = EllipticCylinderEnv(task="h2v", backend="analytic", theta_ref=0.6)  # tau_p(0.6) > tau_max
    with pytest.raises(ValueError, match="holding torque"):
        SwingUpLQR(env.plant, env.theta_ref)


@pytest.mark.parametrize(
    "values",
    [
        {"viscous": 3e-5},
        {"rolling_resistance": 3e-4},
        {"actuator_lag": 0.01},
        {"actuation": "field", "magnet_angle": 0.5},
    ],
    ids=lambda v: next(iter(v)),
)
def test_su_settles_on_a_real_plant(values):
    """Its losses fed back, its LQR on the lagged map, its torque turned into a field angle."""
    env = EllipticCylinderEnv(task="h2v", backend="analytic", action_type="continuous", **values)
    metrics = rollout(env, SwingUpLQR(env.plant, env.theta_ref)).metrics()
    assert metrics["settling_time"] is not None and metrics["settling_time"] < 5.0, metrics


def test_su_feeds_the_losses_back():
    """Without the feedback the energy it pumps falls short by the losses: the swing-up takes longer."""
    env = EllipticCylinderEnv(task="h2h", backend="analytic", action_type="continuous", viscous=3e-5)
    su = SwingUpLQR(env.plant, env.theta_ref)
    blind = SwingUpLQR(env.plant.replace(viscous=0.0), env.theta_ref)
    fed, unfed = rollout(env, su).metrics(), rollout(env, blind).metrics()
    assert fed["ise"] < unfed["ise"], (fed["ise"], unfed["ise"])
