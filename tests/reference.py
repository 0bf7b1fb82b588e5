"""An independent reference for the physics tests: the paper's equations, written here again in
the paper's own α/β form (not imported from analytic/), solved by scipy's DOP853 at rtol 1e-12
with the torque held piecewise constant per control period."""

from __future__ import annotations

import math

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


# -- the realism terms, written again here (α/β form; lag and field as ODE states) -------------------
def _height_derivatives(theta, a, b, eps=1e-4):
    """h, h', h'' by central differences of h = √(α² + β²): no formula shared with analytic/."""
    h0, hp, hm = height(theta, a, b), height(theta + eps, a, b), height(theta - eps, a, b)
    return h0, (hp - hm) / (2 * eps), (hp - 2 * h0 + hm) / eps**2


def _torque(theta, q, tau_max, actuation, magnet):
    if actuation == "torque":
        return q[0]
    bx, bz = q  # a magnet along (cos(θ + φ), −sin(θ + φ)) in the field (B_x, B_z): τ_y = (m × B)_y
    mx, mz = np.cos(theta + magnet), -np.sin(theta + magnet)
    return tau_max * (mz * bx - mx * bz)


def plant_rhs(_t, y, u, m, a, b, c, lag, tau_max, actuation, magnet):
    """y = [θ, θ̇, x, q...]: the paper's equation with −c θ̇ and the actuator's state q, which follows
    its command u as T q̇ = u − q (or is u itself without lag)."""
    n = len(u)
    q = y[3 : 3 + n] if lag else np.asarray(u)
    theta, omega = y[0], y[1]
    tau = _torque(theta, q, tau_max, actuation, magnet) - c * omega
    dy = rhs(_t, y[:3], tau, m, a, b)
    dq = (np.asarray(u) - q) / lag if lag else []
    return [*dy, *dq]


def field_command(theta, level, magnet):
    """The discrete field actions: 90° ahead of (+1) or behind (−1) the magnet now, or off (0)."""
    if level == 0:
        return (0.0, 0.0)
    psi = theta + magnet + level * np.pi / 2
    return (np.cos(psi), -np.sin(psi))


def solve_plant(
    theta0,
    omega0,
    levels,
    m=0.020,
    a=0.034,
    b=0.026,
    c=0.0,
    lag=0.0,
    tau_max=1e-3,
    actuation="torque",
    magnet=0.0,
    dt=0.01,
):
    """States [θ, θ̇, x, q...] after each control step, the command of step k being levels[k]·τ_max
    (torque) or the discrete field action levels[k]; DOP853 at rtol 1e-12."""
    n = 1 if actuation == "torque" else 2
    y = np.array([theta0, omega0, 0.0] + [0.0] * n)
    out = []
    for level in levels:
        u = (level * tau_max,) if actuation == "torque" else field_command(y[0], level, magnet)
        state = y if lag else y[:3]
        sol = solve_ivp(
            plant_rhs,
            (0.0, dt),
            state,
            method="DOP853",
            rtol=1e-12,
            atol=1e-14,
            args=(u, m, a, b, c, lag, tau_max, actuation, magnet),
        )
        y = sol.y[:, -1] if lag else np.concatenate([sol.y[:, -1], u])
        out.append(y.copy())
    return np.array(out)


def solve_slewed(theta0, omega0, torques, rate, m=0.020, a=0.034, b=0.026, dt=0.01):
    """States [θ, θ̇, x, q] after each control step under the commanded torques, the torque q moving
    toward each at `rate` [N m/s] until it gets there (from 0 at the start): per step, DOP853 over
    the ramp with q linear in time, then over the rest with q held."""
    y, q, out = np.array([theta0, omega0, 0.0]), 0.0, []
    for u in torques:
        ramp = min(dt, abs(u - q) / rate)
        slope = np.sign(u - q) * rate
        for t0, t1, q0, s in ((0.0, ramp, q, slope), (ramp, dt, q + slope * ramp, 0.0)):
            if t1 > t0:
                sol = solve_ivp(
                    lambda t, yy, q0=q0, s=s, t0=t0: rhs(t, yy, q0 + s * (t - t0), m, a, b),
                    (t0, t1),
                    y,
                    method="DOP853",
                    rtol=1e-12,
                    atol=1e-14,
                )
                y = sol.y[:, -1]
        q += slope * ramp
        out.append([*y, q])
    return np.array(out)


