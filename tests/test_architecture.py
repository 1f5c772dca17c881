"""The package layers of the README's Architecture section: no package imports one above it
(function-level imports included), so there are no cycles between packages."""

from __future__ import annotations

import ast
from pathlib import Path

import acef

# Bottom to top; a package may import its own layer's packages and the layers below.
LAYERS = [
    {"errors", "robots", "metrics", "processes"},
    {"ik", "control", "leader", "retarget"},
    {"feedback", "devices", "followers"},
    {"teleop", "operator", "inputs", "link"},
    {"sim", "view"},
    {"emulators"},
    {"assembly"},
    {"record"},
    {"learn"},
    {"experiments"},
    {"cli"},
]
RANK = {name: rank for rank, layer in enumerate(LAYERS) for name in layer}
ROOT = Path(acef.__file__).parent


def _package(path: Path) -> str:
    return path.relative_to(ROOT).parts[0].removesuffix(".py")


def _imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = [node.module] if isinstance(node, ast.ImportFrom) and node.module else (
            [a.name for a in node.names] if isinstance(node, ast.Import) else [])
        for name in names:
            parts = name.split(".")
            if parts[0] == "acef" and len(parts) > 1:
                found.add(parts[1])
    return found


def test_every_package_has_a_layer():
    packages = {_package(p) for p in ROOT.rglob("*.py") if p.name != "__init__.py"
                or p.parent != ROOT}
    assert packages <= set(RANK), packages - set(RANK)


def test_no_package_imports_a_package_above_it():
    upward = []
    for path in sorted(ROOT.rglob("*.py")):
        if path.parent == ROOT and path.name == "__init__.py":
            continue
        own = _package(path)
        for dep in _imports(path):
            if dep != own and RANK[dep] > RANK[own]:
                upward.append(f"{path.relative_to(ROOT)} imports acef.{dep}")
    assert not upward, "\n".join(upward)
