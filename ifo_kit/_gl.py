"""Choose a headless OpenGL backend for MuJoCo *before* ``mujoco`` is imported.

MuJoCo reads ``MUJOCO_GL`` once, when its rendering module first loads, so this module
must run before anything imports ``mujoco`` (``ifo_kit/__init__.py`` imports it first).

Order of preference: the user's own ``MUJOCO_GL``; else EGL (GPU or Mesa's llvmpipe);
else OSMesa. ``LP_NUM_THREADS=0`` keeps llvmpipe from spawning render worker threads,
which at 64x64 cost more in synchronisation than they save
(``docs/implementation_notes.md``).
"""

from __future__ import annotations

import ctypes.util
import os

#: What to install, per backend, on Debian/Ubuntu.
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

    Does not raise: a missing backend is reported by :func:`ensure_backend_works`,
    the first time a frame is actually rendered, so that importing the kit for
    non-rendering work (loading results, plotting) never fails.
    """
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
