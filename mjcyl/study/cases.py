"""The robustness study's cell: one episode of a controller designed for the nominal cylinder,
on a true plant and sensor (mjcyl.study.robustness runs them; mjcyl.study.cells stores them)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass

from analytic import Plant
from mjcyl.lab import NOMINAL

ORACLE_GRID = (401, 201)  # (θ, ω) nodes of the oracles' DP tables: mjcyl.study.robustness says what it costs


@dataclass(frozen=True)
class Case:
    """One episode: `controller` ("su" | "dp" | "dqn", or "oracle") on `task` and `backend`, the true
    plant NOMINAL with `plant` (name, value) pairs replaced, the sensor's noise and latency. A DQN
    plays `policy` (a file; None: the shipped one) and its sha256; `predict` carries a late reading
    to now through the nominal model (a Smith predictor)."""

    controller: str
    task: str
    backend: str
    plant: tuple[tuple[str, float], ...] = ()
    sigma_theta: float = 0.0
    sigma_omega: float = 0.0
    latency: int = 0
    policy: str | None = None
    policy_sha256: str | None = None
    predict: bool = False
    seed: int = 0

    @property
    def key(self) -> str:
        """File-name safe and unique per case: the controller, task and backend, then a digest."""
        what = dataclasses.asdict(self) | ({"grid": ORACLE_GRID} if self.controller == "oracle" else {})
        digest = hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:16]
        return f"{self.controller}-{self.task}-{self.backend}-{digest}"

    @property
    def cost(self) -> float:
        """For ordering the work: the oracles (a DP solve each) first."""
        return 1.0 if self.controller == "oracle" else 0.0

    def true_plant(self) -> Plant:
        return NOMINAL.replace(**dict(self.plant))

    def oracle(self) -> Case:
        """The oracle's case for this one's cylinder: no noise, no latency, no actuator lag."""
        plant = tuple((name, value) for name, value in self.plant if name != "actuator_lag")
        return Case("oracle", self.task, self.backend, plant)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)
