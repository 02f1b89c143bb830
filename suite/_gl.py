"""Choosing MuJoCo's OpenGL backend before MuJoCo or dm_control is imported."""

import ctypes.util
import os

_DEFAULT_BACKEND = "egl"
# The shared library each headless backend loads, and the Debian packages that provide it.
_LIBRARIES = {"egl": ("EGL", "libegl1 libgl1-mesa-dri"), "osmesa": ("OSMesa", "libosmesa6")}
HELP = ("MUJOCO_GL=egl needs Debian's libegl1 and libgl1-mesa-dri (Mesa's software renderer "
        "works without a GPU); MUJOCO_GL=osmesa needs libosmesa6 (gone from Mesa 25.1 on); "
        "MUJOCO_GL=glfw needs a display")


class RenderingError(RuntimeError):
    """No OpenGL backend can render: the message names MUJOCO_GL, the options and packages."""

    exit_code = 2  # for command lines: a set-up problem, like bad input


def select_backend() -> str:
    """Sets MUJOCO_GL to egl unless the user chose one; raises RenderingError if it is missing."""
    backend = os.environ.setdefault("MUJOCO_GL", _DEFAULT_BACKEND)
    if backend in _LIBRARIES:
        os.environ.setdefault("PYOPENGL_PLATFORM", backend)
        library, packages = _LIBRARIES[backend]
        if ctypes.util.find_library(library) is None:
            raise RenderingError(f"MUJOCO_GL={backend} but lib{library} is not installed "
                                 f"(Debian: apt-get install {packages}). {HELP}")
    return backend
