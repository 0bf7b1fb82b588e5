"""The networks' inputs: the observation (θ, ω, θ_ref) as task-relative numbers of order one, and
optionally the switching function of time-optimal control near the target (TaskScaling); or, for a
policy of any target, a history of angle readings and its own torques (BenchInputs)."""

from __future__ import annotations

import math

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from mjcyl.timing import MAX_HISTORY

INPUTS = ("raw", "scaled", "switching", "bench")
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


class BenchInputs(BaseFeaturesExtractor):
    """The inputs of a policy for any target, cylinder and sensor, from an observation of
    1 + 2 `history` numbers: θ_ref, the last `history` angle readings θ_0 (newest) … θ_(H−1), and
    the last `history` torques it commanded a_1 (last) … a_H, in τ_max. It sees no rate: a finite
    difference of the readings serves angle-only and rate sensors alike. Of order one:

    - e/π and tanh(e / SIGMA_FINE) with e = θ_0 − θ_ref (targets up to a revolution away, and the
      band that scores);
    - sin 2θ_0, cos 2θ_0 (the cylinder turned by π is the same: where gravity pushes) and cos 2θ_ref
      (+1 a target lying on its minor axis, stable; −1 upright);
    - the speeds between readings, (θ_k − θ_(k+1)) / (dt · omega_scale), k = 0 … H−2;
    - the switching function σ = e + ω̂|ω̂| / (2 b) as TaskScaling's (σ/π, tanh(σ / SIGMA_FINE)),
      ω̂ the newest speed and b `brake_stable` or `brake_upright` by the target's kind;
    - the commanded torques a_1 … a_H as they are (they carry what the late readings do not show yet).

    Fixed constants, as TaskScaling's: the saved policy needs nothing else to be played."""

    def __init__(
        self,
        observation_space: gym.spaces.Box,
        history: int,
        dt: float,
        omega_scale: float,
        brake_stable: float,
        brake_upright: float,
    ) -> None:
        if not (isinstance(history, int) and 2 <= history <= MAX_HISTORY):
            raise ValueError(f"history must be an int from 2 to {MAX_HISTORY}, got {history!r}")
        if observation_space.shape != (1 + 2 * history,):
            raise ValueError(f"BenchInputs of history {history} wants {1 + 2 * history} numbers")
        super().__init__(observation_space, features_dim=7 + 2 * history - 1)
        self.history, self.dt, self.omega_scale = history, float(dt), float(omega_scale)
        self.brake_stable, self.brake_upright = float(brake_stable), float(brake_upright)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        h = self.history
        theta_ref, theta, commands = observations[:, :1], observations[:, 1 : 1 + h], observations[:, 1 + h :]
        e = theta[:, :1] - theta_ref
        speeds = (theta[:, :-1] - theta[:, 1:]) / (self.dt * self.omega_scale)
        kind = torch.cos(2.0 * theta_ref)
        brake = torch.where(kind > 0, self.brake_stable, self.brake_upright)
        omega = speeds[:, :1] * self.omega_scale
        sigma = e + omega * omega.abs() / (2.0 * brake)
        parts = [
            e / math.pi,
            torch.tanh(e / SIGMA_FINE),
            torch.sin(2.0 * theta[:, :1]),
            torch.cos(2.0 * theta[:, :1]),
            kind,
            speeds,
            sigma / math.pi,
            torch.tanh(sigma / SIGMA_FINE),
            commands,
        ]
        return torch.cat(parts, dim=1)


def bench_kwargs(plant, history: int, dt: float) -> dict:
    """BenchInputs' arguments for `history` readings of period `dt`, scaled for `plant` (the nominal
    one: the policy is not told the true cylinder)."""
    cylinder = plant.cylinder
    return {
        "history": int(history),
        "dt": float(dt),
        "omega_scale": float(cylinder.speed_scale(plant.tau_max)),
        "brake_stable": float(plant.tau_max / float(cylinder.inertia(0.0))),
        "brake_upright": float(plant.tau_max / float(cylinder.inertia(0.5 * math.pi))),
    }
