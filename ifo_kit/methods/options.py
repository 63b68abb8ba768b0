"""Typed per-method options: ``ImitationConfig.method_options`` (a dict) -> a dataclass.

A method's options class lists every key it understands, with a docstring line (and
unit) per field. :meth:`MethodOptions.from_dict` refuses a key it does not know, so a
typo such as ``{"tcn_step": 50}`` is an error instead of a silently ignored setting.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields


@dataclass
class MethodOptions:
    """Base of the options dataclasses of the methods (see ``tcn.TCNOptions``,
    ``bco.BCOOptions``)."""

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

    def _require(self, condition: bool, message: str) -> None:
        if not condition:
            raise ValueError(f"{type(self).__name__}: {message}")
