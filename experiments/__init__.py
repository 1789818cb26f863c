"""Command-line entry points: run, transfer, expert, demos, table2, sweep, bench, plots.

Importing this package picks an offscreen OpenGL backend for mujoco's renderer on a headless
Linux machine (`choose_gl_backend`), before any entry point imports mujoco, so that frame strips
and videos render without the user setting MUJOCO_GL. A MUJOCO_GL that is already set is kept.
"""
from __future__ import annotations

import ctypes.util
import os
import sys


def _has_nvidia_gpu() -> bool:
    return os.path.exists("/proc/driver/nvidia/version") or os.path.exists("/dev/nvidia0")


def choose_gl_backend(environ=os.environ, platform: str = sys.platform, find_library=ctypes.util.find_library,
                      has_gpu=_has_nvidia_gpu):
    """Set MUJOCO_GL and PYOPENGL_PLATFORM in `environ` for a headless Linux machine; returns the
    backend chosen, or None where nothing was changed.

    Nothing changes where MUJOCO_GL is set, off Linux, or with a display (DISPLAY or
    WAYLAND_DISPLAY). Otherwise: egl on a machine with an NVIDIA GPU and libEGL, else osmesa where
    libOSMesa is found (Debian's libosmesa6, which `make install` installs), else egl where libEGL
    is found, else None (rendering then fails, and the run skips its figures with a warning).
    """
    if environ.get("MUJOCO_GL") or not platform.startswith("linux"):
        return None
    if environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"):
        return None
    egl, osmesa = find_library("EGL") is not None, find_library("OSMesa") is not None
    if egl and has_gpu():
        backend = "egl"
    elif osmesa:
        backend = "osmesa"
    elif egl:
        backend = "egl"
    else:
        return None
    environ["MUJOCO_GL"] = backend
    environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend


if "mujoco" not in sys.modules:  # mujoco reads MUJOCO_GL once, when it is first imported
    choose_gl_backend()
