"""Command-line entry points: run, transfer, expert, demos, table2, table4, sweep, bench, traces, plots.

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


# The sonames PyOpenGL's loader tries (it dlopens them, so LD_LIBRARY_PATH counts).
_SONAMES = {"EGL": ("libEGL.so.1", "libEGL.so"), "OSMesa": ("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so")}


def find_gl_library(name: str) -> str | None:
    """`ctypes.util.find_library(name)`, else the first of PyOpenGL's sonames for it that dlopen
    loads. find_library reads only ldconfig's cache, which misses libraries on LD_LIBRARY_PATH,
    e.g. the NVIDIA driver's libEGL mounted into a container."""
    found = ctypes.util.find_library(name)
    if found is not None:
        return found
    for soname in _SONAMES.get(name, ()):
        try:
            ctypes.CDLL(soname)
        except OSError:
            continue
        return soname
    return None


def choose_gl_backend(environ=os.environ, platform: str = sys.platform, find_library=find_gl_library,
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
