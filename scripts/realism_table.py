"""What each realism term does to the shipped DQN, SU and the DP optimum, on every task and backend.

    python scripts/realism_table.py [--workers 2] [--out docs/realism-table.md]

Each term at a realistic value (the others ideal): the DP is solved for that plant (cached, see
mjcyl.control.dp: with lag a third grid axis, minutes per task), SU is built for it (its losses fed
back, its LQR on the lagged map), and the DQN is the one shipped for the ideal plant. Every
controller is evaluated on both backends: ISE, settling time, and where the contact stopped
rolling (the analytic backend then ends the episode). Prints the table and writes it as markdown.
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

TERMS = {  # label: the plant's values, each a realistic one for a bench cylinder
    "ideal": {},
    "viscous 3e-5 N m s/rad": {"viscous": 3e-5},
    "rolling resistance 3e-4 m": {"rolling_resistance": 3e-4},
    "friction 0.3": {"friction": 0.3},
    "friction 0.15": {"friction": 0.15},
    "actuator lag 5 ms": {"actuator_lag": 5e-3},
    "field, magnet at 0": {"actuation": "field"},
}
TASKS = ("v2v", "h2v", "h2h", "v2h")
BACKENDS = ("analytic", "mujoco")


def cell(label: str, task: str) -> list[dict]:
    import torch

    from mjcyl.evaluate import evaluate

    torch.set_num_threads(1)
    rows = []
    for controller in ("dp", "su", "dqn"):
        for backend in BACKENDS:
            start = time.perf_counter()
            result, _ = evaluate(controller, task=task, backend=backend, progress=False, **TERMS[label])
            rows.append(
                {
                    "term": label,
                    "task": task,
                    "controller": controller,
                    "backend": backend,
                    "ise": result["ise"],
                    "settling_time": result["settling_time"],
                    "contact": result["contact"],
                    "contact_step": result["contact_step"],
                    "steps": result["steps"],
                    "wall_s": round(time.perf_counter() - start, 1),
                }
            )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("realism-table.md"))
    args = parser.parse_args()
    start = time.perf_counter()
    jobs = [(label, task) for label in TERMS for task in TASKS]
    rows: list[dict] = []
    with ProcessPoolExecutor(args.workers) as pool:
        for done, found in enumerate(pool.map(cell, *zip(*jobs, strict=True)), 1):
            rows += found
            print(f"[{done}/{len(jobs)}] {found[0]['term']}, {found[0]['task']} ({time.perf_counter() - start:.0f} s)")
    ideal = {(r["task"], r["controller"], r["backend"]): r for r in rows if r["term"] == "ideal"}
    optimum = {(r["term"], r["task"], r["backend"]): r["ise"] for r in rows if r["controller"] == "dp"}
    lines = [
        "| term | task | controller | ISE analytic | ISE MuJoCo | × DP (MuJoCo) | × ideal (MuJoCo) | "
        "settling analytic [s] | settling MuJoCo [s] | contact |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for label in TERMS:
        for task in TASKS:
            for controller in ("dp", "su", "dqn"):
                pair = {
                    r["backend"]: r
                    for r in rows
                    if (r["term"], r["task"], r["controller"]) == (label, task, controller)
                }
                an, mj = pair["analytic"], pair["mujoco"]
                base = ideal[task, controller, "mujoco"]["ise"]

                def settle(r: dict) -> str:
                    return "never" if r["settling_time"] is None else f"{r['settling_time']:.2f}"

                broken = [
                    f"{b}: {r['contact']} at step {r['contact_step']}" for b, r in pair.items() if r["contact_step"]
                ]
                contact = ", ".join(broken) or "rolling"
                lines.append(
                    f"| {label} | {task} | {controller.upper()} | {an['ise']:.3f} | {mj['ise']:.3f} | "
                    f"{mj['ise'] / optimum[label, task, 'mujoco']:.2f} | {mj['ise'] / base:.2f} | {settle(an)} | "
                    f"{settle(mj)} | {contact} |"
                )
    text = "\n".join(lines)
    print(text)
    args.out.write_text(text + "\n")
    (args.out.with_suffix(".json")).write_text(json.dumps(rows, indent=1))
    print(f"wrote {args.out} and {args.out.with_suffix('.json')} in {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
