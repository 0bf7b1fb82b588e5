"""A run folder someone else could have touched: --resume runs no code from it unasked, whatever
was swapped, planted or copied, and a folder left by a full disk can still be resumed or says what
to do. Each attack is made here, on a real run."""

from __future__ import annotations

import errno
import json
import os
import pickle
import shutil
from pathlib import Path

import pytest

from mjcyl.cli import main
from mjcyl.files import SigningKeyError, key_dir
from mjcyl.training import FAST, train
from mjcyl.training import callbacks as callbacks_module
from mjcyl.training.callbacks import CheckpointError, UntrustedFileError, read_checkpoint

CONFIG = FAST.replace(learning_starts=500, eval_freq=1000, checkpoint_freq=1000, buffer_size=10_000, patience=-1)
SETS = [f"--set={k}={getattr(CONFIG, k)}" for k in ("learning_starts", "eval_freq", "checkpoint_freq", "buffer_size")]
SETS += ["--set=patience=-1"]


class Payload:
    """Unpickling this runs a shell command."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """Two short runs of 2000 env steps (checkpoints at 1000 and 2000), v2h and v2v."""
    folder = tmp_path_factory.mktemp("runs")
    made = {}
    for task in ("v2h", "v2v"):
        made[task] = folder / task
        train(task, config=CONFIG, timesteps=2000, out=made[task], progress=False)
    return made


def copy(run: Path, target: Path) -> Path:
    shutil.copytree(run, target)
    return target


def checkpoint_folder(run: Path) -> Path:
    (folder,) = (run / "checkpoint").glob("ckpt-*")
    return folder


def resume(task: str, run: Path, *extra: str) -> int:
    return main(["train", "--task", task, "--out", str(run), "--resume", "--timesteps", "3000", *SETS, *extra])


@pytest.mark.slow
def test_the_bytes_checked_are_the_bytes_loaded(runs, tmp_path, monkeypatch):
    """A watcher that swaps the pickled files right after their signature checks (the issue's race,
    which won first try) changes nothing: what is loaded is what was read once and checked."""
    run = copy(runs["v2h"], tmp_path / "run")
    marker = tmp_path / "ran"
    real = callbacks_module.signed

    def signed_then_swapped(contents, claims, signature):
        ok = real(contents, claims, signature)
        for name in ("model.zip", "replay.pkl"):
            swap = tmp_path / f"swap-{name}"
            swap.write_bytes(pickle.dumps(Payload(marker)))
            os.replace(swap, checkpoint_folder(run) / name)
        return ok

    monkeypatch.setattr(callbacks_module, "signed", signed_then_swapped)
    summary = train("v2h", config=CONFIG, timesteps=3000, out=run, resume=True, progress=False)
    assert summary["timesteps"] >= 3000 and not marker.exists()


def test_a_key_others_could_have_written_is_never_used(runs, tmp_path, monkeypatch, capsys):
    """The issue's planted key: a key in a folder another user can write (or a key such a user could
    have written) signs nothing and checks nothing, so a payload signed with it never runs."""
    run = copy(runs["v2h"], tmp_path / "run")
    marker = tmp_path / "ran"
    state = tmp_path / "state"
    monkeypatch.setenv("XDG_STATE_HOME", str(state))
    # the checkpoint re-signed, payload and all, with the key in XDG_STATE_HOME (its maker's own)
    folder = checkpoint_folder(run)
    (folder / "replay.pkl").write_bytes(pickle.dumps(Payload(marker)))
    index = run / "checkpoint" / "checkpoint.json"
    claims = {k: v for k, v in json.loads(index.read_text()).items() if k != "signature"}
    contents = {p.name: p.read_bytes() for p in sorted(folder.iterdir())}
    signature = callbacks_module.sign(contents, claims)
    index.write_text(json.dumps({**claims, "signature": signature}))
    key = key_dir() / "signing.key"
    attacks = {
        "folder writable by others": lambda: key.parent.chmod(0o777),
        "key readable by others": lambda: key.chmod(0o644),
        "key writable by its group": lambda: key.chmod(0o620),
        "a parent writable by others": lambda: state.chmod(0o777),
        "key a link": lambda: (key.rename(key.with_name("elsewhere")), key.symlink_to(key.with_name("elsewhere"))),
    }
    if os.geteuid() == 0:  # root can hand the key to another user, as that user would have made it
        attacks["key of another user"] = lambda: os.chown(key, 65534, 65534)
    for name, attack in attacks.items():
        attack()
        with pytest.raises(SigningKeyError, match="signing key is not used"):
            train("v2h", config=CONFIG, timesteps=3000, out=run, resume=True, progress=False)
        assert resume("v2h", run) == 2, name
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "signing key is not used" in err and "XDG_STATE_HOME" in err, err
        assert not marker.exists(), name
        # undone, the same checkpoint checks (so each refusal above was the key's, not the signature's)
        if key.is_symlink():
            key.unlink()
            key.with_name("elsewhere").rename(key)
        if os.geteuid() == 0:
            os.chown(key, os.geteuid(), os.getegid())
        for path, mode in ((key, 0o600), (key.parent, 0o700), (state, 0o700)):
            path.chmod(mode)
        assert read_checkpoint(run / "checkpoint")["files"]["replay.pkl"] == pickle.dumps(Payload(marker))


def test_a_checkpoint_copied_from_another_run_is_not_resumed(runs, tmp_path, capsys):
    """The issue's h2v checkpoint in a v2v run folder (here v2h's): refused, nothing written."""
    run = copy(runs["v2v"], tmp_path / "v2v")
    shutil.rmtree(run / "checkpoint")
    shutil.copytree(runs["v2h"] / "checkpoint", run / "checkpoint")
    final = (run / "final.zip").stat().st_mtime_ns
    assert resume("v2v", run) == 2
    err = capsys.readouterr().err.strip()
    assert "started with other task" in err and len(err.splitlines()) == 1
    # the same settings, another run: refused by its id (the logs belong to the other run)
    other = copy(runs["v2h"], tmp_path / "other")
    config = json.loads((other / "config.json").read_text())
    (other / "config.json").write_text(json.dumps({**config, "id": "0123456789abcdef"}))
    with pytest.raises(CheckpointError, match="not this run's"):
        train("v2h", config=CONFIG, timesteps=3000, out=other, resume=True, progress=False)
    assert (run / "final.zip").stat().st_mtime_ns == final


def test_an_edited_index_is_refused_in_one_line_even_when_trusted(runs, tmp_path, capsys):
    run = copy(runs["v2h"], tmp_path / "run")
    index = run / "checkpoint" / "checkpoint.json"
    good = json.loads(index.read_text())
    edits = {
        "steps a string": {**good, "timesteps": "many"},
        "steps a flag": {**good, "timesteps": True},
        "steps negative": {**good, "timesteps": -5},
        "log a list": {**good, "log": []},
        "no folder": {k: v for k, v in good.items() if k != "folder"},
        "folder outside": {**good, "folder": "../../../etc"},
        "run a number": {**good, "run": 3},
        "log's fields of other types": {**good, "log": {**good["log"], "episodes": "x", "best_reward": []}},
        "more steps claimed": {**good, "timesteps": good["timesteps"] * 100},
    }
    for name, edited in edits.items():
        index.write_text(json.dumps(edited))
        with pytest.raises(UntrustedFileError):  # the claims are signed with the files
            train("v2h", config=CONFIG, timesteps=3000, out=run, resume=True, progress=False)
        rc = resume("v2h", run, "--trust-checkpoint")
        err = capsys.readouterr().err.strip()
        if name == "more steps claimed":  # plausible: trusted, it is taken as it says
            assert rc == 2 and "ask for more --timesteps" in err, err
            continue
        assert rc == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, (name, err)
        assert "unforeseen" not in err and "checkpoint" in err, (name, err)
    for text in ("not json", "[1, 2]", ""):
        index.write_text(text)
        assert resume("v2h", run, "--trust-checkpoint") == 2
        err = capsys.readouterr().err.strip()
        assert "is not a checkpoint's index" in err and str(index) in err, err


@pytest.mark.slow
def test_a_full_disk_leaves_the_last_checkpoint_whole_and_no_litter(runs, tmp_path, monkeypatch):
    run = copy(runs["v2h"], tmp_path / "run")
    before = json.loads((run / "checkpoint" / "checkpoint.json").read_text())
    real = callbacks_module.Checkpoint.save

    def full(self, replay=True):
        self.model.save_replay_buffer = lambda path: (_ for _ in ()).throw(OSError(errno.ENOSPC, "No space left"))
        return real(self, replay)

    monkeypatch.setattr(callbacks_module.Checkpoint, "save", full)
    with pytest.raises(OSError, match="No space"):
        train("v2h", config=CONFIG, timesteps=3000, out=run, resume=True, progress=False)
    monkeypatch.undo()
    assert json.loads((run / "checkpoint" / "checkpoint.json").read_text()) == before
    assert [p.name for p in (run / "checkpoint").iterdir()] == ["checkpoint.json", before["folder"]]
    summary = train("v2h", config=CONFIG, timesteps=3000, out=run, resume=True, progress=False)
    assert summary["timesteps"] >= 3000


def test_a_failed_save_leaves_no_temporary_file(tmp_path):
    from mjcyl.training.callbacks import save_atomic

    class Full:
        def save(self, path):
            Path(path).write_bytes(b"half")
            raise OSError(errno.ENOSPC, "No space left on device")

    (tmp_path / "best.zip").write_bytes(b"the good one")
    with pytest.raises(OSError):
        save_atomic(Full(), tmp_path / "best.zip")
    assert [p.name for p in tmp_path.iterdir()] == ["best.zip"]
    assert (tmp_path / "best.zip").read_bytes() == b"the good one"


def test_a_run_stopped_before_its_first_checkpoint_says_what_to_do(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "log.csv").write_text("episode\n")
    (run / "config.json").write_text("{}")
    assert main(["train", "--task", "v2h", "--out", str(run)]) == 2
    err = capsys.readouterr().err
    assert "no checkpoint to resume" in err and "delete the folder" in err
    assert main(["train", "--task", "v2h", "--out", str(run), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "stopped before its first checkpoint" in err and "delete the folder" in err
