"""Every verb fed the mistakes a newcomer makes: each is one line on stderr naming the
problem, exit 2, never a traceback.

The parser runs in this process (`acef.cli.main.main(argv)`), so most cases cost
milliseconds: a value is refused as the command line is read. The numeric cases are not
listed by hand but found by walking the parser, so an option added later with a bare
`type=float` (which takes nan) fails here. A few cases run `acef` as a user does.
"""

from __future__ import annotations

import argparse
import importlib.util

import h5py
import numpy as np
import pytest
from conftest import acef_cli

from acef.cli.main import build_parser, main

BAD_NUMBERS = ("nan", "inf", "-inf", "-5", "abc", "1e999")
ZERO_IS_BAD = {"--seconds", "--max-seconds", "--horizon", "--rate", "--record-rate",
               "--image-size", "--episodes", "--trials", "--steps", "--demos", "--jobs",
               "--successes", "--threads", "--log-every", "--dead-time-ms", "--align-bound",
               "--eval-episodes", "--eval-every", "--max-steps", "--rounds", "--motors",
               "--baud"}


def _leaves(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()
            ) -> list[tuple[tuple[str, ...], argparse.ArgumentParser]]:
    """(verb path, parser) for every innermost parser: `acef demo`, `acef dataset info`,
    `acef bench ik`, `acef experiment stacking`, ..."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        return [(path, parser)]
    return [leaf for a in subs for name, sub in a.choices.items()
            for leaf in _leaves(sub, (*path, name))]


LEAVES = _leaves(build_parser())


def _numeric_cases() -> list:
    cases = []
    for path, parser in LEAVES:
        for action in parser._actions:
            if not action.option_strings or action.type is None or action.nargs == 0:
                continue
            probe = action.type.__name__ if hasattr(action.type, "__name__") else ""
            if action.type not in (int, float) and probe not in ("int", "float", "parse",
                                                                 "positive"):
                continue  # a path or a name, not a number
            flag = max(action.option_strings, key=len)
            values = BAD_NUMBERS + (("0",) if flag in ZERO_IS_BAD else ())
            cases.extend(pytest.param([*path, flag, value], flag,
                                      id=f"{'-'.join(path)} {flag}={value}")
                         for value in values)
    return cases


def _one_line_error(capsys: pytest.CaptureFixture, argv: list[str]) -> str:
    """Run `acef ARGV` in this process; assert exit 2 and one line on stderr; return it."""
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, (argv, code, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0], (argv, err)
    return lines[0]


def test_every_verb_is_walked():
    verbs = {path[0] for path, _ in LEAVES}
    assert {"demo", "record", "replay", "export", "train", "eval", "teleop", "robot-server",
            "calibrate", "doctor", "emulate", "experiment", "bench", "dataset"} <= verbs
    nested = {" ".join(path) for path, _ in LEAVES if len(path) > 1}
    assert {"dataset info", "dataset view", "experiment stacking", "experiment imitation",
            "experiment report", "bench ik", "bench bus"} <= nested


@pytest.mark.parametrize("argv, flag", _numeric_cases())
def test_a_bad_number_is_refused_as_the_line_is_read(capsys, argv, flag):
    line = _one_line_error(capsys, argv)
    assert flag in line, line


def _choice_cases() -> list:
    return [pytest.param([*path, max(a.option_strings, key=len), "bogus"],
                         id=f"{'-'.join(path)} {a.dest}=bogus")
            for path, parser in LEAVES for a in parser._actions
            if a.choices and not isinstance(a, argparse._SubParsersAction)
            and a.option_strings]


@pytest.mark.parametrize("argv", _choice_cases())
def test_an_unknown_choice_names_the_valid_ones(capsys, argv):
    line = _one_line_error(capsys, argv)
    assert "invalid choice: 'bogus'" in line and "choose from" in line, line


@pytest.mark.parametrize("path", [path for path, _ in LEAVES], ids=" ".join)
def test_another_verbs_flag_is_named_by_this_verb(capsys, path):
    line = _one_line_error(capsys, [*path, "--no-such-flag"])
    assert line.startswith(f"acef {' '.join(path)}: error: "), line
    assert "unrecognized arguments: --no-such-flag" in line or "required" in line, line


@pytest.fixture(scope="module")
def places(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """A file, a folder, a dataset with two episodes (seeds 0, 1), a truncated copy of an
    HDF5 dataset and a file that is no checkpoint."""
    from acef.record.hdf5 import DatasetWriter

    root = tmp_path_factory.mktemp("bad_input")
    (root / "file.txt").write_text("not a folder")
    (root / "folder").mkdir()
    with DatasetWriter(root / "data", {"env_name": "lift", "env_kwargs": {"record_hz": 20}},
                       "<mujoco/>") as writer:
        for seed in (0, 1):
            writer.begin_episode({"seed": seed, "task": "lift"})
            writer.add_frame({"obs/x": np.zeros(3)})
            writer.end_episode(True)
    whole = root / "whole" / "demos.hdf5"
    whole.parent.mkdir()
    with h5py.File(whole, "w") as f:
        f.create_group("data").create_dataset("x", data=np.arange(4096.0))
    (root / "cut").mkdir()
    (root / "cut" / "demos.hdf5").write_bytes(whole.read_bytes()[:3000])  # a broken copy
    (root / "policy.pt").write_bytes(b"PK\x03\x04 not torch")
    return {"file": str(root / "file.txt"), "folder": str(root / "folder"),
            "data": str(root / "data"), "cut": str(root / "cut"),
            "ckpt": str(root / "policy.pt"), "nowhere": str(root / "nowhere")}


# (argv with {placeholders}, what the line must say)
RUN_CASES = [
    (["dataset", "info", "{cut}"], "not a readable HDF5 dataset"),
    (["dataset", "info", "{nowhere}"], "no dataset at"),
    (["dataset", "info", "{file}"], "no dataset at"),
    (["dataset", "view", "{folder}"], "no dataset at"),
    (["replay", "{cut}", "--episode", "0"], "copy the whole dataset folder"),
    (["replay", "{data}", "--episode", "0", "--render", "{folder}"], "is a folder"),
    (["dataset", "view", "{data}", "--out", "{folder}"], "is a folder"),
    (["export", "lerobot", "{data}", "--to", "{folder}"], "add --overwrite"),
    (["export", "lerobot", "{data}", "--to", "{file}"], "is a file, not a folder"),
    (["export", "lerobot", "{data}", "--to", "{data}", "--overwrite"], "export to another"),
    (["train", "{nowhere}"], "no dataset at"),
    (["train", "{data}", "--out", "{folder}"], "is a folder"),
    (["eval", "{nowhere}"], "no file"),
    (["eval", "{folder}"], "is a folder, not a file"),
    (["record", "--out", "{file}"], "is a file, not a folder"),
    (["record", "--out", "{data}"], "--resume"),
    (["record", "--out", "{data}", "--resume", "--seed", "1"], "continue at 2"),
    (["record", "--out", "{folder}", "--resume"], "no episodes at"),
    (["record", "--out", "{folder}", "--rate", "50"], "--record-rate 50"),
    (["record", "--out", "{folder}", "--task", "lift", "--task-option", "a=1"],
     "leave it out"),
    (["record", "--out", "{folder}", "--input", "keyboard", "--task", "box_dragging",
      "--task-option", "bogus=1"], "no option 'bogus'"),
    (["record", "--out", "{folder}", "--image-size", "0"], "--image-size"),
    (["record", "--out", "{folder}", "--image-size", "4000"], "--image-size"),
    (["record", "--out", "{folder}", "--leader", "{nowhere}"], "does not exist"),
    (["demo", "--out", "{file}"], "is a file, not a folder"),
    (["teleop", "--rate", "7"], "leave out --rate"),
    (["teleop", "--leader", "{nowhere}"], "does not exist"),
    (["teleop", "--input", "keyboard", "--task", "box_dragging", "--task-option",
      "bogus=1"], "no option 'bogus'"),
    (["teleop", "--input", "keyboard", "--task", "box_dragging", "--task-option",
      "lights_on=maybe"], "wants a value like true"),
    (["teleop", "--input", "keyboard", "--task-option", "lights_on=false"], "add --task"),
    (["teleop", "--input", "keyboard", "--task", "lift", "--task-option", "nokey"],
     "KEY=VALUE"),
    (["experiment", "stacking", "--results", "{file}"], "is a file, not a folder"),
    (["experiment", "report", "--results", "{nowhere}"], "no experiment results"),
    (["experiment", "report", "--results", "{folder}", "--readme", "{folder}"],
     "is a folder, not a file"),
    (["experiment", "imitation", "--tasks", "lift,fly"], "no Table III task"),
    (["experiment", "ablation", "--jobs", "2"], "unrecognized arguments: --jobs"),
    (["calibrate", "leader", "--port", "{nowhere}", "--out", "{folder}"], "is a folder"),
]


@pytest.mark.parametrize("argv, says", RUN_CASES, ids=[" ".join(a) for a, _ in RUN_CASES])
def test_a_wrong_path_or_setting_is_one_line_before_anything_runs(capsys, places, argv,
                                                                   says):
    line = _one_line_error(capsys, [a.format(**places) for a in argv])
    assert says in line, line


torch_cases = pytest.mark.skipif(importlib.util.find_spec("torch") is None,
                                 reason="needs the learn extra (torch)")


@torch_cases
def test_a_file_that_is_no_checkpoint_is_named(capsys, places):
    line = _one_line_error(capsys, ["eval", places["ckpt"]])
    assert "is not an acef checkpoint" in line and "acef train" in line, line


@torch_cases
def test_a_device_torch_cannot_use_is_refused_before_training(capsys, places):
    import torch

    if torch.cuda.is_available():
        pytest.skip("this machine has a CUDA GPU")
    line = _one_line_error(capsys, ["train", places["data"], "--device", "cuda"])
    assert "sees no CUDA GPU" in line and "--device cpu" in line, line


@pytest.mark.parametrize("argv, says", [
    (["demo", "--seconds", "nan"], "argument --seconds"),
    (["teleop", "--rate", "7", "--seconds", "1"], "leave out --rate"),
    (["dataset", "info", "/nonexistent/data"], "no dataset at"),
])
def test_as_a_user_runs_it(argv, says):
    run = acef_cli(*argv, timeout=120)
    assert run.returncode == 2, run.stderr
    assert "Traceback" not in run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and says in lines[0], run.stderr


@pytest.mark.parametrize("path", [p for p, _ in LEAVES if p[:1] == ("bench",)
                                  and any("--seconds" in a.option_strings
                                          for a in dict(LEAVES)[p]._actions)], ids=" ".join)
def test_a_bench_too_short_to_time_is_refused(capsys, path):
    line = _one_line_error(capsys, [*path, "--seconds", "0.0001"])
    assert "--seconds" in line and "at least 0.1 s" in line, line
