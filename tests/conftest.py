"""What every test shares: one DP cache for the whole run, and the CLI called in this process."""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
from pathlib import Path

import pytest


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
