"""Which OpenGL MuJoCo renders offscreen with, and a check that it works before we rely on it.

MuJoCo's Python bindings pick their GL backend from $MUJOCO_GL when `mujoco` is first imported
(and PyOpenGL then binds to that platform for the life of the process), so the choice has to be
made before that import: `mjcyl/__init__.py` calls `choose()` first thing. EGL is the default (on
machines without a GPU it runs through Mesa's software rasterizer); OSMesa is the fallback where
only it is present. A user's own $MUJOCO_GL always wins.

Two LLVMs in one process: Mesa's loader opens its driver (swrast_dri.so, llvmpipe) with
RTLD_GLOBAL at the first GL context, which puts the system's libLLVM into the process's global
symbol scope. triton (pulled in with the default CUDA build of torch, and imported by torch's
optimizers, so by every DQN) links its own, newer LLVM statically into libtriton.so and exports
those symbols; loaded after Mesa's, the dynamic linker binds its LLVM references to the first
definition in the global scope, the system's, and its static initializers crash on the other
version's data layout. Loaded before, its references bind to itself at load time (Python opens
extensions with RTLD_NOW, RTLD_LOCAL), and Mesa's LLVM, loaded later, never meets it. So
`choose()` also loads libtriton.so, if triton is installed, before any GL context exists.
"""

from __future__ import annotations

import ctypes
import importlib.util
import os
import platform
import subprocess
import sys
import warnings
from pathlib import Path

CANDIDATES = (
    ("egl", ("libEGL.so.1", "libEGL.so")),
    ("osmesa", ("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so")),
)
INSTALL_HINT = (
    "install Mesa's EGL (Debian/Ubuntu: apt install libegl1 libgl1-mesa-dri) and set MUJOCO_GL=egl, "
    "or OSMesa (apt install libosmesa6) and set MUJOCO_GL=osmesa"
)
PROBE_TIMEOUT = 60.0  # s: a first EGL start through Mesa takes well under a second
_PROBE = """
import mujoco
context = mujoco.GLContext(64, 64)
context.make_current()
mujoco.MjrContext(mujoco.MjModel.from_xml_string("<mujoco/>"), mujoco.mjtFontScale.mjFONTSCALE_100)
print("ok")
"""


_unavailable: str | None = None  # why choose() found no GL, if it did not
_checked: str | None = None  # the backend check() found working
_unavailable_hints: list[str] = []  # said with check()'s error
_llvm_loaded = False  # load_bundled_llvm() has loaded triton's LLVM
LLVM_PROBE = "LLVMContextCreate"  # in every LLVM's C API: found globally, some LLVM is in the global scope


class RenderError(RuntimeError):
    """Offscreen rendering is not available here; the message says what to install."""


def choose() -> None:
    """Set $MUJOCO_GL (Linux only, if mujoco is not imported yet): the user's value if its library
    loads, else egl, else osmesa. Where none loads, GL is disabled so that `import mujoco` still
    works (it fails deep inside PyOpenGL otherwise) and check() says what to install."""
    global _unavailable
    if platform.system() != "Linux":
        return
    load_bundled_llvm()
    if "mujoco" in sys.modules:
        if not os.environ.get("MUJOCO_GL"):
            _hint_late = "mujoco was imported before mjcyl with MUJOCO_GL unset: set MUJOCO_GL=egl"
            _unavailable_hints.append(_hint_late)
        return
    chosen = os.environ.get("MUJOCO_GL", "").lower().strip()
    for name, libraries in CANDIDATES:
        if chosen in ("", name) and any(_loadable(library) for library in libraries):
            os.environ["MUJOCO_GL"] = name
            return
        if chosen == name:
            _unavailable = f"MUJOCO_GL={name} but none of {', '.join(libraries)} loads"
            os.environ["MUJOCO_GL"] = "disable"
            return
    if not chosen:
        looked = ", ".join(library for _, libraries in CANDIDATES for library in libraries)
        _unavailable = f"no OpenGL library for offscreen rendering found (looked for {looked})"
        os.environ["MUJOCO_GL"] = "disable"


def check(timeout: float = PROBE_TIMEOUT) -> str:
    """Create a GL context in a child process first, so a broken or missing GL raises a one-line
    RenderError instead of crashing or hanging this one. Returns the backend; checked once."""
    global _checked
    if _checked is not None:
        return _checked
    if _unavailable is not None:
        raise RenderError(f"{_unavailable}; {INSTALL_HINT}")
    backend = os.environ.get("MUJOCO_GL", "") or "default (glfw)"
    try:
        probe = subprocess.run(
            [sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=timeout, env=os.environ.copy()
        )
    except subprocess.TimeoutExpired:
        raise RenderError(
            f"offscreen OpenGL (MUJOCO_GL={backend}) did not start within {timeout:g} s; {INSTALL_HINT}"
        ) from None
    if probe.returncode != 0 or "ok" not in probe.stdout:
        lines = [line.strip() for line in probe.stderr.splitlines() if line.strip()]
        reason = lines[-1] if lines else f"exit status {probe.returncode}"
        hint = "; ".join([*_unavailable_hints, INSTALL_HINT])
        raise RenderError(f"offscreen OpenGL (MUJOCO_GL={backend}) is not available ({reason}); {hint}")
    _checked = backend
    return backend


def load_bundled_llvm() -> None:
    """Load triton's libtriton.so (its own LLVM) now, before a GL context brings in Mesa's; see the
    module's docstring. Where a foreign LLVM is in the global scope already (GL was started before
    mjcyl was imported), loading triton would crash this process: warn instead."""
    global _llvm_loaded
    if _llvm_loaded or "triton._C.libtriton" in sys.modules:
        return
    try:
        spec = importlib.util.find_spec("triton")
    except (ImportError, ValueError):
        spec = None
    folders = list(spec.submodule_search_locations or []) if spec is not None else []
    libraries = [path for folder in folders for path in sorted((Path(folder) / "_C").glob("libtriton*.so"))]
    if not libraries:
        return
    if _global_symbol(LLVM_PROBE):
        warnings.warn(
            "an LLVM is in this process's global scope already (OpenGL was started before mjcyl was "
            "imported): importing triton, torch's compiler, which torch's optimizers and so every DQN "
            "import, will now crash the process. Import mjcyl before anything renders",
            RuntimeWarning,
            stacklevel=3,
        )
        return
    ctypes.CDLL(str(libraries[0]), mode=os.RTLD_LOCAL)
    _llvm_loaded = True


def _global_symbol(name: str) -> bool:
    """Whether `name` is defined in the process's global symbol scope (dlsym(RTLD_DEFAULT, name))."""
    return hasattr(ctypes.CDLL(None), name)


def _loadable(library: str) -> bool:
    try:
        ctypes.CDLL(library)
    except OSError:
        return False
    return True
