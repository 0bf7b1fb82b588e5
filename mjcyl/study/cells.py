"""Running one cell: train (DQN), evaluate on both backends, and hand back everything the report needs.

run_cell() runs anywhere (a local process, a Ray worker on another machine): it works in a
scratch folder of its own and returns a plain dict — metrics, trajectories, the training curve and
the policy's bytes — which the driver stores (store_cell), atomically, in the study's folder.

A study's folder may have been copied, edited or damaged: a stored cell counts only if it is whole
and the cell it is stored for (_read_cell says what that takes), else it is run again (is_done) or
refused by name (load_cell); a runs.json that is not a log is warned about and set aside, never lost.
"""

from __future__ import annotations

import csv
import json
import os
import tempfile
import time
import warnings
from collections.abc import Callable
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from mjcyl.files import json_default, locked, no_constant, read_npz, write_atomic
from mjcyl.metrics import METRIC_NAMES
from mjcyl.study.cases import Case  # the robustness study stores its cases here too
from mjcyl.study.grid import BACKENDS, Cell

TRAJECTORY_FIELDS = ("t", "theta", "omega", "tau", "x", "z")
RUNS_LOG = "runs.json"  # one entry per invocation that ran cells: when, how long, on how many workers
RUN_STATUSES = ("running", "finished", "interrupted")
REDO = "delete it, or run the same `mjcyl reproduce` (or `mjcyl robustness`) again, which recomputes it"

# What the report and the robustness summary read from a stored record, by type (bool is no number).
NUMBER, MAYBE_NUMBER = (int, float), (int, float, type(None))
EVALUATION_FIELDS = {
    **dict.fromkeys(("ise", "itse", "error_band", "mean_reward", "theta_ref", "theta0", "tau_max"), NUMBER),
    "settling_time": MAYBE_NUMBER,
    "diverged": (bool,),
    "steps": (int,),
}
TRAINING_FIELDS = {"config": (str,), "best": (dict, type(None)), "criterion": (dict, type(None)), "curve": (dict,)}
# mjcyl.study.robustness's cases
CASE_FIELDS = {"success": (bool,), "ise": NUMBER, "settling_time": MAYBE_NUMBER, "error_band": NUMBER}
# a case's whole metrics (mjcyl.metrics), in the cases stored since the scorecard came
METRIC_FIELDS: dict[str, tuple[type, ...]] = {
    name: MAYBE_NUMBER if name == "settling_time" else NUMBER for name in METRIC_NAMES
}
RUN_FIELDS = {
    "started": (str,),
    "wall_s": NUMBER,
    "executor": (str,),
    "workers": (int,),
    **dict.fromkeys(("cells_run", "skipped", "failed"), (int,)),
    "cpus": (int, type(None)),  # os.cpu_count() may not know
}


def run_cell(cell: Cell) -> dict:
    """Do the cell's work and return its result (see module doc)."""
    from mjcyl import rewards
    from mjcyl.evaluate import evaluate

    start = time.perf_counter()
    result: dict = {"key": cell.key, "cell": cell.to_dict(), "evaluations": {}, "trajectories": {}}
    with tempfile.TemporaryDirectory(prefix=f"mjcyl-{cell.key}-") as scratch:
        policy = None
        if cell.method == "dqn":
            import torch

            from mjcyl.training import FAST, train

            torch.set_num_threads(1)  # one core per cell: the pool runs them side by side
            assert cell.train_backend is not None and cell.seed is not None  # Cell: a dqn cell has both
            run = Path(scratch) / "run"
            summary = train(
                cell.task,
                backend=cell.train_backend,
                config=FAST,
                seed=cell.seed,
                timesteps=cell.timesteps,
                out=run,
                progress=False,
                **cell.cylinder,
            )
            policy = run / "best.zip" if (run / "best.zip").is_file() else run / "final.zip"  # no evaluation yet
            result["training"] = {
                "config": FAST.name,
                "timesteps": summary["timesteps"],
                "wall_s": summary["wall_s"],
                "steps_per_s": summary["steps_per_s"],
                "best": summary["best"],
                "criterion": summary["criterion"],
                "curve": _read_columns(run / "log.csv", ("episode", "timesteps", "mean_reward")),
                "evaluations": _read_columns(run / "eval.csv", ("timesteps", "ise", "settling_time")),
            }
            result["policy_zip"] = policy.read_bytes()
        for backend in BACKENDS:
            metrics, traj = evaluate(
                cell.method, policy=policy, task=cell.task, backend=backend, progress=False, **cell.cylinder
            )
            reward, _ = rewards.normalized(traj.theta[1:], traj.omega[1:], traj.tau, traj.theta_ref, traj.theta0)
            metrics["mean_reward"] = float(np.mean(reward))  # eq. 2 per step over the episode, as Table 2
            result["evaluations"][backend] = metrics
            result["trajectories"][backend] = {name: getattr(traj, name) for name in TRAJECTORY_FIELDS}
    result["wall_s"] = round(time.perf_counter() - start, 2)
    return result


