"""The episode metrics against hand-computed cases."""

import math

import numpy as np
import pytest

from mjcyl.metrics import episode_metrics


def test_hand_computed_case():
    # e = [-1, -0.5, 0, 0] at t = [0, 0.5, 1, 1.5]
    m = episode_metrics(np.array([0.0, 0.5, 1.0, 1.0]), np.array([1e-3, -1e-3, 0.0]), theta_ref=1.0, theta0=0.0, dt=0.5)
    assert m["ise"] == pytest.approx((1 + 0.25) * 0.5)
    assert m["itse"] == pytest.approx((0 * 1 + 0.5 * 0.25) * 0.5)
    assert m["settling_time"] == pytest.approx(1.0)  # |e| <= 0.02 from t = 1 s on
    assert m["error_band"] == pytest.approx(1.0)  # the whole 1.5 s episode is inside the last 5 s
    assert m["overshoot"] == 0.0
    assert m["effort"] == pytest.approx(2e-3 * 0.5)
    assert m["switches"] == 2  # + -> - -> 0


def test_overshoot_settling_and_band_window():
    dt = 0.01
    t = dt * np.arange(1001)  # 10 s
    theta = math.pi - 0.3 * np.exp(-t) * np.cos(4 * t)  # approaches pi from below, overshoots once
    m = episode_metrics(theta, np.zeros(1000), theta_ref=math.pi, theta0=0.0, dt=dt)
    e = theta - math.pi
    assert m["overshoot"] == pytest.approx(e.max())
    assert m["overshoot"] > 0.05
    last_out = np.flatnonzero(np.abs(e) > 0.02)[-1]
    assert m["settling_time"] == pytest.approx(t[last_out + 1])
    assert m["error_band"] == pytest.approx(np.abs(e[t >= 5.0 - 1e-12]).max())
    # moving the other way (theta0 above theta_ref), an excursion above theta_ref is no overshoot
    assert episode_metrics(theta, np.zeros(1000), math.pi, 2 * math.pi, dt)["overshoot"] == pytest.approx(-e.min())


def test_never_settled_is_none_and_shapes_are_checked():
    m = episode_metrics(np.array([0.0, 0.0, 0.5]), np.zeros(2), theta_ref=0.0, theta0=1.0, dt=0.01)
    assert m["settling_time"] is None
    assert episode_metrics(np.zeros(3), np.zeros(2), 0.0, 1.0, 0.01)["settling_time"] == 0.0
    with pytest.raises(ValueError, match="N\\+1 angles and N torques"):
        episode_metrics(np.zeros(3), np.zeros(3), 0.0, 1.0, 0.01)
