"""The paper's rewards, eq. 1 ("basic") and the distance-normalized eq. 2 ("normalized"), eq. 2 with a
graded band ("graded"), and "ise".

Each returns (reward, terms); terms holds the in-band bonus and the three penalty terms of the
"otherwise" branch (angle, velocity, torque), computed always so they can be logged. Every function
takes floats or numpy arrays (one env, or many stepped together in mjcyl.vec_env).
"""

from __future__ import annotations

import numpy as np

ArrayLike = float | np.ndarray
WIDE_BAND = 0.02  # rad: eq. 2's wide band (mjcyl.metrics' settling band too)


def basic(theta: ArrayLike, omega: ArrayLike, tau: ArrayLike, theta_ref: float, theta0: float):
    """Eq. 1: 2 if |e| < 0.01 and |ω| < 1; 1 if |e| < 0.05; else −(e² + 0.1 ω² + 0.001 τ²)."""
    e = theta - theta_ref
    terms = {
        "reward_angle": -(e * e),
        "reward_velocity": -0.1 * omega * omega,
        "reward_torque": -0.001 * tau * tau,
    }
    return _combine(_bonus(e, omega, 0.01, 1.0, 0.05), terms)


def normalized(theta: ArrayLike, omega: ArrayLike, tau: ArrayLike, theta_ref: float, theta0: float):
    """Eq. 2: 2 if |e| < 0.001 and |ω| < 0.001; 1 if |e| < 0.02;
    else −[(π e / (θ_ref − θ0))² + 0.025 ω² + 4000 τ²]."""
    e = theta - theta_ref
    terms = {
        "reward_angle": _angle(e, theta_ref, theta0),
        "reward_velocity": -0.025 * omega * omega,
        "reward_torque": -4000.0 * tau * tau,
    }
    return _combine(_bonus(e, omega, 0.001, 0.001, WIDE_BAND), terms)


def graded(theta: ArrayLike, omega: ArrayLike, tau: ArrayLike, theta_ref: float, theta0: float):
    """Eq. 2 with its bands graded: 2 − |e| / 0.02 if |e| < 0.02 (1 at the wide band's edge, 2 at the
    target, at any speed), else eq. 2's penalty. Eq. 2's bands are flat: with exploration noise its
    tight band (which also wants |ω| < 0.001) is never met, so a hold anywhere within 20 mrad earns
    the same and nothing teaches a smooth policy to centre it."""
    _, terms = normalized(theta, omega, tau, theta_ref, theta0)
    closeness = 1.0 - np.abs(theta - theta_ref) / WIDE_BAND
    return _combine(np.where(closeness > 0, 1.0 + closeness, 0.0), terms)


def ise(theta: ArrayLike, omega: ArrayLike, tau: ArrayLike, theta_ref: float, theta0: float):
    """Eq. 2's angle term alone, −(π e / (θ_ref − θ0))², everywhere: no bands, no velocity or torque
    terms. An episode's return is then −π² Σ e² / (θ_ref − θ0)², the ISE the metrics score (less
    its n = 0 term) in units of the task's distance: maximizing it is the DP's objective."""
    angle = _angle(theta - theta_ref, theta_ref, theta0)
    zero = np.zeros_like(angle)
    return angle, {"reward_angle": angle, "reward_velocity": zero, "reward_torque": zero, "reward_bonus": zero}


def _angle(e: ArrayLike, theta_ref: float, theta0: float) -> ArrayLike:
    scaled = np.pi * e / (theta_ref - theta0)
    return -(scaled * scaled)


def _bonus(e: ArrayLike, omega: ArrayLike, tight: float, slow: float, band: float) -> ArrayLike:
    """2 inside the tight band at low speed, 1 inside the wide band, else 0."""
    return np.where((np.abs(e) < tight) & (np.abs(omega) < slow), 2.0, np.where(np.abs(e) < band, 1.0, 0.0))


def _combine(bonus: ArrayLike, terms: dict):
    terms["reward_bonus"] = bonus
    penalty = terms["reward_angle"] + terms["reward_velocity"] + terms["reward_torque"]
    return np.where(bonus > 0, bonus, penalty), terms


REWARDS = {"basic": basic, "normalized": normalized, "graded": graded, "ise": ise}
