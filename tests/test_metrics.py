"""The episode metrics against hand-computed cases."""

import math

import numpy as np
import pytest

from mjcyl.metrics import episode_metrics


def test_hand_computed_case():
    # e = [-1, -0.5, 0, 0] at t = [0, 0.5, 1, 1.5]
    theta, tau = np.array([0.0, 0.5, 1.0, 1.0]), np.array([1e-3, -1e-3, 0.0])
    m = episode_metrics(theta, tau, theta_ref=1.0, theta0=0.0, dt=0.5, tau_max=1e-3)
    assert m["ise"] == pytest.approx((1 + 0.25) * 0.5)
    assert m["itse"] == pytest.approx((0 * 1 + 0.5 * 0.25) * 0.5)
    assert m["settling_time"] == pytest.approx(1.0)  # |e| <= 0.02 from t = 1 s on
    assert m["error_band"] == pytest.approx(1.0)  # the whole 1.5 s episode is inside the last 5 s
    assert m["overshoot"] == 0.0
    assert m["effort"] == pytest.approx(2e-3 * 0.5)
    assert m["switches"] == 2  # + -> - -> 0
    assert m["torque_variation"] == pytest.approx(2 + 1)  # |-1 - 1| + |0 - (-1)|, in tau_max
    assert m["torque_step_std"] == pytest.approx(1.5)  # steps -2 and +1 tau_max: each 1.5 from their mean
    assert m["peak_torque"] == pytest.approx(1.0)


def test_caps_smoothness_of_a_sine_and_a_constant():
    # tau / tau_max = A sin(2 pi f t) on a bin of the spectrum: one amplitude A at f, so
    # Sm = 2 A f / (n f_s) with n = N / 2 + 1 bins (N even)
    dt, n_samples, amplitude, f = 0.01, 1000, 0.4, 5.0
    t = dt * np.arange(n_samples)
    tau = 1e-3 * amplitude * np.sin(2 * math.pi * f * t)
    m = episode_metrics(np.zeros(n_samples + 1), tau, 0.0, 1.0, dt, tau_max=1e-3)
    assert m["caps_smoothness"] == pytest.approx(2 * amplitude * f / ((n_samples // 2 + 1) / dt), rel=1e-9)
    assert m["torque_step_std"] == pytest.approx(np.std(np.diff(amplitude * np.sin(2 * math.pi * f * t))))
    assert m["peak_torque"] == pytest.approx(amplitude, rel=1e-3)
    constant = episode_metrics(np.zeros(11), np.full(10, 5e-4), 0.0, 1.0, dt, tau_max=1e-3)
    assert constant["caps_smoothness"] == 0.0
    assert constant["torque_step_std"] == 0.0


def test_torque_variation_of_a_sine_is_its_total_variation():
    # tau = A sin(2 pi f t) over k whole periods varies by 4 A per period: 4 A k / tau_max in all
    dt, amplitude, periods = 1e-3, 0.4e-3, 3
    t = dt * np.arange(periods * 1000 + 1)  # f = 1 Hz, both ends of the span
    tau = amplitude * np.sin(2 * math.pi * t)
    m = episode_metrics(np.zeros(t.size + 1), tau, 0.0, 1.0, dt, tau_max=1e-3)
    assert m["torque_variation"] == pytest.approx(4 * 0.4 * periods, rel=1e-9)
    with pytest.raises(ValueError, match="tau_max"):
        episode_metrics(np.zeros(3), np.zeros(2), 0.0, 1.0, 0.01, tau_max=0.0)


def test_overshoot_settling_and_band_window():
    dt = 0.01
    t = dt * np.arange(1001)  # 10 s
    theta = math.pi - 0.3 * np.exp(-t) * np.cos(4 * t)  # approaches pi from below, overshoots once
    m = episode_metrics(theta, np.zeros(1000), theta_ref=math.pi, theta0=0.0, dt=dt, tau_max=1e-3)
    e = theta - math.pi
    assert m["overshoot"] == pytest.approx(e.max())
    assert m["overshoot"] > 0.05
    last_out = np.flatnonzero(np.abs(e) > 0.02)[-1]
    assert m["settling_time"] == pytest.approx(t[last_out + 1])
    assert m["error_band"] == pytest.approx(np.abs(e[t >= 5.0 - 1e-12]).max())
    # moving the other way (theta0 above theta_ref), an excursion above theta_ref is no overshoot
    other_way = episode_metrics(theta, np.zeros(1000), math.pi, 2 * math.pi, dt, 1e-3)
    assert other_way["overshoot"] == pytest.approx(-e.min())


def test_never_settled_is_none_and_shapes_are_checked():
    m = episode_metrics(np.array([0.0, 0.0, 0.5]), np.zeros(2), theta_ref=0.0, theta0=1.0, dt=0.01, tau_max=1e-3)
    assert m["settling_time"] is None
    assert episode_metrics(np.zeros(3), np.zeros(2), 0.0, 1.0, 0.01, 1e-3)["settling_time"] == 0.0
    with pytest.raises(ValueError, match="N\\+1 angles and N torques"):
        episode_metrics(np.zeros(3), np.zeros(3), 0.0, 1.0, 0.01, 1e-3)
