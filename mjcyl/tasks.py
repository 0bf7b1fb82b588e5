"""The paper's four tasks (Section 3.2): start angle θ0 → reference angle θ_ref, at rest."""

from __future__ import annotations

import math
from typing import NamedTuple


class Task(NamedTuple):
    theta0: float
    theta_ref: float
    description: str


TASKS: dict[str, Task] = {
    "v2v": Task(math.pi / 2, 3 * math.pi / 2, "vertical to vertical, half a turn"),
    "h2v": Task(0.0, math.pi / 2, "horizontal to vertical (swing up, hold upright)"),
    "h2h": Task(0.0, math.pi, "horizontal to horizontal, over the upright barrier"),
    "v2h": Task(math.pi / 2, math.pi, "vertical to horizontal (release and brake)"),
}


def get_task(name: str) -> Task:
    try:
        return TASKS[name]
    except KeyError:
        raise ValueError(f"unknown task {name!r}; valid: {sorted(TASKS)}") from None
