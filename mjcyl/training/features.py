"""The Q-network's input scaling: the observation (θ, ω, θ_ref) as task-relative numbers of order one."""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor


class TaskScaling(BaseFeaturesExtractor):
    """((θ − θ_ref) / span, ω / omega_scale): the error in units of the task's distance |θ_ref − θ0|
    and the speed in units of the fastest an episode gets. θ_ref is dropped (one per policy). Fixed
    constants, not running statistics, so the saved policy needs nothing else to be played."""

    def __init__(self, observation_space: gym.spaces.Box, theta_ref: float, span: float, omega_scale: float) -> None:
        super().__init__(observation_space, features_dim=2)
        self.register_buffer("center", torch.tensor([theta_ref, 0.0], dtype=torch.float32))
        self.register_buffer("scale", torch.tensor([span, omega_scale], dtype=torch.float32))

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return (observations[:, :2] - self.center) / self.scale
