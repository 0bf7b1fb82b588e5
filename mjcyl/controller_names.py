"""What a controller is called where a command takes one: ours by name, anyone's by import path
(MODULE:FACTORY, MODULE a dotted module or a .py file). Strings only, so the command line and the
studies' file names need no import of the controllers (mjcyl.control.factory makes them).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

OURS = ("su", "dp", "mpc", "tvlqr", "dqn", "sac", "td3", "ppo", "bench")


def is_import_path(spec: str) -> bool:
    """Whether `spec` names a factory by import path (MODULE:NAME) rather than one of ours."""
    return ":" in spec


def is_valid(spec: str) -> bool:
    """One of ours, or MODULE:NAME with NAME an identifier."""
    module, _, name = spec.rpartition(":")
    return spec in OURS or (bool(module) and name.isidentifier())


def label(spec: str) -> str:
    """How a header names it: ours in capitals ("DQN"), anyone's as MODULE:FACTORY (a file by its name)."""
    if not is_import_path(spec):
        return spec.upper()
    module, _, name = spec.rpartition(":")
    return f"{Path(module).name if module.endswith('.py') else module}:{name}"


def file_stem(spec: str) -> str:
    """It in a file's name: ours by name, anyone's as MODULE-FACTORY (a file by its stem)."""
    if not is_import_path(spec):
        return spec
    module, _, name = spec.rpartition(":")
    return f"{Path(module).stem if module.endswith('.py') else module}-{name}"


def absolute(spec: str) -> str:
    """The spec with a .py file's path made absolute, so that it names the same file from any folder."""
    module, _, name = spec.rpartition(":")
    if is_import_path(spec) and module.endswith(".py"):
        return f"{Path(module).expanduser().resolve()}:{name}"
    return spec


def source_sha256(spec: str) -> str | None:
    """The digest of a .py file's bytes (None for ours and for a module by name), so that a study
    plays an edited controller's cases again."""
    module = spec.rpartition(":")[0]
    if not (is_import_path(spec) and module.endswith(".py")):
        return None
    return hashlib.sha256(Path(module).expanduser().read_bytes()).hexdigest()
