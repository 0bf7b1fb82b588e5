"""DP: the grid operators, optimality against SU, convergence under refinement, the cache."""

import concurrent.futures
import functools
import threading
import time

import numpy as np
import pytest

from mjcyl.control import Quantized, SwingUpLQR, dp
from mjcyl.env import EllipticCylinderEnv
from mjcyl.rollout import rollout

SMALL = (201, 101)  # coarse but enough to beat SU everywhere; the default grid is tested in scripts/


@functools.cache
def ideal(task: str, shape: tuple[int, int]) -> dp.DPSolution:
    """The ideal plant's optimum for `task` on a `shape` grid, solved once for this file (the MuJoCo
    env's plant is the same value, so its tests play the same table)."""
    env = EllipticCylinderEnv(task=task, backend="analytic")
    grid = dp.default_grid(env.plant, env.theta0, env.theta_ref, shape)
    return dp.solve(env.plant, env.theta_ref, grid, progress=False)


@pytest.fixture(scope="module")
def h2v():
    return EllipticCylinderEnv(task="h2v", backend="analytic"), {
        shape: ideal("h2v", shape) for shape in (SMALL, (401, 201))
    }


def test_transition_rows_are_bilinear_weights_of_the_exact_map():
    env = EllipticCylinderEnv(task="h2v", backend="analytic")
    grid = dp.Grid(-1.0, 2.0, 31, 8.0, 21)
    matrices = [per_act[0] for per_act in dp.transition_matrices(env.plant, grid)]  # no lag: one actuator node
    theta, omega = (x.ravel() for x in np.meshgrid(grid.theta, grid.omega, indexing="ij"))
    for level, p in zip(dp.ACTIONS, matrices, strict=True):
        np.testing.assert_allclose(p.sum(axis=1).A.ravel(), 1.0, rtol=1e-12)
        # bilinear interpolation is exact on a function linear in θ and ω: recover the landing point
        t1, w1, _ = env.cylinder.advance(theta, omega, 0.0, level * env.tau_max)
        inside = (t1 > grid.theta_lo) & (t1 < grid.theta_hi) & (np.abs(w1) < grid.omega_max)
        np.testing.assert_allclose((p @ theta)[inside], t1[inside], atol=1e-12)
        np.testing.assert_allclose((p @ omega)[inside], w1[inside], atol=1e-12)


@pytest.mark.slow
def test_dp_refinement_changes_the_closed_loop_ise_little(h2v):
    env, solutions = h2v
    ises = [rollout(env, dp.DPController(s)).metrics()["ise"] for s in solutions.values()]
    assert abs(ises[1] - ises[0]) / ises[1] < 0.05  # 201 -> 401: ~4 %; scripts/dp_convergence.py: < 1 % at 801
    for solution, ise in zip(solutions.values(), ises, strict=True):
        assert solution.value(env.theta0, 0.0) == pytest.approx(ise, rel=0.06)  # the grid's own estimate


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
@pytest.mark.parametrize("task", ["v2v", "h2v", "h2h", "v2h"])
@pytest.mark.slow
def test_dp_beats_su_on_the_same_three_actions(task, backend):
    env = EllipticCylinderEnv(task=task, backend=backend)
    assert env.plant == EllipticCylinderEnv(task=task, backend="analytic").plant
    optimum = rollout(env, dp.DPController(ideal(task, SMALL)))
    su = rollout(env, Quantized(SwingUpLQR(env.plant, env.theta_ref), env.tau_max))
    m_dp, m_su = optimum.metrics(), su.metrics()
    assert m_dp["settling_time"] is not None
    assert m_dp["ise"] < 0.8 * m_su["ise"]


def test_cache_stores_once_and_keys_on_the_parameters(tmp_path, monkeypatch):
    env = EllipticCylinderEnv(task="v2h", backend="analytic")
    args = (env.plant, env.theta0, env.theta_ref)
    first = dp.cached_solve(*args, shape=(61, 31), progress=False, directory=tmp_path)
    files = list((tmp_path / "dp").glob("*.npz"))
    assert len(files) == 1
    with monkeypatch.context() as patch:
        patch.setattr(dp, "solve", lambda *a, **k: pytest.fail("solved again instead of loading the cache"))
        again = dp.cached_solve(*args, shape=(61, 31), progress=False, directory=tmp_path)
    np.testing.assert_array_equal(again.q, first.q)
    other = EllipticCylinderEnv(task="v2h", backend="analytic", mass=0.025)
    dp.cached_solve(other.plant, other.theta0, other.theta_ref, shape=(61, 31), progress=False, directory=tmp_path)
    assert len(list((tmp_path / "dp").glob("*.npz"))) == 2


