"""The Python blocks of the README and the docs pages run as pasted: each alone, in a fresh interpreter,
in a folder of its own beside the repository's docs/ (the paths the pages give are the repository's).
A block that includes a file (--8<--) shows that file, which its own test plays."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCKS = [
    block
    for page in PAGES
    for block in re.findall(r"^```python\n(.*?)^```$", page.read_text(), flags=re.S | re.M)
    if not block.startswith("--8<--")
]


def test_the_readme_and_the_docs_have_python_blocks():
    assert len(BLOCKS) >= 5


@pytest.mark.parametrize("number", range(len(BLOCKS)))
def test_a_readme_block_runs_alone(number, tmp_path):
    (tmp_path / "docs").symlink_to(ROOT / "docs")
    out = subprocess.run(
        [sys.executable, "-c", BLOCKS[number]], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, f"block {number + 1} of the README and docs:\n{BLOCKS[number]}\n{out.stderr[-2000:]}"
