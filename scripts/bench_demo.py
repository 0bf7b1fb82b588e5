"""Wall time of `mjcyl demo` as a user meets it: the first run, which solves the DP (a fresh cache),
and the runs after it (the DP cached), each a new process as from the shell.

    python scripts/bench_demo.py               # 1 cold run, then 3 cached ones
    python scripts/bench_demo.py --cached 5

Prints each run and the range; the README quotes these ranges (2 cores, nothing else running).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def demo(out: Path, cache: Path) -> float:
    exe = shutil.which("mjcyl")
    command = [exe] if exe else [sys.executable, "-m", "mjcyl.cli"]
    start = time.perf_counter()
    subprocess.run(
        [*command, "demo", "--out-dir", str(out)],
        check=True,
        capture_output=True,
        env={**os.environ, "MJCYL_CACHE": str(cache)},
    )
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cold", type=int, default=1, help="runs with an empty DP cache (default 1)")
    parser.add_argument("--cached", type=int, default=3, help="runs with the DP cached (default 3)")
    args = parser.parse_args()
    print(f"mjcyl demo, {os.cpu_count()} CPUs", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        results: dict[str, list[float]] = {"cold": [], "cached": []}
        for kind, runs in (("cold", args.cold), ("cached", args.cached)):
            for k in range(runs):
                cache = Path(tmp) / (f"cache-{k}" if kind == "cold" else "cache-0")
                if kind == "cached" and not cache.exists():
                    demo(Path(tmp), cache)  # fill it
                seconds = demo(Path(tmp), cache)
                results[kind].append(seconds)
                print(f"  {kind:<6} run {k + 1}: {seconds:6.1f} s", flush=True)
        for kind, times in results.items():
            if times:
                print(f"{kind}: {min(times):.1f}-{max(times):.1f} s over {len(times)} run(s)")


if __name__ == "__main__":
    main()