def test_a_table_asked_for_twice_at_once_is_solved_once(tmp_path, monkeypatch):
    """Two askers at once (two threads here: a flock holds between any two opens of the file, so this is
    what two of a study's workers see): one solves, the other waits and reads its table; no lock is left."""
    env = EllipticCylinderEnv(task="v2h", backend="analytic")
    solve, solved = dp.solve, []

    def slow_solve(*args, **kwargs):
        solved.append(threading.get_ident())
        time.sleep(0.5)  # long enough for the other to arrive while this one solves
        return solve(*args, **kwargs)

    monkeypatch.setattr(dp, "solve", slow_solve)
    ask = functools.partial(dp.cached_solve, env.plant, env.theta0, env.theta_ref, (21, 11), progress=False)
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        first, second = pool.map(lambda _: ask(directory=tmp_path), range(2))
    assert len(solved) == 1
    np.testing.assert_array_equal(first.q, second.q)
    assert [path.suffix for path in (tmp_path / "dp").iterdir()] == [".npz"]


@pytest.mark.slow
def test_dp_under_lag_follows_the_actuator_and_beats_a_lag_blind_dp():
    """With lag the actuator's torque is a third grid axis; the controller follows it from its own
    commands exactly as the plant does, and the lag-aware optimum beats the optimum of the ideal plant."""
    env = EllipticCylinderEnv(task="h2v", backend="analytic", actuator_lag=0.02)
    aware = dp.solve(
        env.plant, env.theta_ref, dp.default_grid(env.plant, env.theta0, env.theta_ref, SMALL), progress=False
    )
    assert aware.q.shape == (3, *SMALL, dp.LAG_NODES)
    controller = dp.DPController(aware, env.plant)
    traj = rollout(env, controller)
    assert controller.applied == pytest.approx(traj.info[-1]["tau_applied"], abs=1e-15)
    assert env.plant.replace(actuator_lag=0.0) == EllipticCylinderEnv(task="h2v", backend="analytic").plant
    blind = ideal("h2v", SMALL)
    m_aware, m_blind = traj.metrics(), rollout(env, dp.DPController(blind)).metrics()
    assert m_aware["ise"] < 0.97 * m_blind["ise"] and m_aware["settling_time"] <= m_blind["settling_time"]


@pytest.mark.parametrize("values", [{"viscous": 3e-5}, {"actuation": "field"}, {"rolling_resistance": 3e-4}])
@pytest.mark.slow
def test_dp_solves_the_real_plant_and_beats_su_there(values):
    env = EllipticCylinderEnv(task="h2v", backend="analytic", **values)
    grid = dp.default_grid(env.plant, env.theta0, env.theta_ref, SMALL)
    optimum = rollout(env, dp.DPController(dp.solve(env.plant, env.theta_ref, grid, progress=False))).metrics()
    su = rollout(env, Quantized(SwingUpLQR(env.plant, env.theta_ref, field_angle=False), env.tau_max)).metrics()
    assert optimum["settling_time"] is not None and optimum["ise"] < su["ise"], (optimum, su)


def test_a_lagged_field_is_refused_by_name():
    env = EllipticCylinderEnv(task="h2v", backend="analytic", actuation="field", actuator_lag=0.005)
    with pytest.raises(ValueError, match="lag with a torque source only"):
        dp.default_grid(env.plant, env.theta0, env.theta_ref, SMALL)


def test_more_torque_levels_never_cost_more_and_play_those_torques(h2v):
    """Five levels hold the three (−1, 0, +1 τ_max): value iteration over a superset of actions can
    only lower the value, node by node; the controller plays the five torques as continuous ones."""
    env, solutions = h2v
    assert dp.torque_levels(3) == dp.ACTIONS and dp.torque_levels(5) == (-1.0, -0.5, 0.0, 0.5, 1.0)
    for bad in (1, 4, 3.0):
        with pytest.raises(ValueError, match="odd integer >= 3"):
            dp.torque_levels(bad)
    three = solutions[SMALL]
    five = dp.solve(env.plant, env.theta_ref, three.grid, progress=False, levels=5)
    assert five.q.shape[0] == 5 and five.levels == dp.torque_levels(5)
    v3, v5 = three.q.min(axis=0), five.q.min(axis=0)
    assert np.all(v5 <= v3 * (1 + 1e-5) + 1e-7)  # float32 sums: equal up to rounding where nothing is gained
    assert np.mean(v5 < v3 * (1 - 1e-4)) > 0.01  # and lower somewhere: the half torques are used
    with pytest.raises(ValueError, match="plays continuous torques"):
        dp.DPController(five, env.plant)
    continuous = EllipticCylinderEnv(task="h2v", backend="analytic", action_type="continuous")
    traj = rollout(continuous, dp.DPController(five, env.plant, continuous=True))
    assert set(np.round(traj.tau / env.tau_max, 6)) <= {-1.0, -0.5, 0.0, 0.5, 1.0}  # as float32 actions
    assert np.any(np.isclose(np.abs(traj.tau), 0.5 * env.tau_max, rtol=1e-6))
    assert traj.metrics()["settling_time"] is not None
