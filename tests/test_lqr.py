"""LQR: the gain and cost-to-go against scipy on an independently written linearization."""

import math

import numpy as np
import pytest
import scipy.linalg

from analytic import EllipticCylinder, Plant
from mjcyl.control.lqr import linearize, lqr

DT = 0.01


def closed_form_zoh(m, a, b, g, theta_ref):
    """x' = A x + B u at an equilibrium, written here from the ellipse's geometry:
    τ_p'(π/2) = −m g (a² − b²)/a, τ_p'(π) = m g (a² − b²)/b; J = m(a² + b²)/4 + m h², h = a or b.
    Then the exact zero-order hold over DT via the matrix exponential."""
    upright = abs(math.cos(theta_ref)) < 1e-12
    h = a if upright else b
    dtau = (-1 if upright else 1) * m * g * (a * a - b * b) / h
    inertia = m * (a * a + b * b) / 4 + m * h * h
    ac = np.array([[0.0, 1.0], [-dtau / inertia, 0.0]])
    bc = np.array([[0.0], [1.0 / inertia]])
    block = np.zeros((3, 3))
    block[:2, :2], block[:2, 2:] = ac, bc
    phi = scipy.linalg.expm(block * DT)
    return phi[:2, :2], phi[:2, 2:]


@pytest.mark.parametrize("theta_ref", [math.pi / 2, math.pi, 3 * math.pi / 2])
@pytest.mark.parametrize("params", [(0.020, 0.034, 0.026), (0.015, 0.028, 0.026), (0.025, 0.036, 0.026)])
def test_gain_and_cost_to_go_match_scipy(theta_ref, params):
    m, a, b = params
    cyl = EllipticCylinder(m, a, b)
    A, B, tau_eq = linearize(Plant(m, a, b), theta_ref, DT)
    A_ref, B_ref = closed_form_zoh(m, a, b, cyl.g, theta_ref)
    np.testing.assert_allclose(A, A_ref, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(B, B_ref, rtol=1e-6)
    assert abs(tau_eq) < 1e-15

    Q, R = np.diag([400.0, 1.0]), np.array([[1e6]])
    K, S = lqr(A, B, Q, R)
    S_ref = scipy.linalg.solve_discrete_are(A_ref, B_ref, Q, R)
    K_ref = np.linalg.solve(R + B_ref.T @ S_ref @ B_ref, B_ref.T @ S_ref @ A_ref)
    np.testing.assert_allclose(K, K_ref, rtol=1e-5)
    np.testing.assert_allclose(S, S_ref, rtol=1e-5)
    assert np.all(np.abs(np.linalg.eigvals(A - B @ K)) < 1)
    # S is the cost-to-go: x0' S x0 equals the summed stage cost of the linear closed loop
    x, cost = np.array([0.01, -0.05]), 0.0
    x0 = x.copy()
    for _ in range(5000):
        u = -K @ x
        cost += x @ Q @ x + u @ R @ u
        x = A_ref @ x + B_ref @ u
    assert cost == pytest.approx(x0 @ S @ x0, rel=1e-6)
