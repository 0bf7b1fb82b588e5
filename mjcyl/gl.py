"""Which OpenGL MuJoCo renders offscreen with, and a check that it works before we rely on it.

MuJoCo's Python bindings pick their GL backend from $MUJOCO_GL when `mujoco` is first imported
(and PyOpenGL then binds to that platform for the life of the process), so the choice has to be
made before that import: `mjcyl/__init__.py` calls `choose()` first thing. EGL is the default (on
machines without a GPU it runs through Mesa's software rasterizer); OSMesa is the fallback where
only it is present. A user's own $MUJOCO_GL always wins.
"""

from __future__ import annotations

import ctypes
import os
import platform
import subprocess
import sys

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


class RenderError(RuntimeError):
    """Offscreen rendering is not available here; the message says what to install."""


def choose() -> None:
    """Set $MUJOCO_GL (Linux only, if mujoco is not imported yet): the user's value if its library
    loads, else egl, else osmesa. Where none loads, GL is disabled so that `import mujoco` still
    works (it fails deep inside PyOpenGL otherwise) and check() says what to install."""
    global _unavailable
    if platform.system() != "Linux":
        return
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


def _loadable(library: str) -> bool:
    try:
        ctypes.CDLL(library)
    except OSError:
        return False
    return True
