"""What every test shares: one DP cache for the whole run, the CLI called in this process, and the
order the files are handed out in."""

from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
from pathlib import Path

import pytest

DURATIONS = Path(__file__).with_name("durations.json")  # each file's seconds: python scripts/suite_durations.py


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The longest files first, by their measured seconds: xdist hands whole files out in this order
    (pyproject.toml: --dist loadfile --no-loadscope-reorder), so the last ones are short and the
    workers end together. A long file handed out last ran alone for its whole length."""
    seconds = json.loads(DURATIONS.read_text()) if DURATIONS.is_file() else {}
    items.sort(key=lambda item: -seconds.get(item.nodeid.split("::")[0], 0.0))  # stable: a file keeps its order


@pytest.fixture(scope="session", autouse=True)
def shared_dp_cache(tmp_path_factory: pytest.TempPathFactory, worker_id: str) -> Path:
    """$MJCYL_CACHE for this run: a folder all xdist workers (and the commands they start) share, so a
    DP table the tests use as a yardstick is solved once per run, not once per file, and never in the
    user's own cache. The DP solver's own tests, and the cache's, give their own folder."""
    root = tmp_path_factory.getbasetemp()
    if worker_id != "master":  # each worker's basetemp is popen-gwN under the run's one
        root = root.parent
    cache = root / "mjcyl-cache"
    cache.mkdir(exist_ok=True)
    os.environ["MJCYL_CACHE"] = str(cache)
    os.environ["SB3_LOGDIR"] = str(root / "sb3-logs")  # the tests that call SB3's learn(): its folder, not /tmp's
    return cache


def cli(*args: str) -> subprocess.CompletedProcess:
    """`mjcyl ARGS` run by its main() in this process (no second import of torch and MuJoCo): the exit
    status, stdout and stderr as subprocess.run gives them. Tests of what only a fresh process shows
    (the entry point, a kill, the environment) start one instead."""
    from mjcyl.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(args))
        except SystemExit as exit:  # argparse's errors and --help
            code = exit.code if isinstance(exit.code, int) else 2
    return subprocess.CompletedProcess(["mjcyl", *args], code, out.getvalue(), err.getvalue())
