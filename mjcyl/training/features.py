"""Where TaskScaling lived before it moved beside the policies it belongs to (mjcyl.control.features):
a model saved then names this path, and SB3's trusted load (--trust-policy) imports it."""

from mjcyl.control.features import INPUTS, SIGMA_FINE, TaskScaling

__all__ = ["INPUTS", "SIGMA_FINE", "TaskScaling"]
