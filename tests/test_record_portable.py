"""A dataset replays on another machine: its stored model names asset files relative to the
packages they come from, never by a path into this virtualenv or the folder it was written in;
older datasets with absolute paths are re-rooted, or refused in one line."""

from __future__ import annotations

import json
import re
import shutil
import sys
from pathlib import Path

import h5py
from conftest import acef_cli

from acef.robots.model import robosuite_assets


def _model_files(folder: Path) -> dict[Path, str]:
    """Each episode file's stored model text, read as any HDF5 tool reads it."""
    texts = {}
    for path in sorted((folder / "demos.episodes").glob("demo_*.hdf5")):
        with h5py.File(path, "r") as f:
            for name, demo in f["data"].items():
                texts[path] = demo.attrs["model_file"]
                assert name == path.stem
    return texts


def _rewrite(folder: Path, change) -> None:
    for path, text in _model_files(folder).items():
        with h5py.File(path, "r+") as f:
            f["data"][path.stem].attrs["model_file"] = change(text)


def _replay(folder: Path) -> dict:
    run = acef_cli("replay", str(folder), "--episode", "0")
    assert run.returncode == 0, run.stderr[-3000:]
    return json.loads(run.stdout)


def test_the_stored_model_has_no_path_of_this_machine(lift_recording, tmp_path):
    recorded, _ = lift_recording
    texts = _model_files(recorded)
    assert texts
    for text in texts.values():
        files = re.findall(r'\sfile="([^"]*)"', text)
        assert files, "the model names no asset files: the check would pass vacuously"
        assert all(f.startswith(("robosuite:", "acef:")) for f in files), files[:3]
        for local in (sys.prefix, str(robosuite_assets()), str(recorded.parent), "/tmp/"):
            assert local not in text
    moved = tmp_path / "elsewhere" / "copy"
    shutil.copytree(recorded, moved)
    assert _replay(moved)["max_state_error_m"] < 1e-9


def test_older_absolute_paths_are_re_rooted_or_refused_in_one_line(lift_recording, tmp_path):
    recorded, _ = lift_recording
    old = tmp_path / "old"
    shutil.copytree(recorded, old)
    gone_venv = "/gone/venv/lib/python3.11/site-packages/robosuite/models/assets/"
    _rewrite(old, lambda t: t.replace('file="robosuite:', f'file="{gone_venv}'))
    assert gone_venv in next(iter(_model_files(old).values()))
    assert _replay(old)["max_state_error_m"] < 1e-9

    _rewrite(old, lambda t: t.replace(gone_venv, "/gone/meshes/"))
    run = acef_cli("replay", str(old), "--episode", "0")
    assert run.returncode == 2
    assert "Traceback" not in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1
    assert "/gone/meshes/" in run.stderr and "re-record" in run.stderr
