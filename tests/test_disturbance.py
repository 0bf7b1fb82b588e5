"""The actuator's disturbances (mjcyl.disturbance) against hand-computed torques, on both backends."""

import math

import numpy as np
import pytest

from mjcyl.disturbance import PULSE_SIZE, PULSE_WIDTH, Disturbance, draw_pulses, pulse_means
from mjcyl.env import EllipticCylinderEnv

TAU_MAX = 1e-3


def applied(backend: str, disturbance: Disturbance, actions, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The torque the actuator gave each step, and the angles, for continuous actions (units of τ_max)."""
    env = EllipticCylinderEnv(task="h2v", backend=backend, action_type="continuous", disturbance=disturbance)
    env.reset(seed=seed)
    infos = [env.step(np.array([a], dtype=np.float32))[4] for a in actions]
    return np.array([i["tau_applied"] for i in infos]), np.array([i["theta"] for i in infos])


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_response_factor_scales_then_clips(backend):
    given, _ = applied(backend, Disturbance(response=1.5), [0.4, 0.8, -0.8, 0.0, -0.2])
    # 1.5 x the torque asked, within ±τ_max: 0.6, 1.5 -> 1, -1.5 -> -1, 0, -0.3 (float32 actions)
    assert given / TAU_MAX == pytest.approx([0.6, 1.0, -1.0, 0.0, -0.3], abs=1e-7)
    weak, _ = applied(backend, Disturbance(response=0.5), [1.0, -0.6])
    assert weak / TAU_MAX == pytest.approx([0.5, -0.3], abs=1e-7)


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_torque_noise_is_gaussian_and_seeded(backend):
    sigma = 1e-4
    given, _ = applied(backend, Disturbance(noise=sigma), [0.0] * 2000)
    # 2000 draws: the sample σ within 5 % of σ (its own spread is 1.6 %), the mean within 4 σ/√n
    assert np.std(given) == pytest.approx(sigma, rel=0.05)
    assert abs(np.mean(given)) < 4 * sigma / math.sqrt(given.size)
    again, _ = applied(backend, Disturbance(noise=sigma), [0.0] * 2000)
    assert np.array_equal(given, again)
    other, _ = applied(backend, Disturbance(noise=sigma), [0.0] * 2000, seed=1)
    assert not np.array_equal(given, other)


def test_pulse_means_keep_each_pulse_impulse():
    dt, centre, width, size = 0.01, 1.0, 0.02, 4e-4
    means = pulse_means(np.array([centre]), np.array([width]), np.array([size]), 300, dt)
    # ∫ A exp(-(t - μ)² / 2σ²) dt = A σ √(2π), the pulse well inside the 3 s
    assert np.sum(means) * dt == pytest.approx(size * width * math.sqrt(2 * math.pi), rel=1e-12)
    wide = pulse_means(np.array([centre + 0.005]), np.array([0.05]), np.array([size]), 300, dt)
    # a pulse centred in step 100 and 5 dt wide: its mean there is A (1 - dt² / 24σ²) to next order
    assert wide[100] == pytest.approx(size * (1 - dt**2 / (24 * 0.05**2)), rel=1e-5)
    assert means[99] == pytest.approx(means[100], rel=1e-9)  # centred on their common edge: a mirror image


def test_drawn_pulses_lie_in_their_ranges():
    rng = np.random.default_rng(3)
    for _ in range(50):
        centres, widths, sizes = draw_pulses(rng, 3, 8.0, TAU_MAX)
        assert np.all((centres >= 0) & (centres <= 8.0)) and np.min(np.diff(centres)) >= 1.0
        assert np.all((widths >= PULSE_WIDTH[0]) & (widths <= PULSE_WIDTH[1]))
        assert np.all((np.abs(sizes) >= PULSE_SIZE[0] * TAU_MAX) & (np.abs(sizes) <= PULSE_SIZE[1] * TAU_MAX))


def test_pulses_reach_both_backends_as_a_torque_would():
    # the disturbed episode is the one whose command is the disturbed torque itself, on each backend
    disturbance = Disturbance(pulses=3)
    actions = [0.3] * 400
    env = EllipticCylinderEnv(task="h2v", backend="analytic", action_type="continuous", disturbance=disturbance)
    env.reset(seed=5)
    offsets = env._offsets[:400]
    assert np.count_nonzero(np.abs(offsets) > 0.05 * TAU_MAX) > 0
    wanted = np.clip(0.3 * TAU_MAX + offsets, -TAU_MAX, TAU_MAX)
    for backend in ("analytic", "mujoco"):
        given, theta = applied(backend, disturbance, actions, seed=5)
        assert given == pytest.approx(wanted, abs=1e-12 + 1e-7 * TAU_MAX)
        _, plain = applied(backend, Disturbance(), [float(t / TAU_MAX) for t in given])
        assert theta == pytest.approx(plain, abs=1e-6)


def test_a_disturbance_is_checked():
    with pytest.raises(ValueError, match="response"):
        Disturbance(response=-1.0)
    with pytest.raises(ValueError, match="pulses"):
        Disturbance(pulses=2.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="actuation='torque'"):
        EllipticCylinderEnv(actuation="field", disturbance=Disturbance(noise=1e-5))
