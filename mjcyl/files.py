"""Files: output locations checked before the work, writes that a kill never leaves half done, JSON
of numpy values, locks that one process holds at a time, mjcyl's cache folder, and signatures on
the files a run writes for itself."""

from __future__ import annotations

import contextlib
import hashlib
import hmac
import json
import math
import os
import secrets
import stat
import tempfile
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO

import numpy as np

try:
    import fcntl
except ImportError:  # Windows: no flock; `locked` holds without one
    fcntl = None  # type: ignore[assignment]  # the module or None: each use checks first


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
    try:
        _write_probe(path)
    except OSError as error:
        for folder in reversed(missing):  # leave nothing behind for a location that fails
            with contextlib.suppress(OSError):
                folder.rmdir()
        reason = error.strerror or error
        raise OutputError(f"cannot write into {str(path)!r}: a test file there failed ({reason})") from None
    return path, missing


def _write_probe(folder: Path) -> None:
    """Make and remove a hidden file in `folder`: writing is the only check that holds everywhere
    (os.access says yes to root in /proc, or on some network file systems, where writes then fail)."""
    descriptor, name = tempfile.mkstemp(dir=folder, prefix=".mjcyl-write-check-")
    os.close(descriptor)
    os.unlink(name)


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


def write_atomic(path: Path, write: Callable[[IO[bytes]], object]) -> Path:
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


