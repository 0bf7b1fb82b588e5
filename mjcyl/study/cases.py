"""The robustness study's cell: one episode of a controller designed for the nominal cylinder,
on a true plant and sensor (mjcyl.study.robustness runs them; mjcyl.study.cells stores them)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass

from analytic import Plant
from mjcyl.controller_names import file_stem
from mjcyl.disturbance import Disturbance
from mjcyl.lab import NOMINAL
from mjcyl.tasks import TASKS
from mjcyl.timing import EPISODE_STEPS

# The fields that came after the robustness study's first cases, with their defaults.
LATER = {
    "source_sha256": None,
    "steps": EPISODE_STEPS,
    "theta0": None,
    "torque_response": 1.0,
    "torque_noise": 0.0,
    "pulses": 0,
    "theta_ref": None,
    "omega0": 0.0,
    "angle_only": False,
}
ORACLE_GRID = (401, 201)  # (θ, ω) nodes of the oracles' DP tables: mjcyl.study.robustness says what it costs
ORACLE_SPAN = 1.5 * math.pi + 0.6  # rad: the θ span of h2v's oracle grid (mjcyl.control.dp.default_grid)


@dataclass(frozen=True)
class Case:
    """One episode: `controller` (one of ours, "su", "dp", "dqn", ..., or "oracle", or anyone's as
    MODULE:FACTORY with `source_sha256` its file's digest) on `task` and `backend`, the true plant
    NOMINAL with `plant` (name, value) pairs replaced, the sensor's noise and latency. A trained one
    plays `policy` (a file; None: the shipped one) and its sha256; `predict` carries a late reading
    to now through the nominal model (a Smith predictor). The scorecard's cases add the episode's
    `steps`, a start `theta0` other than the task's (None: the task's), and the actuator's
    disturbance (mjcyl.disturbance: `torque_response`, `torque_noise` [N m], `pulses`). The random-target
    set's (mjcyl.lab.TARGETS) add a target `theta_ref` other than the task's and a moving start `omega0`;
    with `angle_only` the sensor gives the angle alone."""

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
    steps: int = EPISODE_STEPS
    theta0: float | None = None
    torque_response: float = 1.0
    torque_noise: float = 0.0
    pulses: int = 0
    theta_ref: float | None = None
    omega0: float = 0.0
    angle_only: bool = False

    @property
    def key(self) -> str:
        """File-name safe and unique per case: the controller, task and backend, then a digest."""
        what = dataclasses.asdict(self) | ({"grid": self.oracle_shape()} if self.controller == "oracle" else {})
        for name, default in LATER.items():  # at their defaults: the keys cases had before these came
            if what[name] == default:
                del what[name]
        digest = hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:16]
        return f"{file_stem(self.controller)}-{self.task}-{self.backend}-{digest}"

    @property
    def cost(self) -> float:
        """For ordering the work: the oracles (a DP solve each) first."""
        return 1.0 if self.controller == "oracle" else 0.0

    def true_plant(self) -> Plant:
        return NOMINAL.replace(**dict(self.plant))

    def oracle(self) -> Case:
        """The oracle's case for this one's cylinder and start: no noise, no latency, no actuator lag,
        no disturbance."""
        plant = tuple((name, value) for name, value in self.plant if name != "actuator_lag")
        return Case(
            "oracle",
            self.task,
            self.backend,
            plant,
            steps=self.steps,
            theta0=self.theta0,
            theta_ref=self.theta_ref,
            omega0=self.omega0,
        )

    def oracle_shape(self) -> tuple[int, int]:
        """The oracle's DP grid: ORACLE_GRID, with θ nodes added for a target of the case's own in
        proportion to its span, so that a target a revolution away is solved at h2v's resolution."""
        if self.theta_ref is None:
            return ORACLE_GRID
        theta0 = TASKS[self.task].theta0 if self.theta0 is None else self.theta0
        span = abs(self.theta_ref - theta0) + math.pi + 0.6
        nodes = max(ORACLE_GRID[0], math.ceil(ORACLE_GRID[0] * span / ORACLE_SPAN))
        return (nodes | 1, ORACLE_GRID[1])  # odd, as the default's

    def disturbance(self) -> Disturbance | None:
        """The actuator's disturbance, None where it has none."""
        disturbance = Disturbance(self.torque_response, self.torque_noise, self.pulses)
        return None if disturbance == Disturbance() else disturbance

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)
