"""The MuJoCo contact model against the independent reference (tests/reference.py)."""

import math

import numpy as np
import pytest
import reference as ref

from analytic import Plant
from mjcyl.backends import AnalyticBackend, MujocoBackend

M, A, B = 0.020, 0.034, 0.026
DT = 0.01


@pytest.fixture(scope="module")
def backend():
    return MujocoBackend(Plant(M, A, B), DT)


def rollout(backend, theta0, torques):
    backend.reset(theta0, 0.0)
    out = []
    for tau in torques:
        backend.step((tau,))
        out.append((backend.theta, backend.omega, backend.x, backend.z))
    return np.array(out)


def check_against_reference(backend, theta0, torques, tol=1e-3):
    want = ref.solve(theta0, 0.0, torques)
    # compare only where the rolling model applies: well below the speed at which the body hops
    valid = np.cumprod(np.abs(want[:, 1]) < 0.6 * ref.hop_speed()).astype(bool)
    assert valid.sum() >= 30
    torques, want = torques[valid], want[valid]
    got = rollout(backend, theta0, torques)
    assert np.abs(got[:, 0] - want[:, 0]).max() < tol
    # slip: x against the rolled distance of MuJoCo's own angle, by quadrature
    rolled = np.array([ref.rolled(theta0, th) for th in got[:, 0]])
    assert np.abs(got[:, 2] - rolled).max() < 1e-4
    assert np.abs(got[:, 3] - ref.height(got[:, 0])).max() < 2e-5


@pytest.mark.parametrize("amplitude", [0.1, 0.6, 1.2])
def test_free_rocking(backend, amplitude):
    check_against_reference(backend, amplitude, np.zeros(100))


@pytest.mark.parametrize("theta0, tau", [(0.0, 1e-3), (0.0, -1e-3), (math.pi, 1e-3)])
def test_constant_torque(backend, theta0, tau):
    check_against_reference(backend, theta0, np.full(100, tau))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_bang_bang(backend, seed):
    rng = np.random.default_rng(seed)
    check_against_reference(backend, 0.0, rng.choice([-1e-3, 0.0, 1e-3], 100))
    # near the upright equilibrium errors grow like e^{9t}: 0.3 s
    check_against_reference(backend, math.pi / 2 + 0.01 * (seed - 1), rng.choice([-1e-3, 0.0, 1e-3], 30))


def free_period(backend, center, amplitude, seconds=3.0):
    got = rollout(backend, center + amplitude, np.zeros(int(seconds / DT)))
    return ref.zero_crossing_period(DT * np.arange(1, len(got) + 1), got[:, 0], center)


@pytest.mark.parametrize("center", [0.0, math.pi])
def test_small_oscillation_frequency(backend, center):
    omega = 2 * math.pi / free_period(backend, center, 0.005)
    assert omega == pytest.approx(ref.small_oscillation_frequency(center), rel=5e-3)


def test_period_vs_amplitude_matches_analytic(backend):
    analytic = AnalyticBackend(Plant(M, A, B), DT)
    for amplitude in (0.3, 0.8, 1.2):
        assert free_period(backend, 0.0, amplitude) == pytest.approx(free_period(analytic, 0.0, amplitude), rel=5e-3)


def test_static_holding_torque():
    """From rest θ̈ is affine in τ; the τ that zeroes it must be τ_p(θ) of the paper's formula."""
    strong = MujocoBackend(Plant(M, A, B, tau_max=1e-2), DT)  # τ_p peaks above 1e-3 N m
    for theta in (0.3, 0.8, 1.3):
        acc = []
        for tau in (0.0, 2e-3):
            strong.reset(theta, 0.0)
            strong.step((tau,))
            acc.append(strong.theta - theta)
        hold = -acc[0] * 2e-3 / (acc[1] - acc[0])
        alpha, beta = A * math.sin(theta), B * math.cos(theta)
        tau_p = M * ref.G * (A / B - B / A) * alpha * beta / math.hypot(alpha, beta)
        assert hold == pytest.approx(tau_p, rel=1e-2)


def test_energy_drift_over_20s(backend):
    def energy(theta, omega):
        alpha, beta = A * math.sin(theta), B * math.cos(theta)
        s2 = alpha**2 + beta**2
        inertia = M * (A**2 + B**2) / 4 + M * (A**2 * alpha**2 + B**2 * beta**2) / s2
        return 0.5 * inertia * omega**2 + M * ref.G * math.sqrt(s2)

    backend.reset(0.8, 0.0)
    e0 = energy(0.8, 0.0)
    swing = e0 - M * ref.G * B  # energy above the resting minimum
    worst = 0.0
    for _ in range(2000):
        backend.step((0.0,))
        worst = max(worst, abs(energy(backend.theta, backend.omega) - e0))
    assert worst / swing < 1e-2


def test_model_parameters_set_at_load_time():
    from mjcyl.model import load_model

    model = load_model(Plant(mass=0.025, a=0.030, b=0.026, tau_max=2e-3))
    body = model.body("cylinder")
    assert body.mass[0] == pytest.approx(0.025)
    assert body.inertia[1] == pytest.approx(0.025 * (0.030**2 + 0.026**2) / 4)
    assert model.geom("collision").size[[0, 2]] == pytest.approx([0.030, 0.026])
    assert model.actuator("torque").ctrlrange == pytest.approx([-2e-3, 2e-3])
    # both contact geoms carry the same softness, so MuJoCo's mixing cannot soften the contact
    assert model.geom("floor").solref == pytest.approx(model.geom("collision").solref)
    assert model.geom("floor").solimp == pytest.approx(model.geom("collision").solimp)
