"""Write tests/durations.json: each test file's seconds in a whole run of the suite, which
tests/conftest.py reads to hand the longest files out first, so that the workers end together.

python scripts/suite_durations.py [pytest options]

It runs `python -m pytest --durations=0` (with the options given, e.g. `-n 2`) and sums each
file's setup, call and teardown times. Rerun it when a file gains or loses a slow test: a file it
does not list is handed out last.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

from mjcyl.files import write_atomic

OUT = Path(__file__).resolve().parents[1] / "tests" / "durations.json"
LINE = re.compile(r"^\s*([\d.]+)s (?:setup|call|teardown)\s+(tests/[^:\s]+)::")


def per_file(report: str) -> dict[str, float]:
    """Seconds per test file from pytest's --durations report, longest first."""
    seconds: Counter[str] = Counter()
    for line in report.splitlines():
        if match := LINE.match(line):
            seconds[match[2]] += float(match[1])
    return {name: round(total, 1) for name, total in seconds.most_common()}


def main() -> int:
    command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--durations=0", *sys.argv[1:]]
    run = subprocess.run(command, capture_output=True, text=True, cwd=OUT.parents[1])
    if run.returncode != 0:
        print(run.stdout[-3000:], run.stderr[-3000:], sep="\n", file=sys.stderr)
        print(f"the suite failed (exit {run.returncode}): {OUT} left as it was", file=sys.stderr)
        return 1
    seconds = per_file(run.stdout)
    write_atomic(OUT, lambda f: f.write((json.dumps(seconds, indent=1) + "\n").encode()))
    print(f"wrote {OUT}: {len(seconds)} files, {sum(seconds.values()):.0f} s of tests")
    return 0


if __name__ == "__main__":
    sys.exit(main())
