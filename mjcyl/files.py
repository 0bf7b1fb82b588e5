"""Files: output locations checked before the work, writes that a kill never leaves half done, JSON
of numpy values, mjcyl's cache folder, and signatures on the files a run writes for itself."""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import secrets
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

import numpy as np


class OutputError(ValueError):
    """An output location that cannot be written; the message says why, in one line."""


def output_folder(path: str | Path) -> tuple[Path, list[Path]]:
    """Make `path` a folder to write into, creating it and its missing parents (as `mkdir -p`): the
    check every command makes before its work, so a bad location fails at once, not after it.
    Returns the folder and the folders created."""
    path = Path(path).expanduser()
    chain = (*reversed(path.parents), path)
    for folder in chain:
        if folder.exists() and not folder.is_dir():
            raise OutputError(f"cannot write into {str(path)!r}: {str(folder)!r} is a file, not a folder")
    missing = [folder for folder in chain if not folder.exists()]
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputError(f"cannot create the folder {str(path)!r}: {error.strerror or error}") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write into {str(path)!r}: permission denied")
    return path, missing


def output_file(path: str | Path, suffix: str | None = None) -> tuple[Path, list[Path]]:
    """Check that the file `path` can be written (ending in `suffix`, if given), creating its folder
    and missing parents as output_folder() does. Returns the file and the folders created."""
    path = Path(path).expanduser()
    if suffix is not None and path.suffix.lower() != suffix:
        raise OutputError(f"{str(path)!r}: the file name must end in {suffix}")
    if path.is_dir():
        raise OutputError(f"{str(path)!r} is a folder; give the file's name")
    _, missing = output_folder(path.parent)
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputError(f"cannot overwrite {str(path)!r}: permission denied")
    return path, missing


def write_atomic(path: Path, write: Callable[[BinaryIO], object]) -> Path:
    """Call write(f) on a temporary file beside `path`, flush it to disk, then rename it into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile(dir=path.parent, prefix=f".{path.name}.", delete=False) as tmp:
        try:
            write(tmp)
            tmp.flush()
            os.fsync(tmp.fileno())
        except BaseException:
            os.unlink(tmp.name)
            raise
    os.replace(tmp.name, path)
    return path


def json_default(value):
    """json.dumps(default=...): numpy scalars as Python numbers."""
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serializable: {value!r}")


def cache_dir() -> Path:
    """$MJCYL_CACHE, else $XDG_CACHE_HOME/mjcyl, else ~/.cache/mjcyl."""
    if os.environ.get("MJCYL_CACHE"):
        return Path(os.environ["MJCYL_CACHE"])
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "mjcyl"


# -- signatures: "this file was written by mjcyl on this machine, for this user" ----------------------
# Some files only pickle can read (SB3's model zip with its schedules, the replay buffer of a
# checkpoint). mjcyl signs those it writes with an HMAC under a key that never leaves the user's
# cache folder, and unpickles a file unasked only if its signature checks: a file made elsewhere,
# or changed since, needs the user's explicit word (--trust-checkpoint).
KEY_FILE = "signing.key"


def _key() -> bytes:
    path = cache_dir() / KEY_FILE
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        # written whole under another name, then linked into place (which fails if the key exists):
        # a process making it at the same time reads the whole key, never an empty or a half-written one
        descriptor, temp = tempfile.mkstemp(dir=path.parent, prefix=".signing-")  # mode 0600
        try:
            with os.fdopen(descriptor, "wb") as f:
                f.write(secrets.token_bytes(32))
            os.link(temp, path)
        except FileExistsError:  # another process made it first
            pass
        finally:
            os.unlink(temp)
    return path.read_bytes()


def sign(files: dict[str, Path]) -> str:
    """The signature of these files (name -> path): an HMAC-SHA256 of their names and contents."""
    digests = {name: hashlib.sha256(Path(path).read_bytes()).hexdigest() for name, path in sorted(files.items())}
    return hmac.new(_key(), json.dumps(digests, sort_keys=True).encode(), hashlib.sha256).hexdigest()


def signed(files: dict[str, Path], signature: str | None) -> bool:
    """Whether `signature` is this user's mjcyl's signature of exactly these files as they are now."""
    if not signature or not all(Path(path).is_file() for path in files.values()):
        return False
    return hmac.compare_digest(sign(files), signature)
