"""ifo-kit: imitation learning from video, leveraging proprioception (Torabi, Warnell,
Stone, IJCAI 2019). The public API, each name loaded on first use::

    from ifo_kit import (make_env, load_expert, load_imitator, record_demos, load_demos,
                         train_imitator, ImitationConfig, DiscriminatorConfig, METHODS)
"""

from __future__ import annotations

import importlib

from ifo_kit import _gl  # noqa: F401  (must run before mujoco is imported)

#: public name -> the module that defines it
_EXPORTS = {
    "DOMAINS": "ifo_kit.domains",
    "PAPER_DOMAINS": "ifo_kit.domains",
    "CameraSpec": "ifo_kit.domains",
    "get_spec": "ifo_kit.domains",
    "frame_stacks": "ifo_kit.envs",
    "make_env": "ifo_kit.envs",
    "evaluate": "ifo_kit.evaluation",
    "normalized_score": "ifo_kit.evaluation",
    "Expert": "ifo_kit.experts",
    "load_expert": "ifo_kit.experts",
    "train_expert": "ifo_kit.experts",
    "load_imitator": "ifo_kit.imitators",
    "DemoSet": "ifo_kit.demos",
    "DemoFormatError": "ifo_kit.demos",
    "record_demos": "ifo_kit.demos",
    "load_demos": "ifo_kit.demos",
    "DiscriminatorConfig": "ifo_kit.discriminator",
    "ImitationConfig": "ifo_kit.train",
    "train_imitator": "ifo_kit.train",
    "METHODS": "ifo_kit.methods",
    "RenderBackendError": "ifo_kit._gl",
}

__all__ = sorted(_EXPORTS)

__version__ = "0.1.0"


def __getattr__(name: str):
    """Load a public name (or a submodule, ``ifo_kit.envs``) on first use."""
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value  # later lookups skip this function
        return value
    try:
        return importlib.import_module(f"{__name__}.{name}")
    except ModuleNotFoundError as exc:
        if exc.name != f"{__name__}.{name}":
            raise
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
