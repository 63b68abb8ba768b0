"""What every command shares: the argument types, bad input as one line and exit code 2
(:class:`UsageError`), ``--debug``, and running a parsed command."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

#: exit code of bad input (as argparse's own)
EXIT_USAGE = 2


class UsageError(ValueError):
    """Bad command-line input; printed as ``error: <message>``, exit code 2."""


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (a :class:`UsageError`)."""

    def error(self, message):
        raise UsageError(f"{message} (see {self.prog} --help)")


def _number(kind, text: str, ok, need: str):
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {'an integer' if kind is int else 'a number'}"
                                         f", got {text!r}") from None
    if not ok(value):
        raise argparse.ArgumentTypeError(f"must be {need}, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    return _number(int, text, lambda v: v >= 1, "a positive integer")


def non_negative_int(text: str) -> int:
    """An argparse type: an integer >= 0 (seeds)."""
    return _number(int, text, lambda v: v >= 0, "an integer >= 0")


def positive_float(text: str) -> float:
    """An argparse type: a number > 0."""
    return _number(float, text, lambda v: v > 0, "> 0")


def env_id(text: str) -> str:
    """An argparse type: a gymnasium id the kit can render and imitate on (a typo gets the
    closest registered id suggested)."""
    from ifo_kit.envs import check_supported_env

    try:
        return check_supported_env(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def folder(text: str) -> str:
    """An argparse type: a folder the kit may write into (an existing writable folder, or
    a path whose nearest existing parent is one). Creates nothing."""
    path = existing = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a file, not a folder")
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is inside {str(existing)!r}, a file")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"{str(existing)!r} is not writable"
                                         + ("" if existing == path else f" (to create {text!r})"))
    return text


def table(text: str) -> str:
    """An argparse type: a results table (CSV file) the kit may create or append to."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a folder; name the CSV file inside it")
    if path.exists() and not os.access(path, os.W_OK):
        raise argparse.ArgumentTypeError(f"{text!r} is not writable")
    folder(str(path.parent))
    return text


def seeds(specs: list[str]) -> list[int]:
    """``--seeds`` (ranges and lists) parsed by ``compare.parse_seeds``."""
    from ifo_kit.compare import parse_seeds

    try:
        return parse_seeds(specs)
    except ValueError as exc:
        raise UsageError(f"argument --seeds: {exc}") from None


def check_folder(option: str, path: str) -> None:
    """:func:`folder`'s check for an option only some uses of a command write to."""
    try:
        folder(path)
    except argparse.ArgumentTypeError as exc:
        raise UsageError(f"argument {option}: {exc}") from None


def profiles() -> tuple[str, ...]:
    from ifo_kit.domains import PROFILES

    return PROFILES


#: options several commands share: name -> add_argument keywords
SHARED = {
    "--no-progress": {"action": "store_true", "help": "hide the progress bar"},
    "--json": {"action": "store_true", "help": "print one JSON object"},
    "--csv": {"default": None, "help": "also write the table to this CSV file"},
    "--threads": {"type": positive_int, "default": 1, "help": "torch CPU threads (default 1)"},
    "--debug": {"action": "store_true", "default": False,
                "help": "show the full traceback of an error instead of one line"},
}


def shared(p, *names: str, **changes) -> None:
    """Add the :data:`SHARED` options ``names`` to parser ``p`` (``changes`` override
    their keywords, e.g. ``help=``)."""
    for name in names:
        p.add_argument(name, **{**SHARED[name], **changes})


def user_errors() -> tuple[type[BaseException], ...]:
    """Errors the kit raises for bad input: printed as one line, exit code 2."""
    from ifo_kit._gl import RenderBackendError
    from ifo_kit.demos import DemoFormatError

    return (UsageError, DemoFormatError, ValueError, FileNotFoundError, IsADirectoryError,
            NotADirectoryError, PermissionError, RenderBackendError)


def run(build_parser, argv: list[str] | None = None) -> int:
    """Parse ``argv`` with ``build_parser()`` and run its command; returns the exit code
    (0 ok, 1 a sweep with failed runs, 2 bad input, 130 interrupted)."""
    try:
        args = build_parser().parse_args(argv)
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    try:
        return args.func(args)
    except user_errors() as exc:
        if args.debug:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        if args.debug:
            raise
        print("interrupted (rerun the same command to resume)", file=sys.stderr)
        return 130
