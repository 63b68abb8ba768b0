"""Choose a headless OpenGL backend for MuJoCo *before* ``mujoco`` is imported (MuJoCo
reads ``MUJOCO_GL`` once; ``ifo_kit/__init__.py`` imports this first): the user's own
``MUJOCO_GL``, else EGL, else OSMesa. ``LP_NUM_THREADS=0`` keeps llvmpipe from spawning
render threads (``docs/implementation_notes.md``).
"""

from __future__ import annotations

import ctypes.util
import os

#: what to install, per backend, on Debian/Ubuntu
INSTALL_HINT = (
    "No headless OpenGL backend for MuJoCo was found. On Debian/Ubuntu install one of:\n"
    "  apt-get install libegl1 libgl1 libgles2 libegl-mesa0   # EGL (MUJOCO_GL=egl, preferred)\n"
    "  apt-get install libosmesa6                               # OSMesa (MUJOCO_GL=osmesa)\n"
    "then rerun, or set MUJOCO_GL yourself to a backend that works on this machine."
)


def _has_library(name: str) -> bool:
    return ctypes.util.find_library(name) is not None


def choose_backend() -> str:
    """Set ``MUJOCO_GL`` (and ``PYOPENGL_PLATFORM``) if unset; return the backend chosen.
    Never raises: a missing backend is reported at the first render."""
    os.environ.setdefault("LP_NUM_THREADS", "0")
    backend = os.environ.get("MUJOCO_GL")
    if not backend:
        if _has_library("EGL"):
            backend = "egl"
        elif _has_library("OSMesa"):
            backend = "osmesa"
        else:
            backend = "egl"  # will fail at first render, with INSTALL_HINT
        os.environ["MUJOCO_GL"] = backend
    if backend in ("egl", "osmesa"):
        os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend


class RenderBackendError(RuntimeError):
    """Raised when no OpenGL backend can create a MuJoCo rendering context."""


def ensure_backend_works(exc: BaseException) -> RenderBackendError:
    """Wrap a context-creation failure into an error that says what to install."""
    return RenderBackendError(
        f"MuJoCo could not create an OpenGL context with MUJOCO_GL="
        f"{os.environ.get('MUJOCO_GL')!r} ({type(exc).__name__}: {exc}).\n{INSTALL_HINT}"
    )


BACKEND = choose_backend()
