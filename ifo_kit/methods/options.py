"""Typed per-method options: ``ImitationConfig.method_options`` (a dict) -> a dataclass.

A method's options class lists every key it understands, with a docstring line (and
unit) per field. :meth:`MethodOptions.from_dict` refuses a key it does not know, so a
typo such as ``{"tcn_step": 50}`` is an error instead of a silently ignored setting.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import ClassVar


@dataclass
class MethodOptions:
    """Base of the options dataclasses of the methods (see ``tcn.TCNOptions``,
    ``bco.BCOOptions``)."""

    #: keys that change how a run is kept, not what it learns (e.g. checkpoint spacing);
    #: left out of :meth:`departures`
    BOOKKEEPING: ClassVar[tuple[str, ...]] = ()

    @classmethod
    def valid_keys(cls) -> list[str]:
        return [f.name for f in fields(cls)]

    @classmethod
    def from_dict(cls, options: dict | None = None):
        """The options of ``options`` (missing keys keep their defaults).

        Raises:
            ValueError: naming the unknown keys and the valid ones.
        """
        options = dict(options or {})
        unknown = sorted(set(options) - set(cls.valid_keys()))
        if unknown:
            raise ValueError(f"unknown {cls.__name__} key(s) {unknown}; valid keys: "
                             f"{cls.valid_keys()}")
        return cls(**options)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def departures(cls, options: dict | None = None) -> list[str]:
        """The keys of ``options`` whose values differ from the defaults and change what
        the method learns, as ``"key=value"`` in field order, e.g. ``["alpha=0.5"]``.
        Results tables name a run by them (``results.variant_of``)."""
        given, defaults = cls.from_dict(options).to_dict(), cls().to_dict()
        return [f"{key}={_shown(given[key])}" for key in cls.valid_keys()
                if key not in cls.BOOKKEEPING and _plain(given[key]) != _plain(defaults[key])]

    def _require(self, condition: bool, message: str) -> None:
        if not condition:
            raise ValueError(f"{type(self).__name__}: {message}")


def _plain(value):
    """Lists and tuples compare alike (JSON turns tuples into lists)."""
    return list(value) if isinstance(value, (list, tuple)) else value


def _shown(value) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        return "/".join(_shown(v) for v in value)
    return str(value)