def cell_path(out: Path, cell: Cell) -> Path:
    return Path(out) / "cells" / f"{cell.key}.json"


def is_done(out: Path, cell: Cell) -> bool:
    """Whether `cell` is stored in `out`, whole and as itself; a stored file that is not (see
    _read_cell) is warned about by name and counts as not done, so the cell is run again."""
    path = cell_path(out, cell)
    if not path.is_file():
        return False
    try:
        _read_cell(path, cell, trajectories=True)
    except ValueError as error:
        warnings.warn(f"stored cell {str(path)!r} cannot be used ({error}): it is run again", stacklevel=2)
        return False
    return True


def store_cell(out: Path, result: dict) -> Path:
    """Write a cell's result: trajectories (.npz) and policy (.zip) first, the JSON last, each
    renamed into place, so a JSON on disk means the whole cell is there."""
    path = Path(out) / "cells" / f"{result['key']}.json"
    arrays = {
        f"{backend}_{name}": np.asarray(values)
        for backend, traj in result["trajectories"].items()
        for name, values in traj.items()
    }
    if arrays:
        # ignore: mypy matches **dict[str, ndarray] to numpy's allow_pickle: bool (keys are never that name)
        write_atomic(path.with_suffix(".npz"), lambda f: np.savez_compressed(f, **arrays))  # type: ignore[arg-type]
    if "policy_zip" in result:
        write_atomic(path.with_suffix(".zip"), lambda f: f.write(result["policy_zip"]))
    record = {k: v for k, v in result.items() if k not in ("trajectories", "policy_zip")}
    return write_atomic(path, lambda f: f.write(json.dumps(record, indent=1, default=json_default).encode()))


def trajectory(record: dict, backend: str):
    """A stored cell's episode on `backend` as a mjcyl.trajectory.Trajectory (for the plots)."""
    from mjcyl.trajectory import Trajectory

    arrays, metrics = record["trajectories"][backend], record["evaluations"][backend]
    return Trajectory(
        **arrays,
        theta_ref=metrics["theta_ref"],
        theta0=metrics["theta0"],
        tau_max=metrics["tau_max"],
        diverged=metrics["diverged"],
    )


def load_cell(path: Path, trajectories: bool = True, cell: Cell | None = None) -> dict:
    """A stored cell: its JSON, with `trajectories` read back from the .npz beside it (if asked).
    ValueError, naming the file and what to do, for one that is not whole or not the cell its name
    (or `cell`, if given) says (see _read_cell)."""
    try:
        return _read_cell(Path(path), cell, trajectories)
    except ValueError as error:
        raise ValueError(f"stored cell {str(path)!r} cannot be used ({error}): {REDO}") from None


def _read_cell(path: Path, cell: Cell | None, trajectories: bool) -> dict:
    """The record at `path` if it is whole: JSON with no NaN or infinity, the cell its file name is
    the key of (and `cell`, if given), the fields the report reads with their types, and (if asked)
    trajectories of the right members and lengths, all finite. ValueError saying what is wrong."""
    record = _json(path.read_text())
    if not isinstance(record, dict):
        raise ValueError("not a JSON object")
    stored = _recorded_cell(record, path.stem, cell)
    if isinstance(stored, Cell):
        _check_study_record(record, stored)
    else:
        _check_fields(record, CASE_FIELDS, "record")
        if "metrics" in record:
            _check_fields(record["metrics"], METRIC_FIELDS, "metrics")
    if trajectories:
        evaluations = record["evaluations"] if isinstance(stored, Cell) else {}  # a Case has none
        record["trajectories"] = _read_trajectories(path.with_suffix(".npz"), evaluations)
    return record


