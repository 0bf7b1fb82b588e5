"""What a scorecard costs: issue 30's budget (one controller, four tasks, one backend, oracles cached,
at most 10 min on 2 cores) and what it costs cold, for each controller of the leaderboard:

    python scripts/score_cost.py [--rows su dp dqn dqn:robust td3 tvlqr mpc bench] [--backends analytic mujoco]
                                 [--per-part 3] [--oracles 8] [--tasks v2v h2v h2h v2h] [--workers 2]
                                 [--write docs/leaderboard/cost.md]

A whole scorecard is 1,424 distinct episodes and 888 oracles a backend, hours for the slowest
controllers, so this plays a seeded sample in this one process, each case timed in CPU seconds (what
a worker of `mjcyl score` spends on it; on a shared machine even those move: three runs here gave
the same row 0.5-2 x apart, so read a row within about a factor of 2). Per task: the nominal
episode twice (the first also designs the controller: a DP solves, a TVLQR plans, a policy loads;
each worker does that once per task), and `--per-part` cases of each of the other parts (the
sweeps, the torque pulses, the lab set, the random starts, whose every case is a design of its
own). A part's mean times its count of cases, summed, over `--workers`, is the estimate of a run
with the oracles stored; the oracles' sample (`--oracles` of them, each solved in an empty cache)
times their count gives the cold run's extra. A DP's own tables start from an empty cache too, as
on a machine that never solved them. A controller whose nominal episode takes over SLOW_EPISODE
(MPC: a minute) is timed on its nominal episodes alone, and every case is charged as one
(`--per-part 0` does that for any). Each row's MJCYL_CACHE is a fresh temporary folder, so nothing
of the user's is read.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROWS = ("su", "dp", "dqn", "dqn:robust", "td3", "tvlqr", "mpc", "bench")  # the leaderboard's
BUDGET_MIN = 10.0  # issue 30: one controller, four tasks, one backend, oracles cached, 2 cores
SLOW_EPISODE = 10.0  # CPU s: a nominal episode over this (MPC's, a minute) stands for every case


def cpu_seconds(case) -> float:
    """CPU seconds this process spends playing `case` (mjcyl.study.robustness.run_case)."""
    from mjcyl.study.robustness import run_case

    start = time.process_time()
    result = run_case(case)
    if result["failed"] and "design" in str(result["failed"]):
        print(f"  note: {case.key} failed at its design ({result['failed']})", file=sys.stderr)
    return time.process_time() - start


def parts_of(cases: dict[str, list]) -> dict[str, list]:
    """A task's cases (mjcyl.study.scorecard.task_cases) by part, as plain lists of cases."""
    return {
        "sweeps": [case for *_, case in cases["axes"]],
        "pulses": cases["pulses"],
        "lab": cases["lab"],
        "resets": cases["resets"],
    }


def measure_row(row: str, backend: str, tasks: tuple[str, ...], per_part: int, rng: np.random.Generator) -> dict:
    """One controller on one backend: the sampled cases' CPU seconds and the counts they stand for."""
    from mjcyl.study import robustness
    from mjcyl.study.scorecard import Protocol, protocol_cases

    controller, _, policy = row.partition(":")
    _, _, per_task = protocol_cases(controller, backend, tasks, policy or None, Protocol())
    robustness._DESIGNED.clear()  # every design of this row is timed, none carried from the last row
    designs, episodes, counts = [], {}, {}
    for task, cases in per_task.items():
        (nominal,) = cases["nominal"]
        first = cpu_seconds(nominal)
        # its episode, not its design, is the cost: each case charged as one (a design takes 20 s at most)
        again = first if first > 3 * SLOW_EPISODE else cpu_seconds(nominal)
        slow = again > SLOW_EPISODE
        designs.append(max(0.0, first - again))
        episodes.setdefault("nominal", []).append(again)
        counts["nominal"] = counts.get("nominal", 0) + 1
        seen = {nominal.key}  # a case twice in the protocol (a sweep's nominal value) is played once
        for part, everyone in parts_of(cases).items():
            members = [case for case in everyone if case.key not in seen and not seen.add(case.key)]
            counts[part] = counts.get(part, 0) + len(members)
            for k in rng.choice(len(members), size=0 if slow else min(per_part, len(members)), replace=False):
                episodes.setdefault(part, []).append(cpu_seconds(members[int(k)]))
        print(f"  {row} {backend} {task}: design {designs[-1]:.1f} s, episode {again:.2f} s", file=sys.stderr)
    return {"designs": designs, "episodes": episodes, "counts": counts}


