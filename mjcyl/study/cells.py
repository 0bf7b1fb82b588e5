"""Running one cell: train (DQN), evaluate on both backends, and hand back everything the report needs.

run_cell() runs anywhere (a local process, a Ray worker on another machine): it works in a
scratch folder of its own and returns a plain dict — metrics, trajectories, the training curve and
the policy's bytes — which the driver stores (store_cell), atomically, in the study's folder.
"""

from __future__ import annotations

import csv
import json
import os
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from mjcyl.files import json_default, write_atomic
from mjcyl.study.grid import BACKENDS, Cell

TRAJECTORY_FIELDS = ("t", "theta", "omega", "tau", "x", "z")
RUNS_LOG = "runs.json"  # one entry per invocation that ran cells: when, how long, on how many workers


def run_cell(cell: Cell) -> dict:
    """Do the cell's work and return its result (see module doc)."""
    import torch

    from mjcyl import rewards
    from mjcyl.evaluate import evaluate
    from mjcyl.training import FAST, train

    torch.set_num_threads(1)  # one core per cell: the pool runs them side by side
    start = time.perf_counter()
    result: dict = {"key": cell.key, "cell": cell.to_dict(), "evaluations": {}, "trajectories": {}}
    with tempfile.TemporaryDirectory(prefix=f"mjcyl-{cell.key}-") as scratch:
        policy = None
        if cell.method == "dqn":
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
    return cell_path(out, cell).is_file()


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
        write_atomic(path.with_suffix(".npz"), lambda f: np.savez_compressed(f, **arrays))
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


def load_cell(path: Path, trajectories: bool = True) -> dict:
    """A stored cell: its JSON, with `trajectories` read back from the .npz beside it (if asked)."""
    record = json.loads(Path(path).read_text())
    if not trajectories:
        return record
    with np.load(Path(path).with_suffix(".npz"), allow_pickle=False) as data:  # a study may come from elsewhere
        record["trajectories"] = {
            backend: {name: data[f"{backend}_{name}"] for name in TRAJECTORY_FIELDS}
            for backend in BACKENDS
            if f"{backend}_t" in data
        }
    return record


def log_run(out: Path, started: float, wall_s: float, executor: str, workers: int, counts: dict) -> None:
    """Append an invocation of run_cells to DIR/runs.json (the report sums their wall times: a study run in parts)."""
    runs = load_runs(out)
    runs.append(
        {
            "started": datetime.fromtimestamp(started, timezone.utc).isoformat(timespec="seconds"),
            "wall_s": round(wall_s, 1),
            "executor": executor,
            "workers": workers,
            "cells_run": counts["run"],
            "skipped": counts["skipped"],
            "failed": len(counts["failed"]),
            "cpus": os.cpu_count(),
        }
    )
    write_atomic(Path(out) / RUNS_LOG, lambda f: f.write(json.dumps(runs, indent=1).encode()))


def load_runs(out: Path) -> list[dict]:
    """The invocations log_run() recorded in DIR (none for a study from before it)."""
    path = Path(out) / RUNS_LOG
    return json.loads(path.read_text()) if path.is_file() else []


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
