"""The paper's four tasks (Section 3.2): start angle θ0 → reference angle θ_ref, at rest; any other
start (moving too) and target is the same Task with its values replaced."""

from __future__ import annotations

import math
from typing import NamedTuple


class Task(NamedTuple):
    name: str
    theta0: float
    theta_ref: float
    description: str
    omega0: float = 0.0  # rad/s: the start's speed (the paper's tasks start at rest)


TASKS: dict[str, Task] = {
    "v2v": Task("v2v", math.pi / 2, 3 * math.pi / 2, "vertical to vertical, half a turn"),
    "h2v": Task("h2v", 0.0, math.pi / 2, "horizontal to vertical (swing up, hold upright)"),
    "h2h": Task("h2h", 0.0, math.pi, "horizontal to horizontal, over the upright barrier"),
    "v2h": Task("v2h", math.pi / 2, math.pi, "vertical to horizontal (release and brake)"),
}


def get_task(task: str | Task) -> Task:
    """A task by name, resolved once where a name comes in (the CLI, the env's constructor); a Task passes."""
    if isinstance(task, Task):
        return task
    try:
        return TASKS[task]
    except KeyError:
        raise ValueError(f"unknown task {task!r}; valid: {sorted(TASKS)}") from None
