"""Guided leader calibration, driven by a scripted operator who moves the emulated arm."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from acef.devices.calibration import (
    CalibrationError,
    CalibrationMissingError,
    LeaderCalibration,
    calibrate_leader,
    default_calibration_path,
    load_calibration,
)
from acef.devices.dynamixel import DynamixelBus
from acef.devices.leader_hw import DynamixelLeader
from acef.emulators.dynamixel import DynamixelEmulator
from acef.emulators.leader_plant import LeaderPlant
from acef.leader import LeaderArm

IDS = (1, 2, 3)
# The emulator shares this interpreter: on a loaded machine its replies come late, so the
# reply timeouts get slack (5 ms of adapter latency instead of a pty's 1 ms).
BUS: dict[str, Any] = {"install_signal_handlers": False, "latency_ms": 5.0}
ARM = LeaderArm()
# A built arm: horns mounted anywhere, one motor reversed, multi-turn counts of both signs.
OFFSETS = (3.0 + 2 * math.pi * 5, -1.2, 0.4 - 2 * math.pi * 2)
DIRECTIONS = (1, -1, 1)
TWO_COUNTS = 2 * 2 * math.pi / 4096
TEST_POSES = ([0.7, 0.3, -0.4], [-2.4, 1.5, 1.1], [2.5, -0.5, -1.2])


class Operator:
    """Answers each prompt by putting the arm somewhere and holding it there."""

    def __init__(self, plant: LeaderPlant, moves: list[Callable[[], None]]) -> None:
        self.plant, self.moves = plant, moves
        self.messages: list[str] = []

    def __call__(self, message: str) -> str:
        self.messages.append(message)
        self.moves.pop(0)()
        return ""


def _goes_to(plant: LeaderPlant, q: list[float]) -> Callable[[], None]:
    return lambda: plant.hold(q)


def _good_moves(plant: LeaderPlant) -> list[Callable[[], None]]:
    """Home, then each joint in turn +0.4 rad from where the previous step left it."""
    return [_goes_to(plant, [0.0, 0.0, 0.0]), _goes_to(plant, [0.4, 0.0, 0.0]),
            _goes_to(plant, [0.4, 0.4, 0.0]), _goes_to(plant, [0.4, 0.4, 0.4])]


@pytest.fixture
def plant() -> LeaderPlant:
    p = LeaderPlant(offsets=OFFSETS, directions=DIRECTIONS)
    p.hold([1.0, 1.0, -1.0])  # wherever the operator left it last time
    return p


@pytest.fixture
def emu(plant: LeaderPlant) -> Iterator[DynamixelEmulator]:
    with DynamixelEmulator(IDS, plant) as e:
        yield e


def _bus(emu: DynamixelEmulator) -> DynamixelBus:
    return DynamixelBus(emu.port, IDS, **BUS)


def _calibrate(emu: DynamixelEmulator, operator: Operator, path: Path) -> LeaderCalibration:
    with _bus(emu) as bus:
        return calibrate_leader(bus, prompt=operator, out=path)


def _read(emu: DynamixelEmulator, cal: LeaderCalibration) -> np.ndarray:
    with DynamixelLeader(_bus(emu), cal) as leader:
        return leader.read().q


def test_calibration_recovers_offsets_and_directions(tmp_path: Path, emu: DynamixelEmulator,
                                                     plant: LeaderPlant) -> None:
    operator = Operator(plant, _good_moves(plant))
    path = tmp_path / "cal.json"
    cal = _calibrate(emu, operator, path)
    assert cal.directions == DIRECTIONS
    np.testing.assert_allclose(cal.offsets, np.mod(OFFSETS, 2 * math.pi), atol=TWO_COUNTS)
    assert "home pose" in operator.messages[0] and "press Enter" in operator.messages[0]
    assert "joint 2" in operator.messages[3] and "positive direction" in operator.messages[3]
    assert load_calibration(path) == cal
    saved = json.loads(path.read_text())
    assert saved["ids"] == [1, 2, 3] and saved["model_numbers"] == [1020, 1020, 1020]
    assert saved["leader_spec"] == ARM.spec.name and saved["created"]
    for q in TEST_POSES:  # near every joint limit too
        plant.hold(q)
        np.testing.assert_allclose(_read(emu, cal), plant.q, atol=TWO_COUNTS)


@pytest.mark.parametrize("turns", [(1, -1, 1), (-1, 1, -1), (3, 0, -2)])
def test_reading_survives_a_power_cycle_turns_away(tmp_path: Path, emu: DynamixelEmulator,
                                                   plant: LeaderPlant,
                                                   turns: tuple[int, ...]) -> None:
    cal = _calibrate(emu, Operator(plant, _good_moves(plant)), tmp_path / "cal.json")
    plant.hold(TEST_POSES[1])
    before = _read(emu, cal)
    plant.power_cycle(turns)
    after = _read(emu, load_calibration(tmp_path / "cal.json"))
    np.testing.assert_allclose(after, before, atol=TWO_COUNTS)
    np.testing.assert_allclose(after, plant.q, atol=TWO_COUNTS)


def test_turn_resolution_for_every_pose_in_limits() -> None:
    rng = np.random.default_rng(7)
    cal = LeaderCalibration(IDS, (0.3, 6.0, 2.0), DIRECTIONS, ARM.spec.name,
                            (1020,) * 3, 4_000_000)
    for _ in range(200):
        q = rng.uniform(ARM.joint_lower - 0.2, ARM.joint_upper + 0.2)
        k = rng.integers(-5, 6, size=3)
        raw = np.array(DIRECTIONS) * q + np.array(cal.offsets) + 2 * math.pi * k
        turns = cal.turns(raw, ARM.joint_lower, ARM.joint_upper)
        np.testing.assert_allclose(cal.joint_positions(raw, turns), q, atol=1e-9)


def test_a_too_small_move_is_refused_and_asked_again(tmp_path: Path, emu: DynamixelEmulator,
                                                     plant: LeaderPlant) -> None:
    moves = _good_moves(plant)
    moves.insert(1, _goes_to(plant, [0.05, 0.0, 0.0]))  # a nudge, not a move
    operator = Operator(plant, moves)
    cal = _calibrate(emu, operator, tmp_path / "cal.json")
    assert cal.directions == DIRECTIONS
    assert re.search(r"joint 0 moved only 2\.\d°", operator.messages[2])
    assert "at least 11°" in operator.messages[2]


def test_moving_the_wrong_joint_is_refused(tmp_path: Path, emu: DynamixelEmulator,
                                           plant: LeaderPlant) -> None:
    moves = [_goes_to(plant, [0.0, 0.0, 0.0])] + [_goes_to(plant, [0.0, 0.0, 0.5])] * 3
    operator = Operator(plant, moves)
    with pytest.raises(CalibrationError, match="joint 0 .* no clear move after 3 tries"):
        _calibrate(emu, operator, tmp_path / "cal.json")
    assert "joint 2 moved more than joint 0" in operator.messages[2]
    assert not (tmp_path / "cal.json").exists()


def test_missing_and_invalid_files_are_refused_clearly(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "cfg"))
    assert default_calibration_path() == tmp_path / "cfg" / "acef" / "leader_calibration.json"
    with pytest.raises(CalibrationMissingError,
                       match="Create it with: `acef calibrate leader --port /dev/ttyUSB0`"):
        load_calibration(port="/dev/ttyUSB0")
    good = LeaderCalibration(IDS, (0.1, 0.2, 0.3), DIRECTIONS, ARM.spec.name,
                             (1020,) * 3, 4_000_000)
    path = good.save()
    assert path == default_calibration_path() and load_calibration() == good
    for field, value, why in [
        ("directions", [1, 0, 1], "must be \\+1 or -1"),
        ("offsets_rad", [0.1, 7.0, 0.3], r"must lie in \[0, 2π\)"),
        ("offsets_rad", [0.1, 0.2], "must be a list of 3 numbers"),
        ("ids", [1, 1, 2], "distinct motor IDs"),
        ("version", 99, "expected 1"),
    ]:
        data = good.to_dict()
        data[field] = value
        path.write_text(json.dumps(data))
        with pytest.raises(CalibrationError, match=f"'{field}' .*{why}.*re-run calibration"):
            load_calibration()
    path.write_text("{not json")
    with pytest.raises(CalibrationError, match="not valid JSON"):
        load_calibration()
