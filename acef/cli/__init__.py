"""The `acef` command line: one module per verb group, each a thin layer over the library."""

from acef.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
