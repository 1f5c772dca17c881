"""`acef doctor` checks against emulated motors and IMUs on real pseudo-terminals."""

from __future__ import annotations

import argparse
import ast
import inspect
import itertools
import json
import os
import re
import shlex
from pathlib import Path

import pytest
from conftest import eventually, torque_enables

from acef.devices import doctor
from acef.devices.calibration import LeaderCalibration
from acef.devices.dynamixel.bus import USB_SERIAL_SYSFS_ENV
from acef.emulators.dynamixel import DynamixelEmulator
from acef.emulators.imu import Wt901Emulator
from acef.emulators.leader_plant import LeaderPlant
from acef.leader import LeaderArm


def _by_name(checks: list[doctor.Check]) -> dict[str, doctor.Check]:
    return {c.name: c for c in checks}


def test_doctor_on_an_emulated_leader_reports_motors_and_loop_rate(tmp_path: Path) -> None:
    with DynamixelEmulator((1, 2, 3), LeaderPlant()) as emu:
        checks = doctor.run_doctor(emu.port, render=False, rate_seconds=0.3,
                                   calibration_path=tmp_path / "none.json")
        limp = eventually(lambda: torque_enables(emu) == [0, 0, 0], timeout=0.5)
    c = _by_name(checks)
    for name in ("python", "mujoco", "mink", "dynamixel-sdk"):
        assert c[name].status == "ok", c[name]
    assert c["leader port"].status == "ok"
    assert c["leader latency timer"].status == "ok"  # a pty has none
    motors = c["leader motors"]
    assert motors.status == "ok"
    assert motors.data == {"baud": 4_000_000, "motors": {1: 1020, 2: 1020, 3: 1020}}
    assert "ID 3: model 1020" in motors.detail and "4000000 baud" in motors.detail
    rate = c["leader loop rate"]
    assert rate.status in ("ok", "warn")  # warn only on a starved CI machine
    assert rate.data["loop_hz_median"] > 50 and rate.data["iterations"] > 10
    assert "Hz median" in rate.detail
    assert limp  # the rate test leaves the motors limp
    calib = c["leader calibration"]
    assert calib.status == "warn" and calib.fix == f"acef calibrate leader --port {emu.port}"
    assert doctor.exit_code(checks) == 0
    text = doctor.format_report(checks)
    assert "[ ok ] leader motors:" in text and "fix: acef calibrate leader" in text
    rows = json.loads(doctor.report_json(checks))
    assert {r["name"] for r in rows} == set(c) and all("fix" in r for r in rows)


def test_motors_at_another_baud_rate_are_found_with_a_fix() -> None:
    with DynamixelEmulator((1, 2, 3), baud=1_000_000) as emu:
        c = _by_name(doctor.check_leader(emu.port, rate_seconds=0.1))
    assert c["leader motors"].status == "warn"
    assert c["leader motors"].data["baud"] == 1_000_000
    assert "Baud Rate (address 8)" in c["leader motors"].fix
    assert "leader loop rate" in c


