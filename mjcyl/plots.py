"""Headless matplotlib figures: an episode's θ(t) and τ(t) (paper Fig. 11/12) and phase portrait
(Fig. 9/13), and a training curve (Fig. 7)."""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: no display on CI or servers
import matplotlib.pyplot as plt
import numpy as np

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


def training_curve(log_csv: Path, eval_csv: Path, path: Path, title: str = "", window: int = 20) -> Path:
    """The mean reward per step of each training episode, with its moving average over `window`
    episodes (as the paper's Fig. 7), against episodes; below it, the evaluation ISE if any ran."""
    rows, evals = _read_csv(log_csv), _read_csv(eval_csv)
    episode = np.array([int(r["episode"]) for r in rows])
    reward = np.array([float(r["mean_reward"]) for r in rows])
    evals = [(int(r["timesteps"]), float(r["ise"])) for r in evals]
    fig, axes = plt.subplots(2 if evals else 1, 1, figsize=(7, 5 if evals else 3.5), constrained_layout=True)
    ax = axes[0] if evals else axes
    ax.plot(episode, reward, lw=0.5, color="0.7", label="episode")
    if len(reward) >= window:
        smooth = np.convolve(reward, np.ones(window) / window, mode="valid")
        ax.plot(episode[window - 1 :], smooth, lw=1.5, label=f"moving average ({window})")
    ax.set_xlabel("episode")
    ax.set_ylabel("mean reward per step")
    ax.set_title(title)
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    if evals:
        steps, ise = np.array(evals).T
        axes[1].semilogy(steps, ise, ".-", lw=1)
        axes[1].set_xlabel("env steps")
        axes[1].set_ylabel("evaluation ISE [rad² s]")
        axes[1].grid(alpha=0.3, which="both")
    return _save(fig, path)


def _read_csv(path: Path) -> list[dict]:
    if not Path(path).is_file():
        return []
    with Path(path).open(newline="") as f:
        return list(csv.DictReader(f))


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


__all__ = ["phase", "response", "training_curve"]