def _recorded_cell(record: dict, key: str, expected: Cell | None):
    """The cell the record holds, rebuilt from record['cell'] (a study Cell, or a robustness Case),
    if it is the cell of `key` (and `expected`)."""
    fields = record.get("cell")
    if record.get("key") != key or not isinstance(fields, dict):
        raise ValueError(f"it is not the record of the cell {key}: its key is {record.get('key')!r}")
    kind = type(expected) if expected is not None else Cell if "method" in fields else Case
    try:
        stored = kind(**{name: _tuples(value) for name, value in fields.items()})
        stored_key = stored.key
    except (TypeError, ValueError, KeyError) as error:
        raise ValueError(f"its cell is no {kind.__name__}: {error}") from None
    if stored_key != key or (expected is not None and stored != expected):
        raise ValueError(f"it records another cell, {stored_key}")
    return stored


def _check_study_record(record: dict, cell: Cell) -> None:
    evaluations = record.get("evaluations")
    if not isinstance(evaluations, dict) or sorted(evaluations) != sorted(BACKENDS):
        raise ValueError(f"its evaluations are not one on each backend {list(BACKENDS)}")
    for backend, metrics in evaluations.items():
        _check_fields(metrics, EVALUATION_FIELDS, f"{backend} evaluation")
        if metrics["steps"] < 1:
            raise ValueError(f"its {backend} evaluation has {metrics['steps']} steps")
    _check_fields(record, {"wall_s": NUMBER}, "record")
    if cell.method == "dqn":
        training = record.get("training")
        _check_fields(training, TRAINING_FIELDS, "training")
        assert isinstance(training, dict)  # _check_fields raised otherwise
        _check_fields(training["curve"], dict.fromkeys(("timesteps", "mean_reward"), (list,)), "training curve")
        if training["best"] is not None:
            _check_fields(training["best"], {"timesteps": NUMBER}, "best evaluation")


def _read_trajectories(path: Path, evaluations: dict) -> dict:
    """The trajectories of each evaluated backend from the .npz `path`: exactly its members, each the
    episode's length (steps + 1 samples, tau one fewer), finite; none for a record with no evaluations."""
    if not evaluations:
        return {}
    if not path.is_file():
        raise ValueError(f"its trajectories {path.name} are missing")
    members: dict[str, tuple[tuple[int, ...], str, int]] = {
        f"{backend}_{name}": ((metrics["steps"] + (name != "tau"),), "f", 8)
        for backend, metrics in evaluations.items()
        for name in TRAJECTORY_FIELDS
    }
    try:
        arrays = read_npz(path, members)
    except ValueError as error:
        raise ValueError(f"its {path.name}: {error}") from None
    for name, values in arrays.items():
        if not np.all(np.isfinite(values)):
            raise ValueError(f"its {path.name}: {name} holds NaN or infinite values")
    return {
        backend: {name: arrays[f"{backend}_{name}"] for name in TRAJECTORY_FIELDS}
        for backend in BACKENDS
        if backend in evaluations
    }


def run_entry(run: str, started: float, executor: str, workers: int, skipped: int) -> dict:
    """The runs.json entry of an invocation `run` (its id) as it starts: "running", nothing stored yet."""
    return {
        "started": datetime.fromtimestamp(started, timezone.utc).isoformat(timespec="seconds"),
        "wall_s": 0.0,
        "executor": executor,
        "workers": workers,
        "cells_run": 0,
        "skipped": skipped,
        "failed": 0,
        "cpus": os.cpu_count(),
        "status": "running",
        "id": run,
    }


