"""A controller by what the command line calls it: one of ours by name (mjcyl.controller_names.OURS), or
anyone's by import path, `package.module:factory` or `path/to/file.py:factory`. A factory is called
with the Design (what the controller's designer knows) and returns a Controller; the module it comes
from is imported, and so runs: name only code you trust, as with any Python you run.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import importlib.util
import sys
from collections.abc import Callable
from pathlib import Path

from mjcyl.control import NATIVE_ACTION_TYPE, make_controller
from mjcyl.control.base import Controller, Design
from mjcyl.controller_names import is_import_path

Factory = Callable[[Design], Controller]


def native_action_type(spec: str) -> str:
    """The action type a controller plays unless told otherwise: ours their own, anyone's torques."""
    return NATIVE_ACTION_TYPE.get(spec, "continuous")


def load_factory(spec: str) -> Factory:
    """The factory `spec` names: MODULE:NAME, MODULE a dotted module on the path or a .py file. A
    ValueError in one line where it cannot be had (the module's own errors raised from it)."""
    module_name, _, name = spec.rpartition(":")
    if not module_name or not name.isidentifier():
        raise ValueError(f"--controller {spec!r}: give MODULE:FACTORY (a module or a .py file, and a name in it)")
    if module_name.endswith(".py"):
        path = Path(module_name).expanduser().resolve()
        if not path.is_file():
            raise ValueError(f"--controller {spec!r}: no file {str(path)!r}")
        key = "mjcyl_controller_" + hashlib.sha256(str(path).encode()).hexdigest()[:16]  # one module per file
        module = sys.modules.get(key)
        if module is None:
            found = importlib.util.spec_from_file_location(key, path)
            if found is None or found.loader is None:
                raise ValueError(f"--controller {spec!r}: {str(path)!r} cannot be imported")
            module = importlib.util.module_from_spec(found)
            sys.modules[key] = module
            try:
                found.loader.exec_module(module)
            except BaseException:
                del sys.modules[key]
                raise
    else:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as error:
            raise ValueError(f"--controller {spec!r}: no module {error.name!r} on the path") from None
    factory = getattr(module, name, None)
    if not callable(factory):
        raise ValueError(f"--controller {spec!r}: {module_name} has no callable {name!r}")
    return factory


def resolve(
    spec: str, policy: str | Path | None = None, progress: bool = True, trust_policy: bool = False, levels: int = 3
) -> Factory:
    """The factory `spec` names: one of ours, with make_controller's options, or anyone's by import path
    (load_factory), which takes none of them."""
    if not is_import_path(spec):  # an unknown name: make_controller says so when the factory is called
        return functools.partial(
            make_controller, spec, policy=policy, progress=progress, trust_policy=trust_policy, levels=levels
        )
    if policy is not None or trust_policy or levels != 3:
        raise ValueError(f"--controller {spec!r}: a policy and levels are for our controllers, not a factory")
    return load_factory(spec)


def build(factory: Factory, design: Design) -> Controller:
    """The factory's controller for `design`, checked to be one of the protocol, of its action type; what
    the factory raises comes as a ValueError saying so."""
    try:
        controller = factory(design)
    except (ValueError, FileNotFoundError):  # what is wrong with the request, said by the factory (ours say so)
        raise
    except Exception as error:  # a factory's own failure: one line that names it
        raise ValueError(f"the controller's factory raised {type(error).__name__}: {error}") from error
    if not isinstance(controller, Controller):
        raise ValueError(
            f"the factory gave {controller!r:.60} ({type(controller).__name__}), not an mjcyl.control.Controller"
        )
    if controller.action_type != design.action_type:
        raise ValueError(f"the factory gave a {controller.action_type} controller for {design.action_type} actions")
    return controller
