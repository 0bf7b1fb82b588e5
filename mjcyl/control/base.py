"""What every controller is: a feedback law on (θ, ω), reset at the start of each episode."""

from __future__ import annotations

from typing import Protocol


class Controller(Protocol):
    """`action_type` says what __call__ returns: "continuous" → a torque [N m], "discrete" → 0/1/2
    (−τ_max, 0, +τ_max), matching the env's action types."""

    action_type: str

    def reset(self) -> None: ...

    def __call__(self, theta: float, omega: float) -> float | int: ...


class Quantized:
    """A torque controller made discrete for the env's three actions, by error feedback.

    Each step emits the level in {−1, 0, +1}·τ_max nearest to the requested torque plus the
    quantization error carried from the previous steps (first-order sigma-delta), so the torque
    averaged over a few steps follows the continuous law instead of a dead band around zero.
    """

    action_type = "discrete"

    def __init__(self, controller: Controller, tau_max: float) -> None:
        if controller.action_type != "continuous" or getattr(controller, "field_angle", False):
            raise ValueError("only a continuous-torque controller can be quantized (SU: field_angle=False)")
        self.controller, self.tau_max = controller, tau_max
        self.reset()

    def reset(self) -> None:
        self.controller.reset()
        self._carry = 0.0

    def __call__(self, theta: float, omega: float) -> int:
        wanted = self.controller(theta, omega) / self.tau_max + self._carry
        level = max(-1, min(1, round(wanted)))
        self._carry = max(-1.0, min(1.0, wanted - level))
        return level + 1
