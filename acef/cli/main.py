"""`acef`: the parser, assembled from the verb groups, and the one place errors are printed.

A problem the user can fix (`acef.errors.AcefError`: bad input, a missing port, a fault that
stopped the loop), an unreadable path and a bad command line (a value checked by its option's
`type` as the line is read) print one line and exit 2; Ctrl-C exits 130; anything else is a
bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from collections.abc import Callable, Sequence
from typing import NoReturn

from acef.cli import (
    bench,
    data,
    demo,
    emulate,
    experiment,
    hardware,
    learn,
    link,
    robots,
    teleop,
)
from acef.errors import AcefError

VERB_GROUPS = (robots, demo, data, learn, teleop, link, hardware, emulate, experiment, bench)


class Parser(argparse.ArgumentParser):
    """argparse with its errors on one line (what is wrong, and where the help is) instead
    of the usage block; every verb's subparser is one too."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="acef",
        description="ACE-F: cross-embodiment teleoperation with sensorless force feedback.",
    )
    verbs = parser.add_subparsers(dest="verb", required=True, metavar="VERB")
    for group in VERB_GROUPS:
        group.register(verbs)
    return parser


def _verb_parser(parser: argparse.ArgumentParser, args: argparse.Namespace
                 ) -> argparse.ArgumentParser:
    """The innermost parser the command line chose (`acef dataset info`): an unknown flag is
    reported by the verb it was given to, with that verb's help."""
    while True:
        chosen = [a.choices[getattr(args, a.dest)] for a in parser._actions
                  if isinstance(a, argparse._SubParsersAction) and getattr(args, a.dest, None)
                  in a.choices]
        if not chosen:
            return parser
        parser = chosen[0]


def _one_line_warning(message: Warning | str, category: type[Warning], filename: str,
                      lineno: int, line: str | None = None) -> str:
    """Warnings for the user (a slow USB adapter accepted) as one line, not a source dump."""
    return f"acef: warning: {message}\n"


def main(argv: Sequence[str] | None = None) -> int:
    warnings.formatwarning = _one_line_warning
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        _verb_parser(parser, args).error(f"unrecognized arguments: {' '.join(unknown)}")
    return run_verb(args.run, args)


def run_verb(run: Callable[[argparse.Namespace], int], args: argparse.Namespace) -> int:
    """Run a verb: what the user can fix is one line on stderr and exit 2; a bug propagates
    with its traceback."""
    try:
        return run(args)
    except (AcefError, FileNotFoundError, IsADirectoryError, NotADirectoryError,
            PermissionError) as exc:
        print(f"acef: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("acef: stopped by Ctrl-C", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `acef dataset info DIR | head`: the reader has what it wanted
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
