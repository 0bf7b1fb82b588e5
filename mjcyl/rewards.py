"""The paper's rewards: eq. 1 ("basic") and the distance-normalized eq. 2 ("normalized").

Each returns (reward, terms); terms holds the in-band bonus and the three penalty terms of the
"otherwise" branch (angle, velocity, torque), computed always so they can be logged.
"""

from __future__ import annotations

import math


def basic(theta: float, omega: float, tau: float, theta_ref: float, theta0: float) -> tuple[float, dict]:
    """Eq. 1: 2 if |e| < 0.01 and |ω| < 1; 1 if |e| < 0.05; else −(e² + 0.1 ω² + 0.001 τ²)."""
    e = theta - theta_ref
    terms = {
        "reward_angle": -(e * e),
        "reward_velocity": -0.1 * omega * omega,
        "reward_torque": -0.001 * tau * tau,
    }
    bonus = 2.0 if abs(e) < 0.01 and abs(omega) < 1.0 else 1.0 if abs(e) < 0.05 else 0.0
    return _combine(bonus, terms)


def normalized(theta: float, omega: float, tau: float, theta_ref: float, theta0: float) -> tuple[float, dict]:
    """Eq. 2: 2 if |e| < 0.001 and |ω| < 0.001; 1 if |e| < 0.02;
    else −[(π e / (θ_ref − θ0))² + 0.025 ω² + 4000 τ²]."""
    e = theta - theta_ref
    scaled = math.pi * e / (theta_ref - theta0)
    terms = {
        "reward_angle": -(scaled * scaled),
        "reward_velocity": -0.025 * omega * omega,
        "reward_torque": -4000.0 * tau * tau,
    }
    bonus = 2.0 if abs(e) < 0.001 and abs(omega) < 0.001 else 1.0 if abs(e) < 0.02 else 0.0
    return _combine(bonus, terms)


def _combine(bonus: float, terms: dict) -> tuple[float, dict]:
    terms["reward_bonus"] = bonus
    reward = bonus if bonus else terms["reward_angle"] + terms["reward_velocity"] + terms["reward_torque"]
    return reward, terms


REWARDS = {"basic": basic, "normalized": normalized}
