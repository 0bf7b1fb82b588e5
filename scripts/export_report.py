"""Each shipped policy exported in every form (mjcyl.export), checked against mjcyl's own playing on
10 000 states of its task, and timed one inference at a time; with what its counts mean on a
Cortex-M4F or M7 board at 100 Hz, on paper.

    python scripts/export_report.py > docs/export/table.md
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

from mjcyl import export
from mjcyl.control.policy_file import read_policy
from mjcyl.control.shipped import policies_folder
from mjcyl.control.trained import policy_actions
from mjcyl.lab import NOMINAL
from mjcyl.tasks import TASKS

# On paper: cycles per multiply-accumulate of a float32 MLP layer, weights streamed from flash.
# Cortex-M4F: a VFMA.F32 (1 cycle, 3 of latency) and the weight's load (2 cycles from flash with its
# accelerator, no cache): ~3. Cortex-M7 (dual issue, I/D caches, weights in tightly coupled memory
# or cached): ~1.
CYCLES_PER_MAC = {"Cortex-M4F at 168 MHz": (3.0, 168e6), "Cortex-M7 at 480 MHz": (1.0, 480e6)}


def exact(net: export.Network, obs: np.ndarray) -> np.ndarray:
    """The continuous policy's action in float64 arithmetic on the same float32 weights and inputs: what
    float32 arithmetic (torch's included) rounds."""
    x = export.features(net, obs).astype(np.float64)  # the features' own rounding is float32's, kept
    for w, b, act in net.layers:
        x = x @ w.T.astype(np.float64) + b
        x = np.maximum(x, 0.0) if act == "relu" else np.tanh(x) if act == "tanh" else x
    return np.tanh(x).reshape(-1) if net.output == "tanh" else np.clip(x, -1.0, 1.0).reshape(-1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        for path in sorted(policies_folder().glob("*.zip")):
            task = path.stem.split("-")[0]
            model = read_policy(path)
            net = export.network(model, NOMINAL.tau_max)
            spec = TASKS[task]
            obs = export.check_states(net, spec.theta0, spec.theta_ref, NOMINAL.cylinder.speed_scale(NOMINAL.tau_max))
            reference = policy_actions(model, obs)
            folder = Path(scratch) / path.stem
            written = {
                "onnx": export.to_onnx(net, folder / f"{path.stem}.onnx"),
                "numpy": export.to_numpy(net, folder, path.stem)[0],
                "c": export.to_c(net, folder / f"{path.stem}.h"),
            }
            gaps, times = {}, {"torch": export.latency(lambda o, m=model: policy_actions(m, o), obs)}
            for form, file in written.items():
                play = export.runner(form, net, file)
                gaps[form] = export.difference(net, play(obs), reference)
                times[form] = export.latency(play, obs)
            if net.output != "argmax":
                gaps["torch"] = float(np.max(np.abs(reference.astype(np.float64) - exact(net, obs))))
            rows.append((path.stem, net, gaps, times))
            print(f"{path.stem}: done", file=sys.stderr)
    print(f"`python scripts/export_report.py` ({len(obs)} states a policy: θ over its task's span and a quarter turn")
    print("either side, |ω| up to the speed scale; µs: the median of 2000 single inferences in one Python process,")
    print("the C one called through ctypes, whose call costs a few µs of it):")
    print()
    print("ONNX, numpy, C: the most any action differs from mjcyl's (torch's) on those states; torch: how far torch's")
    print("float32 actions are from float64 arithmetic on the same weights, the floor any float32 form meets.")
    print()
    print("| policy | algo | inputs | MACs | weights [kB] | ONNX | numpy | C | torch | µs: torch, ONNX, numpy, C |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for stem, net, gaps, times in rows:
        unit = (lambda g: f"{g:.0f} actions") if net.output == "argmax" else (lambda g: f"{g:.1e} τ_max")
        print(
            f"| {stem} | {net.algo.upper()} | {net.inputs} | {net.macs:,} | {net.parameter_bytes / 1024:.0f} | "
            + " | ".join(unit(gaps[form]) for form in ("onnx", "numpy", "c"))
            + f" | {unit(gaps['torch']) if 'torch' in gaps else '–'} | "
            + ", ".join(f"{times[f]:.0f}" for f in ("torch", "onnx", "numpy", "c"))
            + " |"
        )
    macs = max(net.macs for _, net, _, _ in rows)
    size = max(net.parameter_bytes for _, net, _, _ in rows) / 1024
    width = max(max(w.shape[0] for w, _, _ in net.layers) for _, net, _, _ in rows)
    print()
    print(f"On paper, the largest of them ({macs:,} multiply-accumulates, {size:.0f} kB of float32 weights in flash,")
    print(f"{2 * 4 * width / 1024:.0f} kB of RAM for the two activation buffers) at 100 Hz:")
    print()
    print("| board | cycles per MAC (assumed) | one inference | share of the 10 ms period |")
    print("|---|---|---|---|")
    for board, (cycles, clock) in CYCLES_PER_MAC.items():
        seconds = macs * cycles / clock
        print(f"| {board} | {cycles:g} | {1e3 * seconds:.2f} ms | {seconds / 0.01:.0%} |")


if __name__ == "__main__":
    main()
