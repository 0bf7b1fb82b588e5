"""report.md from the stored cells: the paper's Tables 2-4 beside ours, a transfer matrix, where we
beat the paper, and the figures. Every number but the paper's comes from a stored cell."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from mjcyl import paper, plots
from mjcyl.files import write_atomic
from mjcyl.study.cells import load_cell, load_runs, trajectory
from mjcyl.study.grid import ALL_TASKS, BACKENDS, SWEEP_TASKS

PAPER_EPISODE_STEPS = 2048  # the paper counts training in episodes of 2048 steps


class Results:
    """The stored cells, found by (method, task, (m g, a mm), train backend): a list over seeds."""

    def __init__(self, out: Path) -> None:
        self.out = Path(out)
        self.cells: dict[tuple, list[dict]] = defaultdict(list)
        for path in sorted((self.out / "cells").glob("*.json")):
            record = load_cell(path)
            c = record["cell"]
            params = (round(1e3 * c["mass"], 3), round(1e3 * c["a"], 3))
            self.cells[(c["method"], c["task"], params, c["train_backend"])].append(record)
        if not self.cells:
            raise FileNotFoundError(f"no stored cells in {str(self.out / 'cells')!r}: run the study first")

    def get(self, method: str, task: str, params, train_backend: str | None = None) -> list[dict]:
        return self.cells.get((method, task, tuple(float(p) for p in params), train_backend), [])

    def params(self, task: str) -> list[tuple[float, float]]:
        return sorted({p for (_, t, p, _) in self.cells if t == task})

    def metric(self, method: str, task: str, params, backend: str, name: str, train_backend=None) -> list:
        """The metric over seeds, evaluated on `backend`. A DQN: trained on train_backend; by default
        on `backend` itself, else (where none was trained there) on the other one."""
        if method == "dqn" and train_backend is None:
            train_backend = self.dqn_trained_on(task, params, backend)
        return [r["evaluations"][backend][name] for r in self.get(method, task, params, train_backend)]

    def dqn_trained_on(self, task: str, params, backend: str) -> str:
        """The backend whose DQNs the tables show for `backend`: itself if any were trained there."""
        if self.get("dqn", task, params, backend):
            return backend
        return next((b for b in BACKENDS if self.get("dqn", task, params, b)), backend)

    def dqn_mark(self, task: str, params, backend: str) -> str:
        return "" if self.dqn_trained_on(task, params, backend) == backend else " †"


def write_report(out: Path) -> Path:
    """Write DIR/report.md and DIR/figures/ from the cells stored in DIR."""
    results = Results(out)
    figures = _figures(results)
    sections = [
        "# mjcyl reproduction of Marczewski et al., *RL for Elliptical Cylinder Motion Control Tasks*",
        _preamble(results),
        _table2(results),
        *[_table3(results, backend) for backend in BACKENDS],
        *[_table4(results, backend) for backend in BACKENDS],
        _transfer(results),
        _verdict(results),
        _figure_section(figures, results.out),
    ]
    text = "\n\n".join(s for s in sections if s) + "\n"
    return write_atomic(results.out / "report.md", lambda f: f.write(text.encode()))


# -- formatting ---------------------------------------------------------------------------------
def _stats(values: list) -> tuple[float, float, int] | None:
    """(mean, std, n) of the values that are not None; None if there are none."""
    xs = [float(v) for v in values if v is not None]
    if not xs:
        return None
    return float(np.mean(xs)), float(np.std(xs, ddof=1)) if len(xs) > 1 else 0.0, len(xs)


def _fmt(values: list, digits: int = 3, total: int | None = None) -> str:
    """mean ± std over seeds; '–' for none; '(k/n)' when only k of n runs have a value (e.g. settled)."""
    s = _stats(values)
    if s is None:
        return "never" if values else "–"
    mean, std, n = s
    text = f"{mean:.{digits}f}" + (f" ± {std:.{digits}f}" if n > 1 else "")
    total = len(values) if total is None else total
    return text + (f" ({n}/{total})" if n < total else "")


def _ratio(values: list, reference: list) -> str:
    s, r = _stats(values), _stats(reference)
    if s is None or r is None or r[0] == 0:
        return ""
    return f" ({s[0] / r[0]:.2f}×)"


def _paper(value) -> str:
    return "–" if value is None else f"{value:g}"


def _label(params) -> str:
    return f"m {params[0]:g} g, a {params[1]:g} mm"


def _table(head: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


# -- sections -----------------------------------------------------------------------------------
def _preamble(results: Results) -> str:
    records = [r for rs in results.cells.values() for r in rs]
    seeds = sorted({r["cell"]["seed"] for r in records if r["cell"]["seed"] is not None})
    dqn = [r for r in records if r["cell"]["method"] == "dqn"]
    config = dqn[0]["training"]["config"] if dqn else "–"
    wall = sum(r["wall_s"] for r in records)
    runs = load_runs(results.out)
    took = ""
    if runs:
        workers = "/".join(str(w) for w in sorted({r["workers"] for r in runs}))
        cpus = "/".join(str(c) for c in sorted({r["cpus"] for r in runs}))
        parts = f"over {len(runs)} invocations" if len(runs) > 1 else "in one invocation"
        took = (
            f", {sum(r['wall_s'] for r in runs) / 60:.1f} min of wall time {parts} of `mjcyl reproduce` "
            f"({workers} workers, {cpus} CPUs)"
        )
    return (
        f"{len(records)} cells ({len(dqn)} DQN trainings, config `{config}`, seeds {seeds or '–'}), "
        f"{wall / 3600:.2f} h of cell time{took}. b = 26 mm throughout. Ours: mean ± std over seeds (SU and DP are "
        "deterministic: one run); (k×) is the ratio to the DP optimum's ISE on the same backend and cylinder; "
        "a DQN is evaluated on the backend it was trained on; † marks one trained on the other backend, where "
        "none was trained on this one (the transfer matrix has both). "
        "Settling time: from when |θ − θ_ref| stays within 0.02 rad; error band: max |θ − θ_ref| over the last "
        "5 s. The paper's values are its single runs; '–' where it gives none."
    )


def _table2(results: Results) -> str:
    """Table 2: the episode of the best policy and its average reward (eq. 2 per step)."""
    rows = []
    for task in SWEEP_TASKS:
        for params in results.params(task):
            key = (task, int(params[0]), int(params[1]))
            epoch, reward = paper.TABLE2.get(key, (None, None))
            for backend in BACKENDS:
                runs = results.get("dqn", task, params, backend)
                if not runs:
                    continue
                best = [r["training"]["best"] for r in runs]
                episode = [b["timesteps"] / PAPER_EPISODE_STEPS if b else None for b in best]
                mean_reward = [r["evaluations"][backend]["mean_reward"] for r in runs]
                to_criterion = [(r["training"]["criterion"] or {}).get("wall_s") for r in runs]
                rows.append(
                    [
                        task,
                        _label(params),
                        backend,
                        _paper(epoch),
                        _fmt(episode, 0),
                        _paper(reward),
                        _fmt(mean_reward, 4),
                        _fmt(to_criterion, 0),
                    ]
                )
    if not rows:
        return ""
    head = [
        "task",
        "cylinder",
        "trained on",
        "paper: episode",
        "ours: episode",
        "paper: avg reward",
        "ours: avg reward",
        "ours: wall s to beat the paper",
    ]
    return (
        "## Table 2 — training: the episode of the best policy, and its average reward\n\n"
        "The paper keeps the model after its training episode of highest average reward (eq. 2 per step). "
        "Ours (`fast`) keeps the best greedy evaluation by the task's metrics; its 'episode' is the env steps "
        "at which it was found over 2048, the paper's episode length, and its average reward is eq. 2 per step "
        "over its greedy 2048-step episode — the paper's has ε-noise in it.\n\n" + _table(head, rows)
    )


def _table3(results: Results, backend: str) -> str:
    """Table 3: ISE and ITSE on h2v and h2h over the sweep."""
    rows = []
    for task in SWEEP_TASKS:
        for params in results.params(task):
            key = (task, int(params[0]), int(params[1]))
            reported = paper.TABLE3.get(key, {})
            dp_ise = results.metric("dp", task, params, backend, "ise")
            row = [task, _label(params)]
            for name, index in (("ise", 0), ("itse", 1)):
                for method, ours in (("RL", "dqn"), ("SU", "su")):
                    values = results.metric(ours, task, params, backend, name)
                    mark = results.dqn_mark(task, params, backend) if ours == "dqn" and values else ""
                    row += [
                        _paper(reported.get(method, (None, None))[index]),
                        _fmt(values) + (_ratio(values, dp_ise) if name == "ise" else "") + mark,
                    ]
                row.append(_fmt(results.metric("dp", task, params, backend, name)))
            rows.append(row)
    if not rows:
        return ""
    head = [
        "task",
        "cylinder",
        "ISE paper RL",
        "ISE our DQN",
        "ISE paper SU",
        "ISE our SU",
        "ISE DP",
        "ITSE paper RL",
        "ITSE our DQN",
        "ITSE paper SU",
        "ITSE our SU",
        "ITSE DP",
    ]
    return f"## Table 3 — ISE [rad² s] and ITSE [rad² s²], {backend} backend\n\n" + _table(head, rows)


def _table4(results: Results, backend: str) -> str:
    """Table 4: settling time and error band of every task on the default cylinder."""
    rows, params = [], (20.0, 34.0)
    for task in ALL_TASKS:
        if not (results.get("su", task, params) or results.get("dp", task, params)):
            continue
        su_paper, rl_paper = paper.TABLE4[task]["SU"], paper.TABLE4[task]["RL"]
        row = [task]
        for name, index, digits in (("settling_time", 0, 2), ("error_band", 1, 4)):
            for reported, method in ((su_paper, "su"), (rl_paper, "dqn")):
                values = results.metric(method, task, params, backend, name)
                mark = results.dqn_mark(task, params, backend) if method == "dqn" and values else ""
                row += [_paper(reported[index]), _fmt(values, digits) + mark]
            row.append(_fmt(results.metric("dp", task, params, backend, name), digits))
        rows.append(row)
    if not rows:
        return ""
    head = [
        "task",
        "settling paper SU",
        "settling our SU",
        "settling paper RL",
        "settling our DQN",
        "settling DP",
        "band paper SU",
        "band our SU",
        "band paper RL",
        "band our DQN",
        "band DP",
    ]
    return f"## Table 4 — settling time [s] and error band [rad], m 20 g, a 34 mm, {backend} backend\n\n" + _table(
        head, rows
    )


def _transfer(results: Results) -> str:
    """Policies trained on one backend, evaluated on both."""
    rows = []
    for task in ALL_TASKS:
        for params in results.params(task):
            for trained in BACKENDS:
                runs = results.get("dqn", task, params, trained)
                if not runs:
                    continue
                row = [task, _label(params), trained]
                for evaluated in BACKENDS:
                    row += [
                        _fmt(results.metric("dqn", task, params, evaluated, "ise", trained)),
                        _fmt(results.metric("dqn", task, params, evaluated, "settling_time", trained), 2),
                    ]
                rows.append(row)
    if not rows:
        return ""
    head = [
        "task",
        "cylinder",
        "trained on",
        "ISE on analytic",
        "settling on analytic",
        "ISE on mujoco",
        "settling on mujoco",
    ]
    return (
        "## Transfer — DQN policies trained on one backend, evaluated on both\n\n"
        "The analytic backend is exact rolling without slip; MuJoCo is a soft contact with a friction cone "
        "(docs/validation.md: they agree to < 1 mrad per second of open-loop motion). A policy that keeps its "
        "ISE and settling across the diagonal does not depend on what the contact model adds.\n\n" + _table(head, rows)
    )


def _verdict(results: Results) -> str:
    """Where our controllers beat the paper's, and where not, cell by cell (ISE lower, settling sooner)."""
    wins: list[str] = []
    losses: list[str] = []
    for backend in BACKENDS:
        for task in ALL_TASKS:
            for params in results.params(task):
                for ours, theirs in (("dqn", "RL"), ("su", "SU")):
                    reported = paper.reported(theirs, task, params[0] / 1e3, params[1] / 1e3)
                    if reported is None:
                        continue
                    where = backend
                    if ours == "dqn" and results.dqn_mark(task, params, backend):
                        where += f", trained on {results.dqn_trained_on(task, params, backend)}"
                    for name, value in (("ise", reported.ise), ("settling_time", reported.settling_time)):
                        s = _stats(results.metric(ours, task, params, backend, name))
                        if value is None or s is None:
                            continue
                        line = (
                            f"{ours.upper()} {task} {_label(params)} ({where}): {name} {s[0]:.3g} vs the "
                            f"paper's {theirs} {value:g}"
                        )
                        floor = _stats(results.metric("dp", task, params, backend, name))
                        if s[0] > value and floor is not None and value < floor[0]:
                            below = 100 * (1 - value / floor[0])
                            line += f", which is {below:.2g} % below this model's DP optimum ({floor[0]:.4g})"
                        (wins if s[0] <= value else losses).append(line)
                    never = results.metric(ours, task, params, backend, "settling_time")
                    if reported.settling_time is not None and never and all(v is None for v in never):
                        losses.append(f"{ours.upper()} {task} {_label(params)} ({where}): never settles")
    if not wins and not losses:
        return ""
    text = f"## Where we beat the paper\n\nBetter or equal in {len(wins)} comparisons, worse in {len(losses)}."
    if losses:
        text += "\n\nWorse:\n" + "\n".join(f"- {line}" for line in losses)
    if wins:
        text += "\n\nBetter or equal:\n" + "\n".join(f"- {line}" for line in wins)
    return text


