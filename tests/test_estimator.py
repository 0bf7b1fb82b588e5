"""The Kalman filter for the angle-only sensor: its speed against the true one, and controllers on it."""

import numpy as np
import pytest

from mjcyl.control import SwingUpLQR
from mjcyl.control.estimator import Estimated, KalmanEstimator, torque_of
from mjcyl.env import EllipticCylinderEnv
from mjcyl.evaluate import evaluate
from mjcyl.rollout import rollout
from mjcyl.wrappers import AngleOnly, SensorNoise

SIGMA = 2e-3  # rad: the angle sensor's noise


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
@pytest.mark.slow
def test_the_filter_tracks_the_true_speed_from_noisy_angles(backend):
    env = EllipticCylinderEnv(task="h2v", backend=backend, action_type="continuous")
    estimator = KalmanEstimator(env.plant, SIGMA)
    estimates = []
    update = estimator.update
    estimator.update = lambda theta: estimates.append(update(theta)) or estimates[-1]
    controller = Estimated(
        SwingUpLQR(env.plant, env.theta_ref), torque_of(env.plant, "continuous"), env.plant, estimator
    )
    traj = rollout(AngleOnly(SensorNoise(env, SIGMA, 0.0)), controller, seed=1)
    estimates = np.array(estimates)
    n = len(estimates)
    speed = np.sqrt(np.mean((estimates[:, 1] - traj.omega[:n]) ** 2))
    angle = np.sqrt(np.mean((estimates[:, 0] - traj.theta[:n]) ** 2))
    measured = traj.theta[:n] + np.random.default_rng(0).normal(0.0, SIGMA, n)
    quotient = np.sqrt(np.mean((np.diff(measured) / 0.01 - traj.omega[1:n]) ** 2))  # the naive estimate
    assert speed < 0.1 and speed < 0.3 * quotient, (speed, quotient)  # measured: 0.064 against 0.29 rad/s
    assert angle < SIGMA  # and it smooths the angle too (1.5 mrad)
    assert traj.metrics()["settling_time"] is not None


@pytest.mark.parametrize("controller", ["su", "dqn"])
@pytest.mark.slow
def test_controllers_settle_and_hold_on_the_angle_alone(controller):
    result, _ = evaluate(controller, task="h2h", backend="mujoco", angle_only=True, sensor_noise=(SIGMA, 0.0))
    assert result["settling_time"] is not None and result["error_band"] < 0.02, result
    assert result["angle_only"] and result["sensor_noise"] == [SIGMA, 0.0]


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
@pytest.mark.slow
def test_a_predictor_gives_the_shipped_dqn_its_hold_back_under_latency(backend):
    """Three steps (30 ms) of latency make the shipped DQN lose h2v's upright; carried to now through
    the plant's map under the torques it commanded since, the reading is the state again."""
    nominal, _ = evaluate("dqn", task="h2v", backend=backend)
    late, _ = evaluate("dqn", task="h2v", backend=backend, latency=3)
    predicted, _ = evaluate("dqn", task="h2v", backend=backend, latency=3, predict=True)
    assert late["settling_time"] is None and late["error_band"] > 0.1
    assert predicted["settling_time"] is not None and predicted["error_band"] < 0.02
    assert predicted["ise"] == pytest.approx(nominal["ise"], rel=0.01)


@pytest.mark.slow
def test_the_predictor_takes_the_filters_speed_for_a_policy_that_reads_no_rate():
    """The bench policy differences its readings and reads no θ̇, but carrying a late angle to now needs
    one: on the angle alone the predictor takes it from the filter. Three steps late on h2v's upright,
    the policy alone stays outside the band; carried to now, it settles and holds."""
    sensor = {"task": "h2v", "backend": "analytic", "latency": 3, "angle_only": True, "sensor_noise": (SIGMA, 0.0)}
    late, _ = evaluate("bench", **sensor, progress=False)
    predicted, _ = evaluate("bench", **sensor, predict=True, progress=False)
    assert late["error_band"] > 0.02  # measured: 25.7 mrad
    assert predicted["settling_time"] is not None and predicted["settling_time"] < 3 and predicted["error_band"] < 0.02
