"""`mjcyl score`: one controller's scorecard on the standard protocol (RealAIGym's benchmark, with
the DP oracle beside every case, which no leaderboard of theirs has).

Every episode is SCORE_STEPS long (8 s: a success settles within 0.02 rad by SUCCESS_BY = 3 s and
holds to the end, so for 5 s, the error band's window). The controller is designed for the nominal
cylinder and the task (start, target) and told nothing else; the cases, per task:

- nominal: one episode on the nominal plant with a perfect sensor and actuator;
- robustness: one axis at a time, the others nominal, POINTS values evenly over each of RANGES
  (latency: 0 to 4 steps, five values), and PROFILES episodes with PULSES random torque pulses each
  (mjcyl.disturbance): the share of successes per axis;
- the lab set (mjcyl.lab.LAB): its 100 cylinders with the lab's sensor and actuator lag;
- random resets: RESETS starts at rest, θ0 drawn uniformly within RESET_SPREAD of the task's, each
  with a controller designed for that start.

Each case has its oracle (mjcyl.study.robustness: the DP solved for the case's cylinder and start,
played over the same 8 s with a perfect sensor and actuator): ISE ratios are the case's over it.
Cases are stored as they finish, oracles shared by every controller scored into the same folder; a
rerun plays only what is missing.

The combined score is Σ WEIGHTS[part] × part over five parts, each in [0, 1] (1 the best), each the
mean over the tasks:
- optimality: min(1, oracle ISE / ISE) of the nominal episode (above 1 where the coarse oracle is
  beaten, which its grid allows by a few per cent);
- smoothness: max(0, 1 − std(Δτ) / τ_max) of the nominal episode (RealAIGym's smoothness: a
  bang-bang swing-up switching every other step scores 0, a smooth one close to 1), 0 where that
  episode is no success (as RealAIGym scores a failed swing-up);
- robustness: the success share, averaged over the axes (the pulses one of them);
- lab: the lab set's success share;
- resets: the random resets' success share.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mjcyl.controller_names import label
from mjcyl.lab import LAB, NOMINAL, SUCCESS_BY
from mjcyl.study.cases import Case
from mjcyl.study.robustness import SIGMA_OMEGA_PER_THETA, UNITS, designed_for, lab_cases, sweep_case
from mjcyl.tasks import TASKS

SCORE_STEPS = 800  # control steps: 8 s, the swing-up by 3 s and 5 s of holding
POINTS = 21  # values per axis (RealAIGym's)
RANGES: dict[str, tuple[float, float]] = {
    "mass": (0.015, 0.025),  # kg: ±25 %
    "a": (0.028, 0.0425),  # m: up to +25 %; down only to 28 mm, as a must stay above b = 26 mm
    "tau_max": (0.75e-3, 1.25e-3),  # N m: ±25 %
    "viscous": (0.0, 3e-5),  # N m s/rad: the lab set's range
    "rolling_resistance": (0.0, 5e-4),  # m: up to 2.5 x the lab set's
    "sigma_theta": (0.0, 5e-3),  # rad, with σω = 25 σθ (rad/s)
    "torque_noise": (0.0, 2e-4),  # N m: σ up to 0.2 τ_max
    "torque_response": (0.5, 1.5),  # the torque given per torque asked
    "latency": (0, 4),  # control steps: 0 to 40 ms
    "actuator_lag": (0.0, 0.02),  # s
}
PROFILES = 50  # perturbation profiles (RealAIGym's count)
PULSES = 3  # torque pulses a profile (RealAIGym's)
RESETS = 20  # random starts a task
RESET_SPREAD = math.pi / 8  # rad: a start placed by hand within 22.5° of the task's
RESET_SEED = 2024
WEIGHTS = {"optimality": 0.3, "smoothness": 0.1, "robustness": 0.3, "lab": 0.2, "resets": 0.1}  # chosen: sum 1
PARTS = tuple(WEIGHTS)


@dataclass(frozen=True)
class Protocol:
    """How much of the standard protocol a scorecard plays (the defaults: all of it). A smaller one
    is for a controller too slow for all of it (MPC's solves), and its scorecard says so."""

    points: int = POINTS
    profiles: int = PROFILES
    lab_size: int = LAB.n
    resets: int = RESETS
    axes: tuple[str, ...] = tuple(RANGES)

    def __post_init__(self) -> None:
        unknown = sorted(set(self.axes) - set(RANGES))
        if unknown or len(set(self.axes)) != len(self.axes):
            raise ValueError(f"axes must be distinct ones of {list(RANGES)}, got {list(self.axes)}")
        for name, low, high in (
            ("points", 2, POINTS),
            ("profiles", 0, PROFILES),
            ("lab_size", 0, LAB.n),
            ("resets", 0, RESETS),
        ):
            value = getattr(self, name)
            if not (isinstance(value, int) and low <= value <= high):
                raise ValueError(f"{name} must be an integer from {low} to {high}, got {value!r}")

    @property
    def standard(self) -> bool:
        return self == Protocol()


def axis_values(axis: str, points: int = POINTS) -> tuple[float, ...]:
    """The axis's values: `points` evenly over its range (latency: whole steps, each once)."""
    low, high = RANGES[axis]
    values = np.linspace(low, high, points)
    if axis == "latency":
        return tuple(float(v) for v in np.unique(np.round(values)))
    return tuple(float(f"{v:.6g}") for v in values)  # 0.0175, not 0.017499999999999998, in keys and tables


def reset_starts(task: str, n: int = RESETS) -> list[float]:
    """The task's n random starts [rad]: the same every time (seeded by the task)."""
    rng = np.random.default_rng([RESET_SEED, list(TASKS).index(task)])
    return [float(v) for v in TASKS[task].theta0 + rng.uniform(-RESET_SPREAD, RESET_SPREAD, RESETS)[:n]]


def task_cases(controller: str, task: str, backend: str, protocol: Protocol, **common) -> dict[str, list]:
    """The task's cases by part of the protocol; "axes" holds (axis, value, case) triples."""
    common = {**common, "steps": SCORE_STEPS}
    return {
        "nominal": [Case(controller, task, backend, **common)],
        "axes": [
            (axis, value, sweep_case(controller, task, backend, axis, value, **common))
            for axis in protocol.axes
            for value in axis_values(axis, protocol.points)
        ],
        "pulses": [Case(controller, task, backend, pulses=PULSES, seed=i, **common) for i in range(protocol.profiles)],
        "lab": lab_cases(controller, task, backend, LAB, **common)[: protocol.lab_size],
        "resets": [
            Case(controller, task, backend, theta0=start, seed=i, **common)
            for i, start in enumerate(reset_starts(task, protocol.resets))
        ],
    }


def protocol_cases(
    controller: str, backend: str, tasks: tuple[str, ...], policy: str | Path | None, protocol: Protocol
) -> tuple[str, dict[str, str | bool | None], dict[str, dict[str, list]]]:
    """The controller's name as its cases hold it (anyone's by its absolute path), the policy it plays
    on each task, and each task's cases by part (task_cases)."""
    if backend not in ("analytic", "mujoco"):
        raise ValueError(f"unknown backend {backend!r}; valid: ['analytic', 'mujoco']")
    if not tasks or len(set(tasks)) != len(tasks):
        raise ValueError(f"give each task once, got {list(tasks)}")
    if policy not in (None, "robust") and len(tasks) > 1:
        raise ValueError("a policy file is one task's: give it with one --tasks T")
    name, policies, per_task = controller, {}, {}
    for task in tasks:
        common = designed_for(controller, task, policy)
        name = str(common.pop("controller"))
        policies[task] = common["policy"]
        per_task[task] = task_cases(name, task, backend, protocol, **common)
    return name, policies, per_task


def combined(parts: dict[str, float]) -> float:
    """The combined score: Σ WEIGHTS[part] × part, every part in [0, 1]."""
    if sorted(parts) != sorted(PARTS):
        raise ValueError(f"need the parts {list(PARTS)}, got {sorted(parts)}")
    for name, value in parts.items():
        if not (isinstance(value, int | float) and 0.0 <= value <= 1.0):
            raise ValueError(f"part {name!r} must lie in [0, 1], got {value!r}")
    return float(sum(WEIGHTS[name] * parts[name] for name in PARTS))


def score(
    controller: str,
    backend: str,
    out: Path,
    tasks: tuple[str, ...] = tuple(TASKS),
    policy: str | Path | None = None,
    protocol: Protocol = Protocol(),
    executor: str = "local",
    workers: int = 1,
    address: str | None = None,
    progress: bool = True,
) -> dict:
    """Play (or read back from `out`) the protocol's cases for the controller on each task, and return
    its scorecard (see the module doc)."""
    from mjcyl.study.cells import load_cell
    from mjcyl.study.executors import run_cells
    from mjcyl.study.robustness import run_case

    name, policies, per_task = protocol_cases(controller, backend, tasks, policy, protocol)
    played = [case for cases in per_task.values() for case in play_order(cases)]
    oracles = [case.oracle() for case in played]
    everything = list({c.key: c for c in [*played, *oracles]}.values())
    if progress:
        print(cost_line(everything, Path(out), workers, backend), file=sys.stderr)
    counts = run_cells(
        everything,
        Path(out),
        executor,
        workers,
        address,
        progress,
        work=run_case,
        desc=f"score {label(name)} {backend}",
    )
    if counts["failed"]:
        raise RuntimeError("cases failed (a rerun retries them):\n  " + "\n  ".join(counts["failed"]))
    results = {c.key: load_cell(Path(out) / "cells" / f"{c.key}.json", trajectories=False) for c in everything}
    card = {task: task_scorecard(per_task[task], results) for task in tasks}
    parts = {part: float(np.mean([card[task]["parts"][part] for task in tasks])) for part in PARTS}
    return {
        "controller": name,
        "label": label(name) + (" (robust)" if policy == "robust" else ""),
        "policy": policies,
        "backend": backend,
        "tasks": card,
        "parts": parts,
        "score": combined(parts),
        "weights": WEIGHTS,
        "protocol": {
            "standard": protocol.standard,
            "steps": SCORE_STEPS,
            "points": protocol.points,
            "profiles": protocol.profiles,
            "pulses": PULSES,
            "lab_size": protocol.lab_size,
            "resets": protocol.resets,
            "axes": list(protocol.axes),
            "reset_spread": RESET_SPREAD,
            "ranges": {axis: list(bounds) for axis, bounds in RANGES.items()},
            "sigma_omega_per_theta": SIGMA_OMEGA_PER_THETA,
            "success": f"|theta - theta_ref| <= 0.02 rad from some time <= {SUCCESS_BY} s to the end of "
            f"{SCORE_STEPS} steps",
        },
        "nominal_plant": {k: v for k, v in NOMINAL.to_dict().items() if k != "g"},
    }


def play_order(cases: dict[str, list]) -> list[Case]:
    """A task's cases (task_cases) in one list, part by part."""
    return [*cases["nominal"], *(c for *_, c in cases["axes"]), *cases["pulses"], *cases["lab"], *cases["resets"]]


def task_scorecard(cases: dict[str, list], results: dict[str, dict]) -> dict:
    """One task's part of the scorecard, from the stored results of its cases and their oracles."""

    def row(case: Case) -> dict:
        r, oracle = results[case.key], results[case.oracle().key]
        return {"success": r["success"], "ise_ratio": r["ise"] / oracle["ise"], "failed": r.get("failed")}

    rows = {case.key: row(case) for case in play_order(cases)}  # each case scored once
    nominal_case = cases["nominal"][0]
    nominal, ratio = results[nominal_case.key], rows[nominal_case.key]["ise_ratio"]
    metrics = nominal.get("metrics") or {}
    axes: dict[str, dict] = {}
    for axis, value, case in cases["axes"]:
        entry = axes.setdefault(axis, {"unit": UNITS[axis], "values": [], "success": [], "ise_ratio": []})
        entry["values"].append(value)
        entry["success"].append(rows[case.key]["success"])
        entry["ise_ratio"].append(rows[case.key]["ise_ratio"])
    for entry in axes.values():
        entry["share"] = float(np.mean(entry["success"]))
    if cases["pulses"]:
        pulses = [rows[case.key] for case in cases["pulses"]]
        axes["pulses"] = {
            "unit": "profiles",
            "values": list(range(len(pulses))),
            "success": [p["success"] for p in pulses],
            "ise_ratio": [p["ise_ratio"] for p in pulses],
            "share": float(np.mean([p["success"] for p in pulses])),
        }
    lab = [rows[case.key] for case in cases["lab"]]
    resets = [rows[case.key] for case in cases["resets"]]
    failures = sorted({r["failed"] for r in rows.values() if r["failed"]})
    parts = {
        "optimality": min(1.0, 1.0 / ratio),
        "smoothness": max(0.0, 1.0 - metrics.get("torque_step_std", 1.0)) if nominal["success"] else 0.0,
        "robustness": float(np.mean([entry["share"] for entry in axes.values()])) if axes else 1.0,
        "lab": _share(lab),
        "resets": _share(resets),
    }
    return {
        "nominal": {
            "success": nominal["success"],
            "ise_ratio": ratio,
            **metrics,
            "act_ms": nominal.get("act_ms"),
        },
        "axes": axes,
        "lab": {
            "n": len(lab),
            "share": _share(lab),
            "ise_ratio_median": _quantile(lab, 50),
            "ise_ratio_p90": _quantile(lab, 90),
        },
        "resets": {"n": len(resets), "share": _share(resets), "starts": [c.theta0 for c in cases["resets"]]},
        "parts": parts,
        "failures": failures[:5],  # the controller's own failures (mjcyl.control.guard), a few of them
    }


def _share(rows: list[dict]) -> float:
    """The share of successes; 1 where the protocol plays none (that part is not held against it)."""
    return float(np.mean([r["success"] for r in rows])) if rows else 1.0


def _quantile(rows: list[dict], q: float) -> float | None:
    return float(np.percentile([r["ise_ratio"] for r in rows], q)) if rows else None


# s of CPU an 8 s case takes in a worker, measured (mjcyl score, SU and DQN on h2v): a controller's
# episode, and an oracle (its DP solve, 401 x 201, when no other case solved it, and the episode)
SCORE_SECONDS = {
    ("play", "analytic"): 0.3,
    ("play", "mujoco"): 0.9,
    ("oracle", "analytic"): 3.0,
    ("oracle", "mujoco"): 3.6,
}


def cost_line(cases: list[Case], out: Path, workers: int, backend: str) -> str:
    """What the run will cost, said before it starts."""
    from mjcyl.study.executors import duration, pending, wall_estimate

    todo = pending(cases, out)
    if not todo:
        return f"score: all {len(cases)} cases are stored in {str(out)!r} already; reading them back"
    oracles = sum(case.controller == "oracle" for case in todo)
    estimate = wall_estimate(
        todo, workers, lambda c: SCORE_SECONDS["oracle" if c.controller == "oracle" else "play", c.backend]
    )
    return (
        f"score: {len(todo)} cases to run ({len(todo) - oracles} episodes, {oracles} oracles; "
        f"{len(cases) - len(todo)} stored), {duration(estimate)} on {workers} worker(s) for a controller as fast "
        f"as SU ({backend}); a slow one: --points 5 --profiles 10 --lab-size 10 --resets 5"
    )


def markdown(card: dict, figure: str | None = None) -> str:
    """The scorecard as a page: the score and its parts, then each task's nominal metrics and
    robustness shares."""
    tasks = list(card["tasks"])
    protocol = card["protocol"]
    lines = [
        f"# {card['label']} on {card['backend']}",
        "",
        f"**Score {card['score']:.3f}** = "
        + " + ".join(f"{WEIGHTS[p]:g} × {p} {card['parts'][p]:.3f}" for p in PARTS)
        + ("" if protocol["standard"] else " (a smaller protocol: " + _protocol_text(protocol) + ")"),
        "",
        "| part | " + " | ".join(tasks) + " | mean |",
        "|---|" + "---:|" * (len(tasks) + 1),
    ]
    for part in PARTS:
        lines.append(
            f"| {part} | "
            + " | ".join(f"{card['tasks'][t]['parts'][part]:.3f}" for t in tasks)
            + f" | {card['parts'][part]:.3f} |"
        )
    lines += [
        "",
        "Nominal episode (8 s):",
        "",
        "| metric | " + " | ".join(tasks) + " |",
        "|---|" + "---:|" * len(tasks),
    ]
    for metric, fmt in NOMINAL_ROWS:
        lines.append(
            f"| {metric} | " + " | ".join(_cell(card["tasks"][t]["nominal"].get(metric), fmt) for t in tasks) + " |"
        )
    axes = list(card["tasks"][tasks[0]]["axes"])
    lines += [
        "",
        "Success share per axis:",
        "",
        "| axis | range | " + " | ".join(tasks) + " |",
        "|---|---|" + "---:|" * len(tasks),
    ]
    for axis in axes:
        first = card["tasks"][tasks[0]]["axes"][axis]
        span = (
            f"{len(first['values'])} profiles"
            if axis == "pulses"
            else f"{first['values'][0]:g}–{first['values'][-1]:g} {first['unit']}"
        )
        lines.append(
            f"| {axis} | {span} | " + " | ".join(f"{card['tasks'][t]['axes'][axis]['share']:.2f}" for t in tasks) + " |"
        )
    for what in ("lab", "resets"):
        lines.append(
            f"| {what} | {card['tasks'][tasks[0]][what]['n']} cases | "
            + " | ".join(f"{card['tasks'][t][what]['share']:.2f}" for t in tasks)
            + " |"
        )
    lines += [
        "",
        "Lab set ISE over the oracle, median / p90: "
        + ", ".join(
            f"{t} {_cell(card['tasks'][t]['lab']['ise_ratio_median'], '.2f')} / "
            f"{_cell(card['tasks'][t]['lab']['ise_ratio_p90'], '.2f')}"
            for t in tasks
        ),
    ]
    failures = sorted({f for t in tasks for f in card["tasks"][t]["failures"]})
    if failures:
        lines += ["", "The controller failed cases (a few of the reasons):", "", *(f"- {f}" for f in failures[:5])]
    if figure:
        lines += ["", f"![ISE over the oracle along each axis]({figure})"]
    return "\n".join(lines) + "\n"


NOMINAL_ROWS = (
    ("success", ""),
    ("ise_ratio", ".3f"),
    ("itse", ".3g"),
    ("settling_time", ".2f"),
    ("error_band", ".2g"),
    ("overshoot", ".3f"),
    ("effort", ".3g"),
    ("torque_variation", ".1f"),
    ("torque_step_std", ".3f"),
    ("caps_smoothness", ".2e"),
    ("peak_torque", ".2f"),
    ("act_ms", ".3f"),
)


def _cell(value, fmt: str) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    return format(value, fmt)


def _protocol_text(protocol: dict) -> str:
    axes = "" if len(protocol["axes"]) == len(RANGES) else f" on {', '.join(protocol['axes'])}"
    return (
        f"{protocol['points']} points an axis{axes}, {protocol['profiles']} pulse profiles, "
        f"{protocol['lab_size']} lab cylinders, {protocol['resets']} random starts"
    )


def figure(card: dict, path: Path) -> Path | None:
    """One panel per axis: the ISE over the oracle's along it, a line per task, failures crossed (None:
    the protocol played no axis)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mjcyl.files import replacing

    tasks = list(card["tasks"])
    axes = list(card["tasks"][tasks[0]]["axes"])
    if not axes:
        return None
    columns = 4
    rows = math.ceil(len(axes) / columns)
    fig, grid = plt.subplots(rows, columns, figsize=(3.2 * columns, 2.4 * rows), constrained_layout=True, squeeze=False)
    for panel, axis in zip(grid.flat, axes, strict=False):
        for task in tasks:
            entry = card["tasks"][task]["axes"][axis]
            x, y = np.array(entry["values"]), np.array(entry["ise_ratio"])
            ok = np.array(entry["success"], dtype=bool)
            style = {"ls": "none"} if axis == "pulses" else {"lw": 1}  # profiles have no order
            (line,) = panel.plot(x, y, marker=".", ms=4, label=task, **style)
            panel.plot(x[~ok], y[~ok], ls="none", marker="x", color=line.get_color(), ms=7)
        unit = card["tasks"][tasks[0]]["axes"][axis]["unit"]
        panel.set_title(f"{axis} [{unit}]" if unit else axis, fontsize=9)
        panel.ticklabel_format(axis="x", style="sci", scilimits=(-2, 3))
        panel.tick_params(labelsize=7)
        low, high = panel.get_ylim()
        panel.set_ylim(min(1.0, low), high + 0.08 * (high - min(1.0, low)))  # the oracle's 1 in view, and the top
    for panel in list(grid.flat)[len(axes) :]:
        panel.axis("off")
    grid.flat[0].set_ylabel("ISE / oracle")
    grid.flat[0].legend(fontsize=7)
    fig.suptitle(f"{card['label']} on {card['backend']}: ISE over the oracle's (x: not a success)", fontsize=10)
    with replacing(Path(path)) as temp:
        fig.savefig(temp, dpi=110)
    plt.close(fig)
    return Path(path)