def contact_forces(theta, omega, tau, m=0.020, a=0.034, b=0.026):
    """(N, F): m (g + z̈) and m ẍ of the center while it rolls, z = h(θ), ẋ = h θ̇."""
    accel = rhs(0.0, [theta, omega, 0.0], tau, m, a, b)[1]
    h, hp, hpp = _height_derivatives(theta, a, b)
    return m * (G + hpp * omega**2 + hp * accel), m * (hp * omega**2 + h * accel)


def free_rocking_with_rolling_resistance(theta0, mu_r, m=0.020, a=0.034, b=0.026, t_end=30.0):
    """Free rocking from rest at θ0 with a couple −μ_r N sgn θ̇ (N = m (g + z̈), which makes θ̈
    implicit), each swing integrated to its stop (an event at θ̇ = 0), where the cylinder sticks
    if |τ_p(θ)| ≤ μ_r m g. Returns the turning angles and the time it comes to rest."""

    def accel(theta, omega, s):
        alpha, beta = a * np.sin(theta), b * np.cos(theta)
        s2 = alpha**2 + beta**2
        inertia = m * (a**2 + b**2) / 4 + m * (a**2 * alpha**2 + b**2 * beta**2) / s2
        tau_p = m * G * (a / b - b / a) * alpha * beta / np.sqrt(s2)
        tau_f = m * a * b * (a**2 - b**2) * alpha * beta / s2**2 * omega**2
        _, hp, hpp = _height_derivatives(theta, a, b)
        return (-tau_p - tau_f - mu_r * m * s * (G + hpp * omega**2)) / (inertia + mu_r * m * s * hp)

    def tau_p(theta):
        alpha, beta = a * np.sin(theta), b * np.cos(theta)
        return m * G * (a / b - b / a) * alpha * beta / np.sqrt(alpha**2 + beta**2)

    theta, t, turns = theta0, 0.0, []
    while t < t_end:
        if abs(tau_p(theta)) <= mu_r * m * G:
            return np.array(turns), t
        s = -np.sign(tau_p(theta))  # it starts the way gravity pulls it

        def stop(_t, y):
            return y[1]

        stop.terminal, stop.direction = True, -s
        sol = solve_ivp(
            lambda _t, y, s=s: [y[1], accel(y[0], y[1], s)],
            (0.0, t_end),
            [theta, 0.0],
            method="DOP853",
            rtol=1e-11,
            atol=1e-13,
            events=stop,
            first_step=1e-6,
        )
        theta, t = sol.y_events[0][0][0], t + sol.t_events[0][0]
        turns.append(theta)
    return np.array(turns), t


def scan_safe_speed(plant) -> float:
    """The safe speed by brute force (an independent check of analytic.plant.safe_speeds): speeds
    0.25 rad/s apart, both signs and both torque limits, on θ every 0.5°, until N ≤ 0.1 m g or
    |F| > 0.9 μ N somewhere; 0.9 × the last speed that held (inf if none fails below 200 rad/s)."""
    theta = np.linspace(0.0, math.pi, 361)
    for omega in np.arange(0.25, 200.0, 0.25):
        for w in (omega, -omega):
            for tau in (-plant.tau_max, plant.tau_max):
                normal, friction = plant._forces(theta, np.full_like(theta, w), np.full_like(theta, tau))
                if np.any(normal <= 0.1 * plant.mass * plant.g) or np.any(
                    np.abs(friction) > 0.9 * plant.friction * normal
                ):
                    return max(0.0, 0.9 * (omega - 0.25))
    return math.inf
