"""The bench controller's goals (issue 31), measured for any controller on the paper's four tasks and
both backends, with the robust DQN's torque variation on the same episodes as the yardstick:

    python scripts/bench_goals.py --controller td3 --policy FILE [--tasks h2v ...] [--backends analytic]
                                  [--lab-size 100] [--targets 200] [--out bench-goals] [--workers 2]
                                  [--write docs/bench-goals/NAME.md]

Every figure is mjcyl robustness's (mjcyl.study.robustness; cases stored in OUT/cells, so a rerun and
other controllers reuse the oracles): per task and backend, the lab set and a fresh draw of it
(success, ISE over each cylinder's oracle: median and p90; torque variation and std(Δτ)/τ_max with
the lab's noise), latency 0-4 on the nominal cylinder without and with the lab's noise (and then on
the angle alone), and the
nominal episode with a perfect sensor against the 21-level DP's; once per backend, the random-target
set (success, ISE over each triple's oracle, broken contacts). Then where each set's failures are:
settled late, held near the target but outside the band, or lost, and on which cylinders. `--write`
puts the tables in a file, with the command that made it.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from mjcyl.lab import FRESH_LAB, NOMINAL, SUCCESS_BY
from mjcyl.metrics import SETTLE_BAND

TASKS = ("v2v", "h2v", "h2h", "v2h")
BACKENDS = ("analytic", "mujoco")
# issue 31's goals
LAB_SUCCESS, LAB_MEDIAN, LAB_P90 = 0.99, 1.15, 1.5  # success share; ISE / oracle
TARGET_SUCCESS, TARGET_MEDIAN = 0.98, 1.25
VARIATION_SHARE, STEP_STD = 0.1, 0.05  # x the robust DQN's torque variation; std(Δτ)/τ_max
NOMINAL_DP21 = 1.05  # x the 21-level DP's ISE, nominal cylinder and perfect sensor
LATENCIES = {axis: (0, 1, 2, 3, 4) for axis in ("latency", "latency_noisy", "latency_angle")}
LOST = 0.1  # rad: a failure whose last 5 s strayed further from the target lost it (fell, or never came)


def measure(args: argparse.Namespace) -> dict:
    from mjcyl.evaluate import evaluate
    from mjcyl.lab import LAB
    from mjcyl.study.robustness import robustness

    common = {"executor": "local", "workers": args.workers, "progress": True}
    rows: dict = {"controller": args.controller, "policy": args.policy, "tasks": {}, "targets": {}}

    def play(controller, policy, task, backend, lab_set, sweeps: dict, targets: int = 0, predict: bool = False):
        """mjcyl robustness on the task and backend: the lab set's first --lab-size, and `sweeps`."""
        return robustness(
            controller,
            task,
            backend,
            args.out,
            policy=policy,
            lab=lab_set,
            lab_size=args.lab_size,
            sweeps=sweeps,
            targets=targets,
            predict=predict,
            **common,
        )

    for backend in args.backends:
        for i, task in enumerate(args.tasks):
            # the random triples carry their own starts and targets: played once, with the first task
            targets = args.targets if i == 0 else 0
            lab = play(args.controller, args.policy, task, backend, LAB, LATENCIES, targets, args.predict)
            dp21 = evaluate("dp", task=task, backend=backend, levels=21, progress=False)[0]["ise"]
            nominal = next(r for r in lab["sweeps"] if r["axis"] == "latency" and r["value"] == 0)
            held = {
                axis: [r["value"] for r in lab["sweeps"] if r["axis"] == axis and not r["success"]]
                for axis in LATENCIES
            }
            row: dict = {"lab": None, "fresh": None, "variation_share": None, "step_std": None, "failures": {}}
            if args.lab_size:
                fresh = play(args.controller, args.policy, task, backend, FRESH_LAB, {}, predict=args.predict)
                dqn = play("dqn", "robust", task, backend, LAB, {})  # the yardstick, as shipped
                variation = [c["torque_variation"] for c in lab["lab_set"]["cases"]]
                dqn_variation = [c["torque_variation"] for c in dqn["lab_set"]["cases"]]
                row = {
                    "lab": _set(lab["lab_set"]),
                    "fresh": _set(fresh["lab_set"]),
                    "variation_share": float(np.median(np.array(variation) / np.array(dqn_variation))),
                    "step_std": lab["lab_set"]["torque_step_std_median"],
                    "failures": {
                        "lab": _failures(lab["lab_set"]["cases"]),
                        "fresh": _failures(fresh["lab_set"]["cases"]),
                    },
                }
            rows["tasks"][f"{task} {backend}"] = {**row, "latency_fails": held, "nominal_dp21": nominal["ise"] / dp21}
            if "targets" in lab:
                t = lab["targets"]
                rows["targets"][backend] = {
                    **_set(t),
                    "broke": t["broke"],
                    "oracle_broke": t["oracle_broke"],
                    "failures": _failures(t["cases"]),
                }
    return rows