@contextlib.contextmanager
def replacing(path: Path) -> Iterator[Path]:
    """A hidden path beside `path`, with its suffix (ffmpeg picks the format by it), for a writer that
    wants a path (ffmpeg, SB3's save): renamed onto `path` when the block ends, removed if it raises,
    so neither a kill nor a full disk leaves half a file under the name or harms the one there before.
    Not made here: the writer makes it with the user's usual mode (mkstemp's would be 0600)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temp = path.with_name(f".{path.stem}.{secrets.token_hex(4)}{path.suffix}")
    try:
        yield temp
        with temp.open("rb") as f:  # on disk before the name points at it
            os.fsync(f.fileno())
        os.replace(temp, path)
    except BaseException:
        temp.unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def locked(path: Path) -> Iterator[None]:
    """Held by one process (or thread) at a time for `path`: an exclusive flock on the hidden file
    .NAME.lock beside it, removed after. Whoever waited on a lock file its holder removed locks the
    one now at that name instead, so two never hold it at once. Its users: a cache entry that one
    process makes while the others wait and then read it (the DP's tables), and a log that several
    processes read, change and write back (a study's runs.json). Where no lock can be had (no flock,
    a folder it cannot write, a symlink at the lock's name) it is held without one: the writes stay
    atomic, so a reader never sees half a file, but two writers of a log may lose one's entry."""
    lock, descriptor = path.with_name(f".{path.name}.lock"), None
    while fcntl is not None and descriptor is None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            descriptor = os.open(lock, os.O_CREAT | os.O_WRONLY | os.O_NOFOLLOW, 0o600)
        except OSError:
            break
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX)
        except OSError:  # a file system without locks (some network mounts)
            os.close(descriptor)
            descriptor = None
            break
        except BaseException:  # interrupted while it waited
            os.close(descriptor)
            raise
        if not _still_at(descriptor, lock):  # its holder removed it while this one waited
            os.close(descriptor)
            descriptor = None
    if descriptor is None:
        yield
        return
    try:
        yield
    finally:
        lock.unlink(missing_ok=True)
        os.close(descriptor)


def _still_at(descriptor: int, path: Path) -> bool:
    """Whether the open file `descriptor` is the file at `path` now."""
    try:
        here, there = os.fstat(descriptor), os.stat(path, follow_symlinks=False)
    except OSError:
        return False
    return (here.st_dev, here.st_ino) == (there.st_dev, there.st_ino)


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
# checkpoint). mjcyl signs those it writes, with what they claim to be, by an HMAC under a key of
# this user's alone, and unpickles a file unasked only if its signature checks, on the very bytes
# it then loads: a file made elsewhere, or changed since, needs the user's explicit word
# (--trust-checkpoint). The key is kept apart from the cache (which holds tables that may come
# from elsewhere), and used only where no other user can have written or replaced it.
KEY_FILE = "signing.key"


class SigningKeyError(ValueError):
    """The signing key cannot be trusted or made; the message says why and what to do."""


def key_dir() -> Path:
    """$XDG_STATE_HOME/mjcyl, else ~/.local/state/mjcyl: this user's state, not a cache."""
    return Path(os.environ.get("XDG_STATE_HOME") or Path.home() / ".local" / "state") / "mjcyl"


def _check_private(path: Path, mode: int) -> None:
    """Refuse a key (or a folder on its way) that another user owns or could write: whoever can
    write the key, or replace it in its folder, can sign a payload that --resume would run."""
    info = path.lstat()
    if stat.S_ISLNK(info.st_mode):
        raise SigningKeyError(f"{str(path)!r} is a symbolic link")
    if info.st_uid not in (os.geteuid(), 0):
        raise SigningKeyError(f"{str(path)!r} belongs to another user (uid {info.st_uid})")
    sticky = stat.S_ISDIR(info.st_mode) and info.st_mode & stat.S_ISVTX  # /tmp: others cannot move what is ours
    if info.st_mode & mode and not sticky:
        raise SigningKeyError(f"{str(path)!r} can be written by others (mode {info.st_mode & 0o7777:o})")


def _key() -> bytes:
    folder = key_dir()
    path = folder / KEY_FILE
    what = "; fix it (the key must be yours, mode 0600, in a folder only you can write) or set XDG_STATE_HOME"
    try:
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        real = folder.resolve()  # the folders as they are on disk, no link among them
        for part in (real, *real.parents):
            _check_private(part, 0o022)
        if not path.exists():
            # written whole under another name, then linked into place (which fails if the key exists):
            # a process making it at the same time reads the whole key, never an empty or half-written one
            descriptor, temp = tempfile.mkstemp(dir=folder, prefix=".signing-")  # mode 0600
            try:
                with os.fdopen(descriptor, "wb") as f:
                    f.write(secrets.token_bytes(32))
                os.link(temp, path)
            except FileExistsError:  # another process made it first
                pass
            finally:
                os.unlink(temp)
        _check_private(path, 0o077)
        key = path.read_bytes()
    except OSError as error:
        reason = error.strerror or error
        raise SigningKeyError(f"the signing key {str(path)!r} cannot be read or made: {reason}{what}") from None
    except SigningKeyError as error:
        raise SigningKeyError(f"the signing key is not used: {error}{what}") from None
    if len(key) != 32:
        raise SigningKeyError(f"the signing key {str(path)!r} is not 32 bytes; delete it (a new one is made){what}")
    return key


def sign(contents: dict[str, bytes], claims: dict) -> str:
    """The signature of these files' bytes (name -> bytes) together with what they claim to be (plain
    JSON: the run, its step counts): an HMAC-SHA256 under this user's key."""
    digests = {name: hashlib.sha256(content).hexdigest() for name, content in contents.items()}
    message = json.dumps({"files": digests, "claims": claims}, sort_keys=True, default=json_default)
    return hmac.new(_key(), message.encode(), hashlib.sha256).hexdigest()


def signed(contents: dict[str, bytes], claims: dict, signature: object) -> bool:
    """Whether `signature` is this user's mjcyl's signature of exactly these bytes and claims."""
    if not isinstance(signature, str) or not signature:
        return False
    return hmac.compare_digest(sign(contents, claims), signature)


# -- reading what may come from elsewhere: caches, stored study cells ---------------------------------
NPY_HEADER_MAX = 4096  # bytes: an .npy header as numpy writes it is 128 (a few more for many axes)


def read_npz(path: Path, members: dict[str, tuple[tuple[int, ...], str, int]]) -> dict[str, np.ndarray]:
    """The arrays of the .npz `path` if it holds exactly `members` (name -> (shape, dtype kind, largest
    item size in bytes)); ValueError saying what is wrong otherwise. Each member's declared size and
    .npy header are checked before it is read, so a huge or lying file is refused, not decompressed."""
    try:
        with zipfile.ZipFile(path) as archive:
            infos = archive.infolist()
            names = sorted(info.filename for info in infos)
            wanted = sorted(f"{name}.npy" for name in members)
            if names != wanted:
                raise ValueError(f"it holds {names}, not {wanted}")
            for info in infos:
                _check_member(archive, info, *members[info.filename[: -len(".npy")]])
            out = {}
            for info in infos:
                with archive.open(info) as f:
                    out[info.filename[: -len(".npy")]] = np.lib.format.read_array(f, allow_pickle=False)
            return out
    except ValueError:
        raise
    except Exception as error:  # anything a damaged zip or .npy raises (BadZipFile, zlib.error, EOFError, ...)
        raise ValueError(f"not a readable npz: {type(error).__name__}: {error}") from None


def _check_member(archive: zipfile.ZipFile, info: zipfile.ZipInfo, shape: tuple, kind: str, itemsize: int) -> None:
    """Refuse a member whose declared size, or whose .npy header, is not that of a `shape` array of
    `kind` with items of at most `itemsize` bytes (what numpy would allocate is read from the header)."""
    name = info.filename
    if info.file_size > NPY_HEADER_MAX + math.prod(shape) * itemsize:
        raise ValueError(f"{name} declares {info.file_size} bytes, more than a {shape} array takes")
    with archive.open(info) as f:
        version = np.lib.format.read_magic(f)
        if version not in ((1, 0), (2, 0)):
            raise ValueError(f"{name} is a .npy of version {version}")
        read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
        stored, _, dtype = read_header(f)
        header = f.tell()
    if stored != shape or dtype.kind != kind or dtype.itemsize > itemsize or dtype.hasobject:
        want = {"f": "float", "U": "text"}.get(kind, kind)
        raise ValueError(f"{name} is a {dtype} array of shape {stored}, not a {want} array of shape {shape}")
    if header + math.prod(shape) * dtype.itemsize != info.file_size:
        raise ValueError(f"{name} declares {info.file_size} bytes, not what its header says")


def no_constant(name: str):
    """json.loads(parse_constant=...): refuse NaN and Infinity, which Python's json reads."""
    raise ValueError(f"it holds {name}")
