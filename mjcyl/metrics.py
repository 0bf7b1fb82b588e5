"""The paper's episode metrics (Section 5.3, eq. 11-12) and step-response figures.

A trajectory is sampled at the control rate: θ(nΔt) for n = 0 … N (the start state and the state
after each of the N steps) and the torque τ(n) held over [nΔt, (n+1)Δt) for n = 0 … N−1.
"""

from __future__ import annotations

import math

import numpy as np

from mjcyl.rewards import WIDE_BAND

SETTLE_BAND = WIDE_BAND  # rad: |e| within this counts as settled (the paper's normalized-reward band)
ERROR_BAND_WINDOW = 5.0  # s: the error band is max |e| over the last this many seconds
METRIC_NAMES = (
    "ise",
    "itse",
    "settling_time",
    "error_band",
    "overshoot",
    "effort",
    "switches",
    "torque_variation",
    "torque_step_std",
    "caps_smoothness",
    "peak_torque",
)


def episode_metrics(
    theta: np.ndarray,
    tau: np.ndarray,
    theta_ref: float,
    theta0: float,
    dt: float,
    tau_max: float,
    episode_steps: int | None = None,
) -> dict:
    """ISE, ITSE, settling time, error band, overshoot, control effort, torque switches, variation and
    smoothness, and peak torque.

    theta: N+1 angles θ(nΔt) [rad], unwrapped; tau: N torques [N m]; dt: the control period [s];
    tau_max: the torque limit [N m].
    e(n) = θ(nΔt) − θ_ref, t(n) = nΔt.
    - ise = Σ e² Δt [rad² s]; itse = Σ t e² Δt [rad² s²] (paper eq. 11-12, n = 0 … N).
    - settling_time [s]: the first t(n) from which |e| ≤ 0.02 rad to the end; None if the last
      sample is outside the band.
    - error_band [rad]: max |e| over the samples with t ≥ t(N) − 5 s.
    - overshoot [rad]: how far θ went past θ_ref in the direction from θ0 to θ_ref (≥ 0).
    - effort = Σ |τ| Δt [N m s]; switches: how often sign(τ) changes between consecutive steps.
    - torque_variation = Σ |τ(n+1) − τ(n)| / τ_max: the torque's total variation in units of the
      limit (a bang-bang switch from −τ_max to +τ_max adds 2; a smooth hold adds next to nothing).
    - torque_step_std = std(τ(n+1) − τ(n)) / τ_max: RealAIGym's smoothness score.
    - caps_smoothness: CAPS's frequency-weighted smoothness of τ / τ_max (`caps_smoothness`).
    - peak_torque = max |τ| / τ_max.

    An episode cut short (fewer than `episode_steps` torques: its contact broke, or it diverged) is
    charged as the env's reward charges it, so that ending it early never scores better than never
    moving: its ISE and ITSE add those of standing at e_w for the whole episode (n = 0 … episode_steps),
    e_w the farther from the target of where it ended and of the start, its error band is at least
    |e_w|, and it never settled.
    """
    theta = np.asarray(theta, dtype=np.float64)
    tau = np.asarray(tau, dtype=np.float64)
    if theta.ndim != 1 or tau.shape != (theta.size - 1,):
        raise ValueError(f"need N+1 angles and N torques, got {theta.shape} and {tau.shape}")
    if not tau_max > 0:
        raise ValueError(f"tau_max must be > 0 N m, got {tau_max!r}")
    e = theta - theta_ref
    t = dt * np.arange(theta.size)
    outside = np.flatnonzero(np.abs(e) > SETTLE_BAND)
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == theta.size - 1:
        settling = None
    else:
        settling = float(t[outside[-1] + 1])
    ise, itse, band = (
        float(np.sum(e * e) * dt),
        float(np.sum(t * e * e) * dt),
        float(np.max(np.abs(e[t >= t[-1] - ERROR_BAND_WINDOW - 1e-9 * dt]))),
    )
    if episode_steps is not None and tau.size < episode_steps:  # cut short: charged
        worst = float(max(abs(e[-1]), abs(theta0 - theta_ref)))
        whole = dt * np.arange(episode_steps + 1)
        ise += worst**2 * dt * whole.size
        itse += worst**2 * dt * float(whole.sum())
        band, settling = max(band, worst), None
    direction = math.copysign(1.0, theta_ref - theta0) if theta_ref != theta0 else 0.0
    sign = np.sign(tau)
    return {
        "ise": ise,
        "itse": itse,
        "settling_time": settling,
        "error_band": band,
        "overshoot": float(max(0.0, np.max(direction * e))),
        "effort": float(np.sum(np.abs(tau)) * dt),
        "switches": int(np.count_nonzero(sign[1:] != sign[:-1])),
        "torque_variation": float(np.sum(np.abs(np.diff(tau))) / tau_max),
        "torque_step_std": float(np.std(np.diff(tau)) / tau_max) if tau.size > 1 else 0.0,
        "caps_smoothness": caps_smoothness(tau / tau_max, dt),
        "peak_torque": float(np.max(np.abs(tau)) / tau_max) if tau.size else 0.0,
    }


def caps_smoothness(action: np.ndarray, dt: float) -> float:
    """Mysore et al. 2021 (CAPS), Sm = 2 / (n f_s) Σ_i M_i f_i over the n bins of the action's
    one-sided spectrum: M_i = 2 |X_i| / N the amplitude at frequency f_i = i f_s / N, f_s = 1 / dt
    (the DC bin, f = 0, adds nothing). Lower is smoother: a sine of amplitude A at f adds 2 A f / (n f_s);
    0 for a constant."""
    action = np.asarray(action, dtype=np.float64)
    if action.size < 2:
        return 0.0
    amplitude = 2.0 * np.abs(np.fft.rfft(action)) / action.size
    frequency = np.fft.rfftfreq(action.size, dt)
    return float(2.0 * np.sum(amplitude * frequency) / (amplitude.size / dt))
