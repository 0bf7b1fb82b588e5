"""TVLQR with its torque weighed 100 x more than SU's LQR weighs it: softer gains, so less of a
noisy sensor's noise reaches the torque (docs/bench-controller.md). Play it with
`mjcyl robustness --controller docs/examples/soft_tvlqr.py:make --task h2v --predict ...`."""

from mjcyl.control import Design
from mjcyl.control.tvlqr import TVLQR


def make(design: Design) -> TVLQR:
    return TVLQR(design, torque_weight=100.0)
