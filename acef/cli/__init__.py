"""The `acef` command line: one module per verb group, each a thin layer over the library."""

import os

# mujoco picks its GL backend when it is first imported, and the verb modules import it: set
# off-screen rendering (unless the user chose a backend) before any of them loads
os.environ.setdefault("MUJOCO_GL", "egl")

from acef.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
