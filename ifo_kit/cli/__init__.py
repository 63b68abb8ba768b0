"""Command line: ``python -m ifo_kit COMMAND ...`` (``--help`` on each command).

Bad input (an unknown env id, ``--demos 0``, a ``--out`` that is a file, a corrupt demo
file, ...) is answered with one line, ``error: <what is wrong>``, and exit code 2; add
``--debug`` (before or after the command) for the full traceback. Anything unexpected
still prints its traceback.

One word per idea: ``--env`` names the domain(s) everywhere, ``--out`` the run folder of
``train``, ``compare`` and ``sweep``; older spellings (``--envs``, ``--domains``,
``--runs``) are kept as aliases.
"""

from __future__ import annotations

import argparse

from ifo_kit.cli import common
from ifo_kit.cli.bench import add_bench
from ifo_kit.cli.experts import add_expert, add_references
from ifo_kit.cli.grid import add_compare, add_sweep
from ifo_kit.cli.lessons import add_pipeline, add_site
from ifo_kit.cli.research import add_curve, add_grid_worker, add_probe, add_report
from ifo_kit.cli.train import add_evaluate, add_train

#: each command's parser, in the order ``--help`` lists them
SUBCOMMANDS = (add_expert, add_bench, add_references, add_train, add_evaluate,
               add_curve, add_probe, add_compare, add_sweep, add_grid_worker, add_pipeline,
               add_report, add_site)


def build_parser() -> argparse.ArgumentParser:
    parser = common.Parser(prog="python -m ifo_kit", description=__doc__.replace("``", ""),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
    common.shared(parser, "--debug")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in SUBCOMMANDS:
        add(sub)
    for command in sub.choices.values():  # --debug after the command too
        common.shared(command, "--debug", default=argparse.SUPPRESS)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command; returns the exit code (0 ok, 1 a sweep with failed runs, 2 bad
    input, 130 interrupted)."""
    return common.run(build_parser, argv)