def test_a_slow_latency_timer_fails_with_the_file_to_fix(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    with DynamixelEmulator((1, 2, 3)) as emu:
        timer = tmp_path / os.path.basename(os.path.realpath(emu.port)) / "latency_timer"
        timer.parent.mkdir()
        timer.write_text("16\n")
        monkeypatch.setenv(USB_SERIAL_SYSFS_ENV, str(tmp_path))
        c = _by_name(doctor.check_leader(emu.port, rate_seconds=0.1))
    latency = c["leader latency timer"]
    assert latency.status == "fail" and latency.data == {"latency_ms": 16}
    assert latency.fix.startswith(f"echo 1 | sudo tee {timer} ")
    assert c["leader motors"].status == "ok"  # found despite the slow replies


def test_a_missing_motor_fails_with_a_fix() -> None:
    with DynamixelEmulator((1, 2)) as emu:
        c = _by_name(doctor.check_leader(emu.port, ids=(1, 2, 3), rate_seconds=0.1))
    assert c["leader motors"].status == "fail"
    assert "motor(s) [3] do not answer" in c["leader motors"].detail
    assert "daisy-chain" in c["leader motors"].fix
    assert "leader loop rate" not in c


def test_a_missing_leader_port_fails_with_a_fix() -> None:
    checks = doctor.run_doctor("/dev/ttyUSB_acef_nope", render=False)
    port = _by_name(checks)["leader port"]
    assert port.status == "fail" and "does not exist" in port.detail
    assert "`acef doctor --leader PORT`" in port.fix
    assert "leader motors" not in _by_name(checks)
    assert doctor.exit_code(checks) == 1
    assert "[fail] leader port" in doctor.format_report(checks)


def test_calibration_check(tmp_path: Path) -> None:
    path = LeaderCalibration((1, 2, 3), (0.1, 0.2, 0.3), (1, 1, -1), "acef_leader_3dof",
                             (1020,) * 3, 4_000_000).save(tmp_path / "cal.json")
    assert doctor.check_calibration(path).status == "ok"
    path.write_text("[]")
    bad = doctor.check_calibration(path, "/dev/ttyUSB0")
    assert bad.status == "fail" and bad.fix == "acef calibrate leader --port /dev/ttyUSB0"


def test_packages_missing_fail_with_the_install_command() -> None:
    (check,) = doctor.check_packages(["acef-no-such-package"])
    assert check.status == "fail" and check.fix == "pip install 'acef-no-such-package'"
    (mujoco,) = doctor.check_packages(["mujoco"])
    assert mujoco.status == "ok" and mujoco.data["version"]


def test_a_broken_render_backend_is_reported_with_a_fix(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MUJOCO_GL", "no-such-backend")
    check = doctor.check_render()
    assert check.status == "warn"
    assert "MUJOCO_GL=no-such-backend" in check.detail and "failed" in check.detail
    assert "MUJOCO_GL=egl" in check.fix or "MUJOCO_GL=osmesa" in check.fix
    assert "apt-get install libegl1" in check.fix or "tested here: it works" in check.fix


def test_imu_frames_are_reported() -> None:
    with Wt901Emulator(rate_hz=100.0) as emu:
        check = doctor.check_imu(emu.port, "wt901", seconds=0.3)
    assert check.status == "ok", check
    assert 50.0 < check.data["rate_hz"] < 200.0
    no_kind = doctor.check_imu("/dev/ttyUSB0", None)
    assert no_kind.status == "fail" and "wt901" in no_kind.fix
    gone = doctor.check_imu("/dev/ttyUSB_acef_nope", "wt901")
    assert gone.status == "fail" and "`acef doctor --imu PORT --imu-kind wt901`" in gone.fix


def test_serial_ports_warn_when_nothing_is_plugged_in_and_pass_on_a_present_port(
    tmp_path: Path
) -> None:
    empty = doctor.check_serial_ports(str(tmp_path))
    assert empty.status == "warn", empty
    assert empty.data["ports"] == [] and "plug in the U2D2" in empty.fix
    with DynamixelEmulator((1, 2, 3)) as emu:
        (tmp_path / "ttyUSB0").symlink_to(emu.port)  # an adapter appears
        present = doctor.check_serial_ports(str(tmp_path))
    assert present.status == "ok", present
    assert present.data["ports"] == [str(tmp_path / "ttyUSB0")] and present.fix == ""


def _suggested_commands(text: str) -> list[str]:
    """Every `acef …` command a message quotes (in backticks), or a fix that is one."""
    found = re.findall(r"`(acef [^`]+)`", text)
    return found + ([text] if text.startswith("acef ") else [])


def test_every_command_a_message_suggests_parses_with_the_real_parser(tmp_path) -> None:
    """Doctor's fixes and the calibration's refusals quote commands; a typo in a flag name
    would send the user to an error. Each one is parsed by `acef`'s own parser."""
    from acef.cli.main import build_parser
    from acef.devices.calibration import CalibrationError, LeaderCalibration, load_calibration

    texts = []
    checks = [*doctor.run_doctor("/dev/ttyUSB_acef_nope", render=False),
              doctor.check_imu("/dev/ttyUSB0", None), doctor.check_imu("/dev/ttyUSB0", "nope"),
              doctor.check_imu("/dev/ttyUSB_acef_nope", "wt901"),
              doctor.check_calibration(tmp_path / "missing.json", "/dev/ttyUSB0")]
    texts += [t for c in checks for t in (c.detail, c.fix)]
    (tmp_path / "broken.json").write_text("{not json")
    for path in (tmp_path / "missing.json", tmp_path / "broken.json"):
        with pytest.raises(CalibrationError) as err:
            load_calibration(path, "/dev/ttyUSB0")
        texts.append(str(err.value))
    other = LeaderCalibration((1, 2, 3), (0.0, 0.0, 0.0), (1, 1, 1), "another_arm",
                              (1020,) * 3, 4_000_000)
    with pytest.raises(CalibrationError) as err:
        other.check_spec(LeaderArm().spec)
    texts.append(str(err.value))
    from acef.devices.replica_hw import open_replica
    from acef.robots import get_spec

    with pytest.raises(CalibrationError) as err:  # a joint-copy leader's missing calibration
        open_replica("/dev/ttyUSB0", get_spec("panda"), calibration_path=tmp_path / "no.json")
    texts.append(str(err.value))
    commands = [c for t in texts for c in _suggested_commands(t)]
    assert len(commands) >= 7, commands
    assert any("--leader-type joint-copy --robot panda" in c for c in commands)
    parser = build_parser()
    for command in commands:
        parser.parse_args(shlex.split(command)[1:])  # SystemExit(2) on an unknown flag


# ------------------------------------------------------------------ commands in the source
_HOLE = "\x00"  # marks an f-string placeholder: \x00<its index>\x00
_QUOTED = re.compile(r"`(acef [^`]*)`|'(acef [^']*)'")
_BUILT = re.compile(r"`\x00(\d+)\x00`")  # all placeholder: f"`{calibrate_command(port)}`"


def _string_literals(tree: ast.AST) -> list[tuple[int, str, list[ast.expr], bool]]:
    """(line, text, placeholder expressions, is a docstring) of every string literal; an
    f-string's placeholders are holes in its text, its parts are not listed on their own."""
    docstrings = {
        id(node.body[0].value) for node in ast.walk(tree)
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef)
        and node.body and isinstance(node.body[0], ast.Expr)
        and isinstance(node.body[0].value, ast.Constant)
    }
    parts = {id(v) for n in ast.walk(tree) if isinstance(n, ast.JoinedStr) for v in n.values}
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in parts:
            found.append((node.lineno, node.value, [], id(node) in docstrings))
        elif isinstance(node, ast.JoinedStr):
            text, holes = "", []
            for v in node.values:
                if isinstance(v, ast.FormattedValue):
                    text += f"{_HOLE}{len(holes)}{_HOLE}"
                    holes.append(v.value)
                else:
                    assert isinstance(v, ast.Constant)
                    text += v.value
            found.append((node.lineno, text, holes, False))
    return found


def _with_placeholders(text: str, holes: list[ast.expr]) -> str:
    """The text as written in the source, ``{expression}`` for each hole."""
    return re.sub(f"{_HOLE}(\\d+){_HOLE}", lambda m: f"{{{ast.unparse(holes[int(m[1])])}}}",
                  text)


def _verb_parser(parser: argparse.ArgumentParser,
                 words: list[str]) -> tuple[argparse.ArgumentParser, int]:
    """The (sub)parser the leading verbs select, and how many words they took."""
    used = 0
    while used < len(words):
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs or words[used] not in subs[0].choices:
            break
        parser, used = subs[0].choices[words[used]], used + 1
    return parser, used


def _fill_holes(parser: argparse.ArgumentParser, words: list[str]) -> list[str]:
    """Plausible values for placeholders: after an option, one it accepts (its first choice,
    a number for a number); elsewhere a word."""
    sub, _ = _verb_parser(parser, words)
    filled = []
    for k, word in enumerate(words):
        if _HOLE in word:
            option = sub._option_string_actions.get(words[k - 1]) if k else None
            if option is not None and option.choices:
                value = str(next(iter(option.choices)))
            elif option is not None and option.type in (int, float):
                value = "1"
            else:
                value = "x"
            word = re.sub(f"{_HOLE}\\d+{_HOLE}", value, word)
        filled.append(word)
    return filled


def test_every_command_quoted_in_the_source_parses_with_the_real_parser() -> None:
    """Each `acef …` command quoted (backticks or single quotes) in a string literal of acef's
    source, f-strings included, parses; a quoted `{…_command(…)}` must be a builder of
    `acef.devices.commands` (tested below). A docstring's commands are usage, often without
    their required arguments: their verbs and option names must exist."""
    from acef.cli.main import build_parser
    from acef.devices import commands as builders

    parser = build_parser()
    root = Path(builders.__file__).parents[1]
    checked, built, bad = 0, 0, []
    for path in sorted(root.rglob("*.py")):
        for line, text, holes, is_doc in _string_literals(ast.parse(path.read_text("utf-8"))):
            where = f"{path.relative_to(root.parent)}:{line}"
            for index in _BUILT.findall(text):
                call = holes[int(index)]
                if not isinstance(call, ast.Call) or not ast.unparse(call.func).endswith(
                        "_command"):
                    continue  # a name in backticks, not a command
                if not callable(getattr(builders, ast.unparse(call.func), None)):
                    bad.append(f"{where}: `{{{ast.unparse(call)}}}` is not a builder of "
                               "acef.devices.commands")
                built += 1
            for quoted in _QUOTED.finditer(text):
                words = _fill_holes(parser, shlex.split(quoted.group(1) or quoted.group(2))[1:])
                shown = _with_placeholders(quoted.group(0), holes)
                checked += 1
                if is_doc:
                    sub, used = _verb_parser(parser, words)
                    unknown = [w.split("=")[0] for w in words[used:] if w.startswith("-")
                               and w.split("=")[0] not in sub._option_string_actions]
                    if unknown:
                        bad.append(f"{where}: {shown}: no option {unknown}")
                    continue
                try:
                    parser.parse_args(words)
                except SystemExit:
                    bad.append(f"{where}: {shown} does not parse as {words}")
    assert not bad, "\n".join(bad)
    assert checked >= 20 and built >= 8, (checked, built)  # the scan does see the source


def test_every_command_builder_output_parses_with_the_real_parser() -> None:
    """Each builder in `acef.devices.commands`, with each combination of its options."""
    from acef.cli.main import build_parser
    from acef.devices import commands as builders
    from acef.devices.imu import READERS

    sample = {"port": ["/dev/ttyUSB0", "/dev/serial/by-id/usb-FTDI x"],
              "leader": ["/dev/ttyUSB0"], "imu": ["/dev/ttyACM0"], "imu_kind": sorted(READERS),
              "robot": ["panda", "xarm6"]}
    parser = build_parser()
    functions = [f for _, f in inspect.getmembers(builders, inspect.isfunction)
                 if f.__module__ == builders.__name__]
    assert len(functions) >= 2
    commands = []
    for function in functions:
        names = list(inspect.signature(function).parameters)
        for n in range(len(names) + 1):
            for chosen in itertools.combinations(names, n):
                for values in itertools.product(*(sample[name] for name in chosen)):
                    commands.append(function(**dict(zip(chosen, values, strict=True))))
    for command in commands:
        assert command.startswith("acef "), command
        parser.parse_args(shlex.split(command)[1:])  # SystemExit(2) on an unknown flag
