"""Typed per-method options: ``ImitationConfig.method_options`` (a dict) -> a dataclass
whose :meth:`~MethodOptions.from_dict` refuses unknown keys (a typo is an error)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import ClassVar


@dataclass
class MethodOptions:
    """Base of the methods' options dataclasses (``tcn.TCNOptions``, ``bco.BCOOptions``)."""

    #: keys that change how a run is kept, not what it learns (not in :meth:`departures`)
    BOOKKEEPING: ClassVar[tuple[str, ...]] = ()

    @classmethod
    def valid_keys(cls) -> list[str]:
        return [f.name for f in fields(cls)]

    @classmethod
    def from_dict(cls, options: dict | None = None):
        """The options of ``options`` (missing keys keep their defaults); ValueError
        naming unknown keys."""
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
        """``"key=value"`` for the keys of ``options`` that differ from the defaults and
        change what the method learns, in field order (a run's variant)."""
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
