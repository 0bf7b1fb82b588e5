"""Headless matplotlib figures: an episode's θ(t) and τ(t) (paper Fig. 11/12) and phase portrait
(Fig. 9/13), a training curve (Fig. 7), the reward heatmaps (Fig. 6) and a grid of θ(t) over
parameter sets (Fig. 8)."""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: no display on CI or servers
import matplotlib.pyplot as plt
import numpy as np

from mjcyl import rewards
from mjcyl.files import replacing
from mjcyl.tasks import get_task
from mjcyl.trajectory import Trajectory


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
    ax_tau.set_xlim(0.0, traj.manoeuvre_end())
    return _save(fig, path)


def phase(traj: Trajectory, path: Path, title: str = "") -> Path:
    """The phase portrait (θ, ω) of the manoeuvre (see Trajectory.manoeuvre_end), θ_ref dashed. The
    colour runs over time until the run settles (the hold after it, a dot at the target, takes the
    last colour), so the swing, not the hold, spans the colour scale; start and end are marked."""
    fig, ax = plt.subplots(figsize=(6, 4.5), constrained_layout=True)
    shown = traj.t <= traj.manoeuvre_end() + 1e-9
    theta, omega, t = traj.theta[shown], traj.omega[shown], traj.t[shown]
    settle = traj.metrics()["settling_time"]
    until = float(t[-1]) if settle is None or settle <= 0 else settle
    points = ax.scatter(theta, omega, c=np.minimum(t, until), s=6, cmap="viridis", vmin=0.0, vmax=until, zorder=2)
    ax.plot(theta, omega, lw=0.4, color="0.6", zorder=1)
    ax.plot(theta[0], omega[0], "o", mfc="none", mec="k", ms=8, label="start", zorder=3)
    ax.plot(theta[-1], omega[-1], "x", color="k", ms=8, label=f"t = {t[-1]:.2f} s", zorder=3)
    ax.axvline(traj.theta_ref, ls="--", color="tab:red", lw=1, label="θ_ref")
    label = "t [s]" if settle is None else f"t [s], until it settles at {settle:.2f} s"
    fig.colorbar(points, ax=ax, label=label, extend="neither" if settle is None else "max")
    ax.set_xlabel("θ [rad]")
    ax.set_ylabel("ω [rad/s]")
    ax.set_title(title)
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    return _save(fig, path)


def training_curve(log_csv: Path, eval_csv: Path, path: Path, title: str = "", window: int = 20) -> Path:
    """The mean reward per step of each training episode, with its moving average over `window`
    episodes (as the paper's Fig. 7), against episodes; below it, the evaluation ISE if any ran."""
    rows, eval_rows = _read_csv(log_csv), _read_csv(eval_csv)
    episode = np.array([int(r["episode"]) for r in rows])
    reward = np.array([float(r["mean_reward"]) for r in rows])
    evals = [(int(r["timesteps"]), float(r["ise"])) for r in eval_rows]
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


def training_curves(series: list[tuple[str, list, list]], path: Path, title: str = "", window: int = 20) -> Path:
    """Several training runs' mean reward per step of each episode against env steps, each as its
    moving average over `window` episodes (the paper's Fig. 7 over parameter sets): (label, steps, reward)."""
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    for label, raw_steps, raw_reward in series:
        steps, reward = np.asarray(raw_steps, float), np.asarray(raw_reward, float)
        if len(reward) >= window:
            smooth = np.convolve(reward, np.ones(window) / window, mode="valid")
            ax.plot(steps[window - 1 :], smooth, lw=1.2, label=label)
    ax.set_xlabel("env steps")
    ax.set_ylabel(f"mean reward per step (moving average, {window} episodes)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    if ax.lines:
        ax.legend(loc="best", fontsize=8)
    return _save(fig, path)


def reward_heatmaps(path: Path, task: str = "h2v", names=("basic", "normalized"), omega_max: float = 10.0) -> Path:
    """The rewards over (θ, ω) at τ = 0, one panel each (paper Fig. 6: eq. 1 and eq. 2 on h2v),
    over θ0 … θ_ref widened by half the distance on each side."""
    spec = get_task(task)
    span = abs(spec.theta_ref - spec.theta0)
    lo, hi = min(spec.theta0, spec.theta_ref) - span / 2, max(spec.theta0, spec.theta_ref) + span / 2
    theta, omega = np.meshgrid(np.linspace(lo, hi, 601), np.linspace(-omega_max, omega_max, 401))
    fig, axes = plt.subplots(1, len(names), figsize=(6 * len(names), 4.5), constrained_layout=True, squeeze=False)
    for ax, name in zip(axes[0], names, strict=True):
        value, _ = rewards.REWARDS[name](theta, omega, 0.0, spec.theta_ref, spec.theta0)
        mesh = ax.pcolormesh(theta, omega, value, cmap="viridis", shading="auto")
        ax.axvline(spec.theta_ref, ls="--", color="tab:red", lw=1, label="θ_ref")
        fig.colorbar(mesh, ax=ax, label="reward")
        ax.set_xlabel("θ [rad]")
        ax.set_ylabel("ω [rad/s]")
        ax.set_title(f"{name} ({task}, τ = 0)")
        ax.legend(loc="upper right")
    return _save(fig, path)


def theta_grid(panels: list[tuple[str, Trajectory]], path: Path, title: str = "", columns: int = 4) -> Path:
    """θ(t) of several runs (e.g. over parameter sets, paper Fig. 8), one panel each, θ_ref dashed,
    each over its manoeuvre (Trajectory.manoeuvre_end)."""
    if not panels:
        raise ValueError("theta_grid needs at least one (label, trajectory)")
    columns = min(columns, len(panels))
    rows = -(-len(panels) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(3.2 * columns, 2.6 * rows), constrained_layout=True, squeeze=False)
    for ax, (label, traj) in zip(axes.flat, panels, strict=False):
        shown = traj.t <= traj.manoeuvre_end() + 1e-9
        ax.plot(traj.t[shown], traj.theta[shown], lw=1.2)
        ax.axhline(traj.theta_ref, ls="--", color="tab:red", lw=1)
        ax.set_title(label, fontsize=10)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("θ [rad]")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(panels) :]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def _read_csv(path: Path) -> list[dict]:
    if not Path(path).is_file():
        return []
    with Path(path).open(newline="") as f:
        return list(csv.DictReader(f))


def _save(fig, path: Path) -> Path:
    path = Path(path)
    try:
        with replacing(path) as temp:  # a failed save leaves the earlier figure, not half a PNG
            fig.savefig(temp, dpi=120)
    finally:
        plt.close(fig)
    return path


__all__ = ["phase", "response", "reward_heatmaps", "theta_grid", "training_curve", "training_curves"]
