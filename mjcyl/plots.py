"""Headless matplotlib figures of an episode: θ(t) and τ(t) (paper Fig. 11/12), phase portrait (Fig. 9/13)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: no display on CI or servers
import matplotlib.pyplot as plt

from mjcyl.rollout import Trajectory


def response(traj: Trajectory, path: Path, title: str = "") -> Path:
    """θ(t) with θ_ref dashed above, τ(t) below (steps: the torque is held per control period)."""
    fig, (ax_theta, ax_tau) = plt.subplots(2, 1, figsize=(7, 5), sharex=True, constrained_layout=True)
    ax_theta.plot(traj.t, traj.theta, lw=1.2, label="θ")
    ax_theta.axhline(traj.theta_ref, ls="--", color="tab:red", lw=1, label="θ_ref")
    ax_theta.set_ylabel("θ [rad]")
    ax_theta.legend(loc="best")
    ax_theta.set_title(title)
    ax_tau.step(traj.t[:-1], 1e3 * traj.tau, where="post", lw=1, color="tab:green")
    ax_tau.set_ylabel("τ [mN m]")
    ax_tau.set_xlabel("t [s]")
    for ax in (ax_theta, ax_tau):
        ax.grid(alpha=0.3)
    ax_tau.set_xlim(0.0, _transient_end(traj))
    return _save(fig, path)


def phase(traj: Trajectory, path: Path, title: str = "") -> Path:
    """The phase portrait (θ, ω) of the manoeuvre (see _transient_end), colored by time, θ_ref dashed."""
    fig, ax = plt.subplots(figsize=(6, 4.5), constrained_layout=True)
    shown = traj.t <= _transient_end(traj) + 1e-9
    theta, omega, t = traj.theta[shown], traj.omega[shown], traj.t[shown]
    points = ax.scatter(theta, omega, c=t, s=4, cmap="viridis")
    ax.plot(theta, omega, lw=0.4, color="0.6", zorder=0)
    ax.axvline(traj.theta_ref, ls="--", color="tab:red", lw=1, label="θ_ref")
    fig.colorbar(points, ax=ax, label="t [s]")
    ax.set_xlabel("θ [rad]")
    ax.set_ylabel("ω [rad/s]")
    ax.set_title(title)
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    return _save(fig, path)


def _transient_end(traj: Trajectory) -> float:
    """Show the manoeuvre, not 20 s of holding: twice the settling time, at least 3 s."""
    settle = traj.metrics()["settling_time"]
    end = traj.t[-1] if settle is None else max(3.0, 2.0 * settle)
    return float(min(end, traj.t[-1]))


def _save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


__all__ = ["phase", "response"]