def record_run(out: Path, entry: dict) -> None:
    """Write `entry` into DIR/runs.json, over the entry of its id, else appended (the report sums their
    wall times: a study run in parts). An invocation is recorded as it starts and each time a cell is
    stored, so a killed one leaves its entry ("running" until the next run finds it dead). A file
    there that is not such a log is renamed aside (runs.json.bad), never lost."""
    path = Path(out) / RUNS_LOG
    with locked(path):  # drivers in one folder take turns, or one's entry may be lost
        try:
            runs = _read_runs(path)
        except ValueError as error:
            aside = _aside(path)
            os.replace(path, aside)
            warnings.warn(f"{str(path)!r} is not a log of runs ({error}): kept as {str(aside)!r}", stacklevel=2)
            runs = []
        ids = [run.get("id") for run in runs]
        if entry["id"] in ids:
            runs[ids.index(entry["id"])] = dict(entry)
        else:
            runs.append(dict(entry))
        write_atomic(path, lambda f: f.write(json.dumps(runs, indent=1).encode()))


def mark_interrupted(out: Path, alive: Callable[[object], bool]) -> None:
    """Call the "running" entries of DIR/runs.json whose invocation is not `alive(id)` interrupted:
    their driver died without a word (SIGKILL, a power cut). Wall time and cells are as of its last
    stored cell."""
    path = Path(out) / RUNS_LOG
    with locked(path):  # as record_run
        try:
            runs = _read_runs(path)
        except ValueError:
            return  # record_run keeps it aside, with a warning
        dead = [run for run in runs if run.get("status") == "running" and not alive(run.get("id"))]
        for run in dead:
            run["status"] = "interrupted"
        if dead:
            write_atomic(path, lambda f: f.write(json.dumps(runs, indent=1).encode()))


def load_runs(out: Path) -> list[dict]:
    """The invocations recorded in DIR (none for a study from before them). A runs.json that is not
    such a log is warned about by name and read as none; the next run keeps it aside (record_run)."""
    path = Path(out) / RUNS_LOG
    try:
        return _read_runs(path)
    except ValueError as error:
        warnings.warn(f"{str(path)!r} is not a log of runs ({error}): read as none", stacklevel=2)
        return []


def _read_runs(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    runs = _json(path.read_text())
    if not isinstance(runs, list):
        raise ValueError("not a JSON list")
    for index, run in enumerate(runs):
        _check_fields(run, RUN_FIELDS, f"entry {index}")
        if run.get("status", "finished") not in RUN_STATUSES:
            raise ValueError(f"its entry {index} has the status {run['status']!r}")
    return runs


def _aside(path: Path) -> Path:
    """PATH.bad, or PATH.bad.1, .bad.2, ... : the first name not taken."""
    candidates = (path.with_name(f"{path.name}.bad" + (f".{n}" if n else "")) for n in range(1 << 16))
    return next(p for p in candidates if not p.exists())


def _json(text: str):
    """JSON with no NaN or infinity in it (Python's json reads both, and 1e999 as inf)."""
    return json.loads(text, parse_constant=no_constant, parse_float=_finite)


def _finite(text: str) -> float:
    value = float(text)
    if not np.isfinite(value):
        raise ValueError(f"it holds {text}, an infinite number")
    return value


def _check_fields(values: object, fields: dict[str, tuple[type, ...]], what: str) -> None:
    """`values` is a JSON object with each of `fields` of one of its types (a bool is no number)."""
    if not isinstance(values, dict):
        raise ValueError(f"its {what} is not a JSON object")
    for name, types in fields.items():
        if name not in values:
            raise ValueError(f"its {what} has no {name!r}")
        value = values[name]
        if not isinstance(value, types) or (isinstance(value, bool) and bool not in types):
            kinds = " or ".join(t.__name__ for t in types)
            raise ValueError(f"its {what}'s {name!r} is {value!r}, not {kinds}")


def _tuples(value):
    """JSON lists back as the tuples a cell's fields hold (a robustness Case's plant)."""
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


def _read_columns(path: Path, names: tuple[str, ...]) -> dict[str, list]:
    if not path.is_file():
        return {name: [] for name in names}
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    return {name: [_number(row[name]) for row in rows] for name in names}


def _number(text: str):
    if text in ("", "None", "nan"):
        return None
    value = float(text)
    return int(value) if value.is_integer() and "." not in text else value
