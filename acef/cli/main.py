"""`acef`: the parser, assembled from the verb groups, and the one place errors are printed.

A problem the user can fix (`acef.errors.AcefError`: bad input, a missing port, a fault that
stopped the loop) and an unreadable path print one line and exit 2; anything else is a bug
and keeps its traceback.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Callable, Sequence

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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="acef",
        description="ACE-F: cross-embodiment teleoperation with sensorless force feedback.",
    )
    verbs = parser.add_subparsers(dest="verb", required=True, metavar="VERB")
    for group in VERB_GROUPS:
        group.register(verbs)
    return parser


def _one_line_warning(message: Warning | str, category: type[Warning], filename: str,
                      lineno: int, line: str | None = None) -> str:
    """Warnings for the user (a slow USB adapter accepted) as one line, not a source dump."""
    return f"acef: warning: {message}\n"


def main(argv: Sequence[str] | None = None) -> int:
    warnings.formatwarning = _one_line_warning
    args = build_parser().parse_args(argv)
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
        return 130