def _set(s: dict) -> dict:
    return {
        "n": s["n"],
        "success": s["success_rate"],
        "median": s["ise_ratio_median"],
        "p90": s["ise_ratio_p90"],
    }


def _failures(cases: list[dict]) -> dict:
    """A set's failures by kind: in the band over the last 5 s, but settled after SUCCESS_BY ("late");
    within LOST of the target over the last 5 s ("off"); or further, the contact broken or the controller
    failed ("lost").
    Each kind's cylinders' a - b [m] (how far from round they are), and the late ones' settling times [s]."""
    from analytic.plant import Plant

    kinds: dict = {"late": [], "off": [], "lost": [], "late_settling": []}
    for case in cases:
        if case["success"]:
            continue
        if case["broke"] is not None or case["failed"] is not None or case["error_band"] > LOST:
            kind = "lost"
        elif case["error_band"] <= SETTLE_BAND and case["settling_time"] is not None:
            kind = "late"
            kinds["late_settling"].append(case["settling_time"])
        else:
            kind = "off"
        plant = Plant(**case["cylinder"])
        kinds[kind].append(plant.a - plant.b)
    return {"n": len(cases), **kinds}


def table(rows: dict) -> str:
    """Every goal, measured and met or not, one row per task and backend (and the targets' per backend)."""

    def mark(ok: bool) -> str:
        return "" if ok else " ✗"

    def lab(s: dict | None) -> str:
        if s is None:  # not measured (--lab-size 0)
            return "–"
        ok = s["success"] >= LAB_SUCCESS and s["median"] <= LAB_MEDIAN and s["p90"] <= LAB_P90
        return f"{s['success']:.0%} · {s['median']:.2f} · {s['p90']:.2f}{mark(ok)}"

    def at_most(value: float | None, goal: float, fmt: str) -> str:
        return "–" if value is None else f"{value:{fmt}}{mark(value <= goal)}"

    lines = [
        "| task, backend | lab set: success · ISE/oracle median · p90 | fresh draw | torque variation / robust "
        "DQN's | std(Δτ)/τ_max | latency 0-4 fails (perfect · lab noise · angle only) | nominal ISE / DP-21's |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, r in rows["tasks"].items():
        lat = any(r["latency_fails"].values())
        fails = " · ".join(", ".join(map(str, v)) or "–" for v in r["latency_fails"].values())
        lines.append(
            f"| {name} | {lab(r['lab'])} | {lab(r['fresh'])} | {at_most(r['variation_share'], VARIATION_SHARE, '.2f')} "
            f"| {at_most(r['step_std'], STEP_STD, '.3f')} | {fails}{mark(not lat)} "
            f"| {at_most(r['nominal_dp21'], NOMINAL_DP21, '.3f')} |"
        )
    for backend, t in rows["targets"].items():
        ok = t["success"] >= TARGET_SUCCESS and t["median"] <= TARGET_MEDIAN and (backend != "mujoco" or not t["broke"])
        lines.append(
            f"\nRandom targets ({t['n']} triples, {backend}): success {t['success']:.0%}, ISE / oracle median "
            f"{t['median']:.2f} (p90 {t['p90']:.2f}), contact broken in {t['broke']} (the oracles' in "
            f"{t['oracle_broke']}){mark(ok)}"
        )
    goals = (
        f"\nGoals (issue 31): lab sets success ≥ {LAB_SUCCESS:.0%}, ISE / oracle median ≤ {LAB_MEDIAN}, p90 ≤ "
        f"{LAB_P90}; random targets ≥ {TARGET_SUCCESS:.0%}, median ≤ {TARGET_MEDIAN}, no broken contact on MuJoCo; "
        f"torque variation ≤ {VARIATION_SHARE} × the robust DQN's (median over the lab set's episodes), "
        f"std(Δτ)/τ_max ≤ {STEP_STD}; every latency holds; nominal ISE ≤ {NOMINAL_DP21} × the 21-level DP's. "
        "✗: missed."
    )
    return "\n".join(lines) + "\n" + goals + failure_table(rows)


def failure_table(rows: dict) -> str:
    """Where each set's failures are, by kind, with the a - b of their cylinders."""

    def kinds(f: dict | None) -> str:
        if not f:
            return "–"

        def span(values: list[float], scale: float, unit: str) -> str:
            low, high = f"{scale * min(values):.1f}", f"{scale * max(values):.1f}"
            return f"{low}{'' if low == high else '–' + high} {unit}"

        parts = []
        for kind in ("late", "off", "lost"):
            if not f[kind]:
                parts.append("0")
                continue
            late = f"; {span(f['late_settling'], 1, 's')}" if kind == "late" else ""
            parts.append(f"{len(f[kind])} ({span(f[kind], 1e3, 'mm')}{late})")
        return " · ".join(parts)

    lines = [
        "\n\n| task, backend | lab set failures: late · off · lost (a − b of their cylinders; when the late settled) "
        "| fresh draw |",
        "|---|---|---|",
    ]
    for name, r in rows["tasks"].items():
        lines.append(f"| {name} | {kinds(r['failures'].get('lab'))} | {kinds(r['failures'].get('fresh'))} |")
    for backend, t in rows["targets"].items():
        lines.append(f"| random targets, {backend} | {kinds(t['failures'])} | |")
    mm = {name: f"{1e3 * low:g}–{1e3 * high:g} mm" for name, low, high in FRESH_LAB.ranges}
    return "\n".join(lines) + (
        f"\n\nLate: within the band ({SETTLE_BAND} rad) over the last 5 s, but settled after {SUCCESS_BY:g} s. Off: "
        f"within {LOST} rad of the target over the last 5 s, outside the band. Lost: further, the contact broke or "
        f"the controller failed. a − b is how far from round the cylinder is: the lab set's a {mm['a']} on b "
        f"{1e3 * NOMINAL.b:g} mm; the fresh draw's and the random targets' b {mm['b']}."
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--controller", required=True)
    parser.add_argument("--policy")
    parser.add_argument(
        "--predict", action="store_true", help="carry late readings to now (mjcyl robustness --predict)"
    )
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    parser.add_argument("--backends", nargs="+", default=list(BACKENDS), choices=BACKENDS)
    parser.add_argument("--lab-size", type=int, default=100)
    parser.add_argument("--targets", type=int, default=200)
    parser.add_argument("--out", type=Path, default=Path("bench-goals"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--write", type=Path, help="also write the table (and the command that made it) here")
    args = parser.parse_args()
    rows = measure(args)
    text = table(rows)
    print(text)
    if args.write:
        from mjcyl.files import write_atomic

        command = "python scripts/bench_goals.py " + " ".join(sys.argv[1:])
        body = f"<!-- generated by: {command} -->\n\n{text}\n"
        write_atomic(args.write, lambda f: f.write(body.encode()))
        write_atomic(args.write.with_suffix(".json"), lambda f: f.write(json.dumps(rows, indent=1).encode()))
        print("wrote", args.write)


if __name__ == "__main__":
    main()