# -- figures ------------------------------------------------------------------------------------
def _figures(results: Results) -> list[tuple[str, Path]]:
    """The figures, analytic backend (DQNs trained on it, seed 0): (caption, path)."""
    folder, out = results.out / "figures", []
    backend = "analytic"
    for task in ALL_TASKS:
        series = []
        for params in results.params(task):
            record = _seed0(results.get("dqn", task, params, results.dqn_trained_on(task, params, backend)))
            if record:
                curve = record["training"]["curve"]
                series.append((_label(params), curve["timesteps"], curve["mean_reward"]))
        if series:
            title = f"DQN training, {task} ({backend}, seed 0)"
            path = plots.training_curves(series, folder / f"training-{task}.png", title)
            out.append(
                (
                    f"Training curves, {task}: mean eq. 2 reward per step of each training episode, moving "
                    "average of 20 (Fig. 7)",
                    path,
                )
            )
        for method in ("dqn", "su"):
            panels = []
            for params in results.params(task):
                runs = results.get(method, task, params, _trained(results, method, task, params, backend))
                record = _seed0(runs)
                if record:
                    ise = record["evaluations"][backend]["ise"]
                    panels.append((f"{_label(params)}: ISE {ise:.2f}", trajectory(record, backend)))
            if len(panels) > 1:
                path = plots.theta_grid(panels, folder / f"theta-grid-{method}-{task}.png", f"{method.upper()}, {task}")
                out.append((f"θ(t) of {method.upper()} on {task} over the cylinders (Fig. 8)", path))
            default = _seed0(
                results.get(method, task, (20.0, 34.0), _trained(results, method, task, (20.0, 34.0), backend))
            )
            if default:
                traj = trajectory(default, backend)
                title = f"{method.upper()} {task}, m 20 g, a 34 mm"
                path = plots.phase(traj, folder / f"phase-{method}-{task}.png", title)
                out.append((f"Phase portrait, {method.upper()} on {task} (Fig. 9 / 13)", path))
                if method == "su":
                    path = plots.response(traj, folder / f"response-su-{task}.png", title)
                    out.append((f"SU response θ(t), τ(t) on {task} (Fig. 11 / 12)", path))
    return out


def _trained(results: Results, method: str, task: str, params, backend: str) -> str | None:
    return results.dqn_trained_on(task, params, backend) if method == "dqn" else None


def _seed0(runs: list[dict]) -> dict | None:
    runs = sorted(runs, key=lambda r: r["cell"]["seed"] or 0)
    return runs[0] if runs else None


def _figure_section(figures: list[tuple[str, Path]], out: Path) -> str:
    if not figures:
        return ""
    items = [f"### {caption}\n\n![{caption}]({path.relative_to(out).as_posix()})" for caption, path in figures]
    return "## Figures (analytic backend)\n\n" + "\n\n".join(items)
