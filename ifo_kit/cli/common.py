"""What every command shares: the argument types, bad input as one line and exit
code 2 (:class:`UsageError`), ``--debug``, and running a parsed command.
"""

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
    """An ArgumentParser whose errors are one line (raised as :class:`UsageError`)
    instead of a usage block and ``SystemExit``."""

    def error(self, message):
        raise UsageError(f"{message} (see {self.prog} --help)")


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    value = _integer(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def non_negative_int(text: str) -> int:
    """An argparse type: an integer >= 0 (seeds)."""
    value = _integer(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}")
    return value


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None


def positive_float(text: str) -> float:
    """An argparse type: a number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


def env_id(text: str) -> str:
    """An argparse type: a gymnasium id the kit can render and imitate on (the closest
    registered id is suggested for a typo)."""
    from ifo_kit.envs import check_supported_env

    try:
        return check_supported_env(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def folder(text: str) -> str:
    """An argparse type: a folder the kit may write into: an existing writable folder,
    or a path whose nearest existing parent is one. Creates nothing."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a file, not a folder")
    existing = path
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
    """``--seeds`` of ``compare``, ``sweep`` and ``bench learning``: ranges and lists,
    parsed by one function (``compare.parse_seeds``)."""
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


def add_debug_option(parser: argparse.ArgumentParser, default=False) -> None:
    """``--debug``, accepted before and after the command."""
    parser.add_argument("--debug", action="store_true", default=default,
                        help="show the full traceback of an error instead of one line")


def user_errors() -> tuple[type[BaseException], ...]:
    """Errors the kit raises for bad input: printed as one line, exit code 2."""
    from ifo_kit._gl import RenderBackendError
    from ifo_kit.demos import DemoFormatError

    return (UsageError, DemoFormatError, ValueError, FileNotFoundError, IsADirectoryError,
            NotADirectoryError, PermissionError, RenderBackendError)


def run(build_parser, argv: list[str] | None = None) -> int:
    """Parse ``argv`` with the parser ``build_parser()`` makes and run its command; returns
    the exit code (0 ok, 1 a sweep with failed runs, 2 bad input, 130 interrupted)."""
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
