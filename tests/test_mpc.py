"""The MPC and TVLQR: their CasADi model against the analytic plant, their plans and their episodes."""

import numpy as np
import pytest

from mjcyl.control import Design, make_controller
from mjcyl.control.mpc import MPC, model
from mjcyl.control.tvlqr import TVLQR
from mjcyl.env import EllipticCylinderEnv
from mjcyl.rollout import rollout


def test_the_mpcs_model_is_the_analytic_plants_rates_and_contact_forces():
    env = EllipticCylinderEnv(task="h2v", backend="analytic", action_type="continuous", viscous=2e-5, a=0.04)
    plant = env.plant
    rates, forces = model(Design.of(env))
    rng = np.random.default_rng(0)
    for theta, omega, tau in zip(
        rng.uniform(-7, 7, 50), rng.uniform(-15, 15, 50), rng.uniform(-1e-3, 1e-3, 50), strict=True
    ):
        accel = float(rates([theta, omega], tau)[1])
        ours = plant.cylinder.acceleration(theta, omega, tau - plant.viscous * omega)
        assert accel == pytest.approx(ours, rel=1e-10, abs=1e-9)
        normal, friction = (float(v) for v in forces([theta, omega], tau))
        n_ref, f_ref = plant.contact_forces(theta, omega, (tau,))
        assert normal == pytest.approx(n_ref, rel=1e-10) and friction == pytest.approx(f_ref, rel=1e-10, abs=1e-12)


@pytest.mark.slow
def test_the_mpc_brakes_into_v2h_within_its_limits():
    env = EllipticCylinderEnv(task="v2h", backend="analytic", action_type="continuous", episode_steps=80)
    controller = MPC(Design.of(env), horizon=0.6)  # v2h brakes within 0.6 s; the default 1.2 s is h2h's
    traj = rollout(env, controller)
    assert traj.failed is None and np.all(np.abs(traj.tau) <= env.tau_max)
    assert abs(traj.theta[-1] - env.theta_ref) < 0.02  # settled by 0.8 s (SU: 0.69 s, the DP: 0.61 s)
    planned_x, planned_u = controller._plan
    normal, _ = model(Design.of(env))[1](planned_x[:, :-1], planned_u[None, :])
    assert np.all(np.asarray(normal) >= 0.1 * env.plant.mass * env.plant.g - 1e-9)


def test_the_mpc_refuses_a_field_and_discrete_actions():
    with pytest.raises(ValueError, match="torque actuator"):
        make_controller("mpc", EllipticCylinderEnv(task="h2v", action_type="continuous", actuation="field"))
    with pytest.raises(ValueError, match="play torques"):
        make_controller("mpc", EllipticCylinderEnv(task="h2v", action_type="discrete"))


def test_tvlqr_tries_longer_plans_then_sus_swing_up_where_ipopt_finds_none_and_names_them(monkeypatch):
    """Where IPOPT finds no plan that ends at rest in 2 s (some of h2h's random starts), 3 s and then
    4 s are tried, and only then the three again from SU's swing-up; where none of them has one, one
    line names the three and IPOPT's starts."""
    import mjcyl.control.tvlqr as tvlqr

    asked: list[tuple[int, bool]] = []
    monkeypatch.setattr(tvlqr, "_plan", lambda design, x0, n, from_su: asked.append((n, from_su)))  # None: no plan
    env = EllipticCylinderEnv(task="h2h", backend="analytic", action_type="continuous")
    with pytest.raises(RuntimeError, match=r"to 3\.14159 rad at rest in 2 s or 3 or 4 s, .* and SU's swing-up$"):
        TVLQR(Design.of(env))
    assert asked == [(200, False), (300, False), (400, False), (200, True), (300, True), (400, True)]  # steps of 10 ms


@pytest.mark.slow
def test_sus_swing_up_gives_ipopt_a_plan_where_the_line_and_the_soft_plan_give_none(monkeypatch):
    """From 0.325 rad, one of h2h's random starts (mjcyl score), IPOPT finds no plan in 2, 3 or 4 s
    from either of its first two starts (measured: 64 s of tries); from SU's swing-up (which settles
    there by 1.51 s) it finds a 2 s one, and the TVLQR along it settles by 1.2 s on a hold within
    1 mrad."""
    import mjcyl.control.tvlqr as tvlqr

    env = EllipticCylinderEnv(task="h2h", backend="analytic", action_type="continuous", theta0=0.325)
    design, plan = Design.of(env), tvlqr._plan
    # only the tries from SU's swing-up: the others find none from here, and take a minute
    monkeypatch.setattr(tvlqr, "_plan", lambda design, x0, n, from_su: plan(design, x0, n, True) if from_su else None)
    controller = TVLQR(design)
    assert len(controller.u_plan) == 200 and np.allclose(controller.x_plan[:, -1], [np.pi, 0.0], atol=1e-6)
    assert np.all(np.abs(controller.u_plan) <= env.tau_max + 1e-8)  # IPOPT relaxes bounds by 1e-8
    metrics = rollout(env, controller).metrics()
    assert metrics["settling_time"] <= 1.2 and metrics["error_band"] <= 1e-3, metrics


@pytest.fixture(scope="module")
def v2h_tvlqr() -> tuple[EllipticCylinderEnv, TVLQR]:
    """The TVLQR for v2h from a start rolling away from the target at 1.5 rad/s, and its env: its plan
    is IPOPT's 6-10 s, solved once for the tests below."""
    env = EllipticCylinderEnv(task="v2h", backend="analytic", action_type="continuous", omega0=-1.5)
    return env, TVLQR(Design.of(env))


@pytest.mark.slow
def test_tvlqrs_plan_ends_at_rest_on_target_and_its_last_gain_is_the_targets_lqr(v2h_tvlqr):
    env, controller = v2h_tvlqr
    x, u = controller.x_plan, controller.u_plan
    assert x[:, 0] == pytest.approx([env.theta0, env.omega0])
    assert x[:, -1] == pytest.approx([env.theta_ref, 0.0], abs=1e-9)
    assert np.all(np.abs(u) <= env.tau_max * (1 + 1e-4))  # IPOPT relaxes bounds a hair; what is played is clipped
    normal, _ = model(Design.of(env))[1](x[:, :-1], u[None, :])
    assert np.all(np.asarray(normal) >= 0.1 * env.plant.mass * env.plant.g - 1e-9)
    # at rest on the target the recursion's fixed point is the infinite-horizon LQR (lqr.py, on the
    # plant's own 1 ms map): the last gains, on the model's 5 ms RK4, agree with it
    np.testing.assert_allclose(controller.gains[-1], controller.K_ref, rtol=1e-3)


@pytest.mark.slow
def test_tvlqr_is_within_1_percent_of_the_dp_and_holds_within_1_mrad(v2h_tvlqr):
    env, controller = v2h_tvlqr
    traj = rollout(env, controller)
    discrete = EllipticCylinderEnv(task="v2h", backend="analytic", omega0=env.omega0)  # a plan from rest: 1.24 x
    dp = rollout(discrete, make_controller("dp", discrete, progress=False)).metrics()["ise"]
    metrics = traj.metrics()
    assert metrics["ise"] <= 1.01 * dp and metrics["error_band"] < 1e-3, (metrics, dp)
