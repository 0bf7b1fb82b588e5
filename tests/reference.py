"""An independent reference for the physics tests: the paper's equations, written here again in
the paper's own α/β form (not imported from analytic/), solved by scipy's DOP853 at rtol 1e-12
with the torque held piecewise constant per control period."""

from __future__ import annotations

import numpy as np
from scipy.integrate import quad, solve_ivp

G = 9.81


def rhs(_t, y, tau, m, a, b):
    theta, omega = y[0], y[1]
    alpha, beta = a * np.sin(theta), b * np.cos(theta)
    s2 = alpha**2 + beta**2
    inertia = m * (a**2 + b**2) / 4 + m * (a**2 * alpha**2 + b**2 * beta**2) / s2
    tau_p = m * G * (a / b - b / a) * alpha * beta / np.sqrt(s2)
    tau_f = m * a * b * (a**2 - b**2) * alpha * beta / s2**2 * omega**2
    return [omega, (tau - tau_p - tau_f) / inertia, np.sqrt(s2) * omega]


def solve(theta0, omega0, torques, m=0.020, a=0.034, b=0.026, dt=0.01, samples_per_step=1):
    """States [θ, θ̇, x] after each control step (and between, with samples_per_step > 1)."""
    y = np.array([theta0, omega0, 0.0])
    out = []
    for tau in torques:
        t_eval = np.linspace(0, dt, samples_per_step + 1)[1:]
        sol = solve_ivp(rhs, (0.0, dt), y, method="DOP853", rtol=1e-12, atol=1e-14, t_eval=t_eval, args=(tau, m, a, b))
        out.append(sol.y.T)
        y = sol.y[:, -1]
    return np.concatenate(out)


def height(theta, a=0.034, b=0.026):
    return np.sqrt((a * np.sin(theta)) ** 2 + (b * np.cos(theta)) ** 2)


def rolled(theta0, theta1, a=0.034, b=0.026):
    return quad(lambda t: height(t, a, b), theta0, theta1, epsabs=1e-15, epsrel=1e-13, limit=200)[0]


def hop_speed(a=0.034, b=0.026):
    """√(g a/(a² − b²)): over the top (θ = π/2, where h' = 0 and h'' = −(a² − b²)/a) faster than
    this, the normal force m (g + h'' θ̇²) is negative: a real body hops, the no-slip model fails."""
    return np.sqrt(G * a / (a**2 - b**2))


def small_oscillation_frequency(theta_eq, m=0.020, a=0.034, b=0.026):
    """Closed form √(V''/J) at a stable equilibrium (θ = 0 or π: semi-minor axis down)."""
    v2 = m * G * (a**2 - b**2) / b  # V'' = m g (a² − b²)/b there
    inertia = m * (a**2 + b**2) / 4 + m * b**2
    return np.sqrt(v2 / inertia)


def zero_crossing_period(t, theta, center):
    """Mean period from upward crossings of θ = center (linear interpolation)."""
    e = theta - center
    idx = np.nonzero((e[:-1] < 0) & (e[1:] >= 0))[0]
    tc = t[idx] - e[idx] * (t[idx + 1] - t[idx]) / (e[idx + 1] - e[idx])
    return np.mean(np.diff(tc))
