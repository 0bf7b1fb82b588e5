"""The analytic backend against the independent scipy reference (tests/reference.py)."""

import math

import numpy as np
import pytest
import reference as ref
from scipy.integrate import quad

from analytic import EllipticCylinder

PARAMS = [(0.020, 0.034, 0.026), (0.015, 0.028, 0.026), (0.025, 0.036, 0.026)]


def simulate(cyl, theta0, omega0, torques):
    th, om, x, out = theta0, omega0, 0.0, []
    for tau in torques:
        th, om, x = cyl.advance(th, om, x, tau)
        out.append((th, om, x))
    return np.array(out)


@pytest.mark.parametrize("params", PARAMS)
@pytest.mark.parametrize("start", [(0.0, 0.0), (1.2, 0.0), (math.pi / 2 + 1e-3, 0.0), (0.4, -6.0)])
def test_matches_reference_for_random_torques(params, start):
    m, a, b = params
    rng = np.random.default_rng(hash((params, start)) % 2**32)
    cyl = EllipticCylinder(m, a, b)
    for torques in (rng.choice([-1e-3, 0.0, 1e-3], 200), rng.uniform(-1e-3, 1e-3, 200)):
        got = simulate(cyl, *start, torques)
        want = ref.solve(*start, torques, m, a, b)
        assert np.abs(got[:, 0] - want[:, 0]).max() < 1e-6  # θ over 2 s
        assert np.abs(got[:, 2] - want[:, 2]).max() < 1e-7  # x
        z = cyl.center_height(got[:, 0])
        assert np.abs(z - ref.height(want[:, 0], a, b)).max() < 1e-7


def test_vectorized_matches_scalar():
    cyl = EllipticCylinder(0.02, 0.034, 0.026)
    theta, omega = np.array([0.0, 0.5, 2.0]), np.array([1.0, -2.0, 0.0])
    tau = np.array([1e-3, 0.0, -1e-3])
    vec = cyl.advance(theta, omega, np.zeros(3), tau)
    for i in range(3):
        one = cyl.advance(float(theta[i]), float(omega[i]), 0.0, float(tau[i]))
        assert np.allclose([v[i] for v in vec], one, rtol=1e-14, atol=1e-15)


def test_terms_against_paper_formulas():
    m, a, b = 0.02, 0.034, 0.026
    cyl = EllipticCylinder(m, a, b)
    theta = np.linspace(-4, 4, 41)
    omega = np.linspace(-10, 10, 41)
    for tau in (0.0, 7e-4):
        want = np.array([ref.rhs(0, [t, w], tau, m, a, b)[1] for t, w in zip(theta, omega, strict=True)])
        assert np.allclose(cyl.acceleration(theta, omega, tau), want, rtol=1e-12)
    # dV/dθ = τ_p, and τ_f = ½ J' θ̇², both by central differences
    eps = 1e-6
    dv = (cyl.potential_energy(theta + eps) - cyl.potential_energy(theta - eps)) / (2 * eps)
    assert np.allclose(dv, cyl.potential_torque(theta), rtol=1e-7, atol=1e-12)
    dj = (cyl.inertia(theta + eps) - cyl.inertia(theta - eps)) / (2 * eps)
    assert np.allclose(0.5 * dj * omega**2, cyl.fictitious_torque(theta, omega), rtol=1e-6, atol=1e-14)
    assert cyl.center_height(0.0) == pytest.approx(b) and cyl.center_height(math.pi / 2) == pytest.approx(a)
    assert cyl.inertia(0.0) == pytest.approx(m * (a**2 + b**2) / 4 + m * b**2)


@pytest.mark.parametrize("params", [*PARAMS, (0.02, 0.1, 0.01)])
def test_rolled_distance_against_quadrature(params):
    cyl = EllipticCylinder(*params)
    _, a, b = params
    for th0, th1 in [(0.0, 0.3), (0.1, 2.0), (-1.0, 7.5), (3.0, -2.0)]:
        assert cyl.rolled_distance(th1, th0) == pytest.approx(ref.rolled(th0, th1, a, b), abs=1e-12)
    # dx/dθ = h(θ) (no slip), checked pointwise
    theta = np.linspace(-3, 3, 13)
    eps = 1e-6
    slope = (cyl.rolled_distance(theta + eps) - cyl.rolled_distance(theta - eps)) / (2 * eps)
    assert np.allclose(slope, cyl.center_height(theta), rtol=1e-8)
    assert quad(cyl.center_height, 0, 1)[0] == pytest.approx(cyl.rolled_distance(1.0), rel=1e-12)


def test_energy_conserved_at_zero_torque():
    cyl = EllipticCylinder(0.02, 0.034, 0.026)
    for theta0 in (0.3, 1.2, math.pi / 2 - 0.01):
        th, om, x = theta0, 0.0, 0.0
        e0 = cyl.energy(th, om)
        swing = e0 - cyl.potential_energy(0.0)  # energy above the resting minimum: the stricter scale
        worst = 0.0
        for _ in range(2000):  # 20 s
            th, om, x = cyl.advance(th, om, x, 0.0)
            worst = max(worst, abs(cyl.energy(th, om) - e0))
        assert worst / e0 < 1e-8
        assert worst / swing < 1e-7


def test_work_energy_balance_under_torque():
    """For a held torque the work per step is τ Δθ exactly, so E − E0 = Σ τ_k Δθ_k."""
    cyl = EllipticCylinder(0.02, 0.034, 0.026)
    rng = np.random.default_rng(3)
    th, om, x, work = 0.0, 0.0, 0.0, 0.0
    e0 = cyl.energy(th, om)
    for tau in np.repeat(rng.choice([-1e-3, 0.0, 1e-3], 50), 10):  # 5 s, switching every 0.1 s
        th1, om, x = cyl.advance(th, om, x, tau)
        work += tau * (th1 - th)
        th = th1
    assert abs(work) > 1e-3  # the torque did real work
    assert abs(cyl.energy(th, om) - e0 - work) < 1e-8 * abs(work)


@pytest.mark.parametrize("theta_eq", [0.0, math.pi])
def test_small_oscillation_frequency(theta_eq):
    cyl = EllipticCylinder(0.02, 0.034, 0.026)
    th, om, x = theta_eq + 0.005, 0.0, 0.0
    out = []
    for _ in range(400):
        th, om, x = cyl.advance(th, om, x, 0.0, 0.005, 5)
        out.append(th)
    t = 0.005 * np.arange(1, 401)
    period = ref.zero_crossing_period(t, np.array(out), theta_eq)
    assert 2 * math.pi / period == pytest.approx(ref.small_oscillation_frequency(theta_eq), rel=5e-3)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"mass": 0.0, "a": 0.034, "b": 0.026}, "mass"),
        ({"mass": 0.02, "a": 0.034, "b": -1.0}, "b"),
        ({"mass": 0.02, "a": 0.02, "b": 0.026}, "a"),
        ({"mass": float("nan"), "a": 0.034, "b": 0.026}, "finite"),
        ({"mass": 0.02, "a": float("inf"), "b": 0.026}, "finite"),
    ],
)
def test_invalid_parameters(kwargs, message):
    with pytest.raises(ValueError, match=message):
        EllipticCylinder(**kwargs)
