"""`experiments.choose_gl_backend`: which offscreen OpenGL backend the CLIs pick on a headless machine."""
import pytest

from experiments import choose_gl_backend


def _finder(*found):
    return lambda name: f"lib{name}.so" if name in found else None


@pytest.mark.parametrize("found, gpu, expected", [
    (("EGL", "OSMesa"), True, "egl"),     # GPU machine: hardware EGL
    (("EGL", "OSMesa"), False, "osmesa"),  # CPU machine: mesa's software renderer
    (("OSMesa",), True, "osmesa"),
    (("EGL",), False, "egl"),
    ((), True, None),
])
def test_headless_linux_choice(found, gpu, expected):
    env = {}
    assert choose_gl_backend(env, "linux", _finder(*found), lambda: gpu) == expected
    assert env == ({} if expected is None else {"MUJOCO_GL": expected, "PYOPENGL_PLATFORM": expected})


@pytest.mark.parametrize("env, platform", [
    ({"MUJOCO_GL": "glfw"}, "linux"),  # the user's choice is kept
    ({"DISPLAY": ":0"}, "linux"),      # a display: mujoco's default (glfw) works
    ({"WAYLAND_DISPLAY": "wayland-0"}, "linux"),
    ({}, "darwin"),
])
def test_nothing_changes_where_the_user_or_the_platform_decides(env, platform):
    before = dict(env)
    assert choose_gl_backend(env, platform, _finder("EGL", "OSMesa"), lambda: True) is None
    assert env == before


def test_a_set_pyopengl_platform_is_kept():
    env = {"PYOPENGL_PLATFORM": "egl"}
    assert choose_gl_backend(env, "linux", _finder("OSMesa"), lambda: False) == "osmesa"
    assert env == {"MUJOCO_GL": "osmesa", "PYOPENGL_PLATFORM": "egl"}


def test_find_gl_library_falls_back_to_dlopen(monkeypatch):
    """A library that ldconfig's cache misses but dlopen loads (LD_LIBRARY_PATH) is found by its soname."""
    import ctypes
    import ctypes.util

    import experiments

    loaded = []

    def fake_cdll(soname):
        loaded.append(soname)
        if soname != "libEGL.so.1":
            raise OSError(soname)

    monkeypatch.setattr(ctypes.util, "find_library", lambda name: None)
    monkeypatch.setattr(ctypes, "CDLL", fake_cdll)
    assert experiments.find_gl_library("EGL") == "libEGL.so.1"
    assert experiments.find_gl_library("OSMesa") is None
    assert loaded == ["libEGL.so.1", "libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so"]
    monkeypatch.setattr(ctypes.util, "find_library", lambda name: f"lib{name}.so.9")
    assert experiments.find_gl_library("OSMesa") == "libOSMesa.so.9"  # ldconfig's answer first
