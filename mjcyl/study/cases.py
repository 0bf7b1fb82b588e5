"""The robustness study's cell: one episode of a controller designed for the nominal cylinder,
on a true plant and sensor (mjcyl.study.robustness runs them; mjcyl.study.cells stores them)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass

from analytic import Plant
from mjcyl.controller_names import file_stem
from mjcyl.lab import NOMINAL

ORACLE_GRID = (401, 201)  # (θ, ω) nodes of the oracles' DP tables: mjcyl.study.robustness says what it costs


@dataclass(frozen=True)
class Case:
    """One episode: `controller` (one of ours, "su", "dp", "dqn", ..., or "oracle", or anyone's as
    MODULE:FACTORY with `source_sha256` its file's digest) on `task` and `backend`, the true plant
    NOMINAL with `plant` (name, value) pairs replaced, the sensor's noise and latency. A trained one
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
    source_sha256: str | None = None

    @property
    def key(self) -> str:
        """File-name safe and unique per case: the controller, task and backend, then a digest."""
        what = dataclasses.asdict(self) | ({"grid": ORACLE_GRID} if self.controller == "oracle" else {})
        if what["source_sha256"] is None:  # ours: the keys they had before anyone's could be played
            del what["source_sha256"]
        digest = hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:16]
        return f"{file_stem(self.controller)}-{self.task}-{self.backend}-{digest}"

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
