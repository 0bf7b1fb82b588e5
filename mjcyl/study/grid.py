"""The grid of the paper's study: cells, each one unit of work with a stable key.

A cell is one method on one task and cylinder: SU or DP (deterministic, so one cell each), or a DQN
trained on one backend with one seed. Every cell is evaluated on both backends, so the DQN cells
trained on each backend give the transfer matrix too.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from mjcyl.paper import A_SWEEP, DEFAULT, MASS_SWEEP, SWEEP_B

METHODS = ("dqn", "su", "dp")
BACKENDS = ("analytic", "mujoco")
SWEEP_TASKS = ("h2v", "h2h")  # the paper sweeps the cylinder on these two
ALL_TASKS = ("v2v", "h2v", "h2h", "v2h")
# quick and tables train on MuJoCo just once, where it is quickest (v2h: about 5 min; the others take up to
# 17 min at its 0.95 k steps/s), so the transfer matrix has both directions within the budget.
QUICK_MUJOCO_TRAINING = ("v2h", DEFAULT)


@dataclass(frozen=True)
class Cell:
    method: str  # "dqn" | "su" | "dp"
    task: str
    mass: float  # kg
    a: float  # m
    b: float = SWEEP_B  # m
    train_backend: str | None = None  # dqn: the backend it trains on
    seed: int | None = None  # dqn
    timesteps: int | None = None  # dqn: a budget other than the config's (small test grids)

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"unknown method {self.method!r}; valid: {list(METHODS)}")
        trained = self.method == "dqn"
        if trained != (self.train_backend is not None and self.seed is not None):
            raise ValueError("a dqn cell needs train_backend and seed; su and dp cells take neither")
        if self.train_backend is not None and self.train_backend not in BACKENDS:
            raise ValueError(f"unknown backend {self.train_backend!r}; valid: {list(BACKENDS)}")

    @property
    def key(self) -> str:
        """A file-name-safe name, unique per cell: dqn-h2v-m20-a34-b26-analytic-s0."""
        parts = [
            self.method,
            self.task,
            f"m{_num(1e3 * self.mass)}",
            f"a{_num(1e3 * self.a)}",
            f"b{_num(1e3 * self.b)}",
        ]
        if self.method == "dqn":
            assert self.train_backend is not None  # __post_init__: a dqn cell has one
            parts += [self.train_backend, f"s{self.seed}"]
            if self.timesteps is not None:
                parts.append(f"t{self.timesteps}")
        return "-".join(parts)

    @property
    def cost(self) -> float:
        """A rough ordering of the work: DQN on MuJoCo, DQN, DP, SU."""
        if self.method == "dqn":
            return 3.0 if self.train_backend == "mujoco" else 2.0
        return 1.0 if self.method == "dp" else 0.0

    @property
    def cylinder(self) -> dict:
        return {"mass": self.mass, "a": self.a, "b": self.b}

    @property
    def params(self) -> tuple[float, float]:
        """(m in g, a in mm), as the paper's tables name cylinders."""
        return round(1e3 * self.mass, 3), round(1e3 * self.a, 3)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


GRIDS = ("quick", "tables", "full")


def study_grid(grid: str = "full", seeds: int = 3) -> list[Cell]:
    """The study's cells. "full": h2v and h2h over the mass sweep (a 34 mm) and the semi-major axis
    sweep (m 20 g), all four tasks at the defaults; SU and DP once each, the DQN per seed trained on
    each backend. "tables": every cell of the paper's Tables 2-4 (the same cylinders) with one seed,
    DQNs trained on the analytic backend and once on MuJoCo (QUICK_MUJOCO_TRAINING). "quick": the
    tables grid without the a-sweep. Each grid holds the one before it, so a run resumes into the next."""
    if grid not in GRIDS:
        raise ValueError(f"unknown grid {grid!r}; valid: {list(GRIDS)}")
    if seeds < 1:
        raise ValueError(f"seeds must be >= 1, got {seeds}")
    seeds = seeds if grid == "full" else 1
    sweep = MASS_SWEEP if grid == "quick" else tuple(dict.fromkeys(MASS_SWEEP + A_SWEEP))
    combos = [(task, DEFAULT) for task in ALL_TASKS]
    combos += [(task, params) for task in SWEEP_TASKS for params in sweep if params != DEFAULT]
    cells = []
    for task, (m_g, a_mm) in combos:
        mass, a = m_g / 1e3, a_mm / 1e3
        cells += [Cell("su", task, mass, a), Cell("dp", task, mass, a)]
        for backend in BACKENDS:
            if grid != "full" and backend == "mujoco" and (task, (m_g, a_mm)) != QUICK_MUJOCO_TRAINING:
                continue
            cells += [Cell("dqn", task, mass, a, train_backend=backend, seed=s) for s in range(seeds)]
    return cells


def _num(value: float) -> str:
    return f"{value:g}".replace(".", "p")