def measure_oracles(backend: str, tasks: tuple[str, ...], n: int, rng: np.random.Generator) -> dict:
    """A sample of the protocol's distinct oracles (SU's cases: every controller's are the same), each
    solved in an empty cache and played."""
    from mjcyl.study.cases import Case
    from mjcyl.study.scorecard import Protocol, play_order, protocol_cases

    _, _, per_task = protocol_cases("su", backend, tasks, None, Protocol())
    oracles = list({o.key: o for cases in per_task.values() for o in map(Case.oracle, play_order(cases))}.values())
    sample = rng.choice(len(oracles), size=min(n, len(oracles)), replace=False)
    seconds = [cpu_seconds(oracles[int(k)]) for k in sample]
    print(f"  oracles {backend}: {len(oracles)}, {np.mean(seconds):.1f} s each", file=sys.stderr)
    return {"count": len(oracles), "seconds": seconds}


def estimate(row: dict, workers: int) -> dict:
    """CPU seconds of the whole row, and its wall time on `workers`, with the oracles stored."""
    fallback = float(np.mean(row["episodes"]["nominal"]))  # a part with no sample: as the nominal episode
    per_part = {part: float(np.mean(row["episodes"].get(part) or [fallback])) for part in row["counts"]}
    cpu = sum(row["counts"][part] * per_part[part] for part in per_part)
    cpu += sum(row["designs"]) * workers  # each worker designs each task's controller once
    return {"episodes": sum(row["counts"].values()), "cpu_s": cpu, "wall_min": cpu / workers / 60}


def table(results: dict, oracles: dict, workers: int, tasks: tuple[str, ...], command: str) -> str:
    lines = [
        f"<!-- generated by: {command} -->",
        "",
        f"| controller | backend | episodes | CPU s a case | design, s a task | "
        f"oracles stored: min on {workers} cores | within {BUDGET_MIN:g} min | cold: + oracles, min |",
        "|---|---|---:|---:|---:|---:|---|---:|",
    ]
    for (row, backend), measured in results.items():
        e = estimate(measured, workers)
        cold = oracles[backend]["count"] * float(np.mean(oracles[backend]["seconds"])) / workers / 60
        within = "yes" if e["wall_min"] <= BUDGET_MIN else "no"
        lines.append(
            f"| {row.replace(':', ' ')} | {backend} | {e['episodes']} | {e['cpu_s'] / e['episodes']:.2f} | "
            f"{np.mean(measured['designs']):.1f} | {e['wall_min']:.1f} | {within} | {e['wall_min'] + cold:.0f} |"
        )
    lines.append("")
    for backend, o in oracles.items():
        each = float(np.mean(o["seconds"]))
        lines.append(
            f"Oracles, {backend}: {o['count']} distinct, {each:.1f} s of CPU each (a DP solve and its episode; "
            f"{len(o['seconds'])} sampled), {o['count'] * each / workers / 60:.0f} min on {workers} cores, paid once "
            "per store and backend."
        )
    lines.append("")
    lines.append(
        f"Tasks: {', '.join(tasks)}. Estimated from CPU seconds of sampled cases ({Path(__file__).name}); "
        "a scorecard's run prints its own estimate before it starts and records its wall time in runs.json."
    )
    return "\n".join(lines) + "\n"


def main() -> None:
    from mjcyl.tasks import TASKS

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rows", nargs="+", default=list(ROWS), help="controllers, NAME or NAME:POLICY")
    parser.add_argument("--backends", nargs="+", default=["analytic", "mujoco"], choices=["analytic", "mujoco"])
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS))
    parser.add_argument("--per-part", type=int, default=3, help="sampled cases of each part a task")
    parser.add_argument("--oracles", type=int, default=8, help="sampled oracles a backend")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--write", type=Path, help="also write the table here, with the command that made it")
    args = parser.parse_args()
    tasks, rng = tuple(args.tasks), np.random.default_rng(args.seed)
    results, oracles = {}, {}
    with tempfile.TemporaryDirectory(prefix="mjcyl-score-cost-") as scratch:
        for backend in args.backends:
            os.environ["MJCYL_CACHE"] = str(Path(scratch) / f"oracles-{backend}")
            oracles[backend] = measure_oracles(backend, tasks, args.oracles, rng)
            for row in args.rows:
                os.environ["MJCYL_CACHE"] = str(Path(scratch) / f"{row}-{backend}")
                results[row, backend] = measure_row(row, backend, tasks, args.per_part, rng)
    command = "python scripts/score_cost.py " + " ".join(sys.argv[1:])
    text = table(results, oracles, args.workers, tasks, command)
    print(text)
    if args.write:
        from mjcyl.files import write_atomic

        write_atomic(args.write, lambda f: f.write(text.encode()))


if __name__ == "__main__":
    main()
