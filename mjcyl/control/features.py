"""The Q-network's inputs: the observation (θ, ω, θ_ref) as task-relative numbers of order one, and
optionally the switching function of time-optimal control near the target."""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

INPUTS = ("raw", "scaled", "switching")
# rad: tanh(σ / this) resolves the switching curve to a few control steps (ω Δt ≈ 0.03 rad at 3 rad/s)
SIGMA_FINE = 0.05


def scaling_kwargs(theta0: float, theta_ref: float, cylinder, tau_max: float, inputs: str, extra: int = 0) -> dict:
    """TaskScaling's arguments for a task (θ0 → θ_ref) and plant, for `inputs` "scaled" or "switching"."""
    kwargs = {
        "theta_ref": float(theta_ref),
        "span": abs(theta_ref - theta0),
        "omega_scale": cylinder.speed_scale(tau_max),
        "brake": tau_max / float(cylinder.inertia(theta_ref)) if inputs == "switching" else None,
    }
    return kwargs | ({"extra": extra} if extra else {})


class TaskScaling(BaseFeaturesExtractor):
    """((θ − θ_ref) / span, ω / omega_scale): the error e in units of the task's distance |θ_ref − θ0|
    and the speed in units of the fastest an episode gets. θ_ref is dropped (one per policy).

    With `brake` [rad/s²] (τ_max / J(θ_ref): what full torque does at the target) two more inputs:
    σ / span and tanh(σ / SIGMA_FINE), with σ = e + ω|ω| / (2 brake) the switching function of
    time-optimal bang-bang control of the double integrator ë = ±brake (σ < 0: full torque toward the
    target still stops in time; σ > 0: brake now). Gravity is left out of it; the network learns the
    rest. Without it the braking curve is a thin diagonal in (e, ω) that the network blurs, and the
    policies coast into the target rather than brake (docs/training.md).

    With `extra` > 0, the observation's entries after θ_ref (the previous action, in τ_max) are
    passed on as they are: already of order one.

    Fixed constants, not running statistics, so the saved policy needs nothing else to be played."""

    center: torch.Tensor  # buffers, registered in __init__ (nn.Module's __getattr__ is typed Tensor | Module)
    scale: torch.Tensor

    def __init__(
        self,
        observation_space: gym.spaces.Box,
        theta_ref: float,
        span: float,
        omega_scale: float,
        brake: float | None = None,
        extra: int = 0,
    ) -> None:
        super().__init__(observation_space, features_dim=(2 if brake is None else 4) + int(extra))
        self.register_buffer("center", torch.tensor([theta_ref, 0.0], dtype=torch.float32))
        self.register_buffer("scale", torch.tensor([span, omega_scale], dtype=torch.float32))
        self.brake, self.extra = brake, int(extra)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        x = observations[:, :2] - self.center
        scaled = x / self.scale
        parts = [scaled]
        if self.brake is not None:
            e, omega = x[:, :1], x[:, 1:]
            sigma = e + omega * omega.abs() / (2.0 * self.brake)
            parts += [sigma / self.scale[0], torch.tanh(sigma / SIGMA_FINE)]
        if self.extra:
            parts.append(observations[:, 3 : 3 + self.extra])
        return torch.cat(parts, dim=1) if len(parts) > 1 else scaled
