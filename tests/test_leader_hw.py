"""The leader driver end to end: DynamixelLeader → DynamixelBus → pty → emulator → LeaderPlant."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import eventually, torque_enables

from acef.devices.calibration import (
    CalibrationMismatchError,
    CalibrationMissingError,
    LeaderCalibration,
)
from acef.devices.dynamixel import DynamixelBus
from acef.devices.leader_hw import DynamixelLeader, open_leader
from acef.emulators.dynamixel import DynamixelEmulator
from acef.emulators.leader_plant import LeaderPlant, holding_hand
from acef.errors import NonFiniteError
from acef.leader import LeaderArm, SimulatedLeader

IDS = (1, 2, 3)
# The emulator shares this interpreter: on a loaded machine its replies come late, so the
# reply timeouts get slack (5 ms of adapter latency instead of a pty's 1 ms).
BUS: dict[str, Any] = {"install_signal_handlers": False, "latency_ms": 5.0}
OFFSETS = (1.0 + 2 * math.pi * 3, -0.5, 2.0 - 2 * math.pi)  # multi-turn, both signs
DIRECTIONS = (1, -1, 1)
POSE = np.array([0.3, 0.4, 0.2])
TWO_COUNTS = 2 * 2 * math.pi / 4096  # position quantum, twice


def _true_calibration() -> LeaderCalibration:
    """What a perfect calibration of the plant below would find."""
    return LeaderCalibration(
        ids=IDS,
        offsets=tuple(float(o) for o in np.mod(OFFSETS, 2 * math.pi)),
        directions=DIRECTIONS,
        leader_spec=LeaderArm().spec.name,
        model_numbers=(1020, 1020, 1020),
        baud=4_000_000,
    )


@pytest.fixture
def plant() -> LeaderPlant:
    p = LeaderPlant(offsets=OFFSETS, directions=DIRECTIONS)
    p.set_state(POSE)
    return p


@pytest.fixture
def emu(plant: LeaderPlant) -> Iterator[DynamixelEmulator]:
    with DynamixelEmulator(IDS, plant) as e:
        yield e


def _leader(emu: DynamixelEmulator, cal: LeaderCalibration | None = None) -> DynamixelLeader:
    bus = DynamixelBus(emu.port, IDS, **BUS)
    return DynamixelLeader(bus, cal or _true_calibration())


def _run(leader: DynamixelLeader, torque: Callable[[np.ndarray], np.ndarray],
         seconds: float) -> int:
    ticks = 0
    t_end = time.perf_counter() + seconds
    while time.perf_counter() < t_end:
        r = leader.read()
        leader.command_torque(torque(r.q))
        ticks += 1
    return ticks


# ------------------------------------------------------------------------------- plant
def test_plant_reports_raw_motor_angles_and_steps_fixed_substeps() -> None:
    sim = SimulatedLeader(timestep=0.001)
    plant = LeaderPlant(sim, offsets=OFFSETS, directions=DIRECTIONS)
    plant.set_state(POSE)
    np.testing.assert_allclose(plant.positions(), np.array(DIRECTIONS) * POSE + OFFSETS)
    plant.advance(0.0025)
    assert sim.time == pytest.approx(0.002)  # two whole steps; half a step waits
    plant.advance(0.0025)
    assert sim.time == pytest.approx(0.005)


def test_plant_current_goes_through_the_torque_model_and_the_direction() -> None:
    plant = LeaderPlant(directions=(-1, 1, 1))
    plant.hold([0.0, 0.0, 0.0])
    plant.tip_force = None
    amps = np.array([0.3, 0.0, 0.0])  # yaw: no gravity, so only the motor drives it
    plant.set_goal_currents(amps)
    plant.advance(0.05)
    assert plant.q[0] < -1e-3  # motor positive, joint negative
    assert plant.velocities()[0] > 0.0  # and the motor itself turns positive
    np.testing.assert_allclose(plant.currents(), amps)


def test_holding_hand_holds_the_arm_still() -> None:
    sim = SimulatedLeader()
    q = np.array([0.5, 0.8, -0.3])
    sim.reset(q)
    hand = holding_hand(q)
    for _ in range(500):
        sim.step(np.zeros(3), hand(sim))
    np.testing.assert_allclose(sim.q, q, atol=1e-6)


# -------------------------------------------------------------------- through the stack
def test_read_maps_motor_angles_to_joint_angles(emu: DynamixelEmulator,
                                                plant: LeaderPlant) -> None:
    plant.hold(POSE)
    with _leader(emu) as leader:
        r = leader.read()
        np.testing.assert_allclose(r.q, plant.q, atol=TWO_COUNTS)
        np.testing.assert_allclose(r.qd, 0.0, atol=0.05)
        assert r.time >= 0.0


def test_gravity_compensation_holds_the_arm_still(emu: DynamixelEmulator,
                                                  plant: LeaderPlant) -> None:
    plant.hold(POSE)  # the operator holds the handle while the leader starts…
    with _leader(emu) as leader:
        leader.command_torque(leader.arm.gravity_torque(leader.read().q))
        plant.tip_force = None  # …and lets go once compensation is on
        q0 = leader.read().q
        ticks = _run(leader, leader.arm.gravity_torque, 0.5)
        q1 = leader.read().q
    assert ticks > 50  # the loop really ran through the bus
    np.testing.assert_allclose(q1, q0, atol=0.01)
    np.testing.assert_allclose(plant.q, q1, atol=TWO_COUNTS)


def test_without_torque_the_arm_falls(emu: DynamixelEmulator, plant: LeaderPlant) -> None:
    with _leader(emu) as leader:
        q0 = leader.read().q
        _run(leader, lambda q: np.zeros(3), 0.3)
        q1 = leader.read().q
    assert np.max(np.abs(q1[1:] - q0[1:])) > 0.1  # the pitch joints fall
    np.testing.assert_allclose(plant.q, q1, atol=0.05)


def test_command_torque_is_clipped_and_mapped_to_motor_current(emu: DynamixelEmulator,
                                                               plant: LeaderPlant) -> None:
    with _leader(emu) as leader:
        leader.command_torque(np.array([10.0, -0.2, 0.1]))
        arm = leader.arm
        expected = np.array(DIRECTIONS) * arm.torque_to_current(
            [arm.torque_limit, -0.2, 0.1])
        assert eventually(lambda: np.allclose(plant.currents(), expected, atol=3e-3), timeout=0.2)


def test_a_non_finite_torque_puts_the_motors_torque_off(emu: DynamixelEmulator) -> None:
    with _leader(emu) as leader:
        leader.command_torque(np.array([0.0, 0.1, 0.1]))
        assert eventually(lambda: torque_enables(emu) == [1, 1, 1], timeout=0.2)
        with pytest.raises(NonFiniteError, match="leader torque"):
            leader.command_torque(np.array([0.0, np.nan, 0.1]))
        # the torque-off sync write has no status reply: the emulator applies it on its thread
        assert eventually(lambda: torque_enables(emu) == [0, 0, 0], timeout=0.2)
        assert not leader.armed


def test_safe_stop_turns_torque_off(emu: DynamixelEmulator) -> None:
    with _leader(emu) as leader:
        leader.command_torque(np.array([0.0, 0.1, 0.1]))
        assert eventually(lambda: torque_enables(emu) == [1, 1, 1], timeout=0.2)
        leader.safe_stop()
        assert eventually(lambda: torque_enables(emu) == [0, 0, 0], timeout=0.2)
        leader.read()  # reading stays possible after a stop


def test_leaving_the_context_turns_torque_off_even_on_error(emu: DynamixelEmulator) -> None:
    with pytest.raises(ZeroDivisionError), _leader(emu) as leader:
        leader.command_torque(np.array([0.0, 0.1, 0.1]))
        assert eventually(lambda: torque_enables(emu) == [1, 1, 1], timeout=0.2)
        _ = 1 / 0
    assert eventually(lambda: torque_enables(emu) == [0, 0, 0], timeout=0.2)


# ----------------------------------------------------------------------------- refusals
def test_refuses_to_start_without_a_calibration_file(tmp_path: Path,
                                                     emu: DynamixelEmulator) -> None:
    with pytest.raises(CalibrationMissingError) as info:
        open_leader(emu.port, calibration_path=tmp_path / "nope.json", **BUS)
    assert f"acef calibrate leader --port {emu.port}" in str(info.value)
    assert str(tmp_path / "nope.json") in str(info.value)


def test_refuses_when_the_arm_disagrees_with_the_calibration(emu: DynamixelEmulator) -> None:
    good = _true_calibration()
    offsets = list(good.offsets)
    offsets[1] = (offsets[1] + 2.0) % (2 * math.pi)  # a horn that slipped by 2 rad
    bad = dataclasses.replace(good, offsets=tuple(offsets))
    leader = _leader(emu, bad)
    with pytest.raises(CalibrationMismatchError) as info, leader:
        pass
    msg = str(info.value)
    assert "leader arm reads q=" in msg and "outside" in msg and "joint(s) [1]" in msg
    assert f"re-run calibration: `acef calibrate leader --port {emu.port}`" in msg
    assert torque_enables(emu) == [0, 0, 0]  # refused before torque on


def test_refuses_a_calibration_of_another_arm_or_other_motors(emu: DynamixelEmulator) -> None:
    good = _true_calibration()
    other = dataclasses.replace(good, leader_spec="someone_elses_arm")
    with pytest.raises(CalibrationMismatchError, match="someone_elses_arm"):
        _leader(emu, other)
    bus = DynamixelBus(emu.port, (1, 2, 4), **BUS)
    with pytest.raises(CalibrationMismatchError, match=r"motors \[1, 2, 4\]"):
        DynamixelLeader(bus, good)


def test_open_leader_uses_the_saved_calibration(tmp_path: Path, emu: DynamixelEmulator,
                                                plant: LeaderPlant) -> None:
    path = _true_calibration().save(tmp_path / "cal.json")
    plant.hold(POSE)
    with open_leader(emu.port, calibration_path=path, **BUS) as leader:
        np.testing.assert_allclose(leader.read().q, plant.q, atol=TWO_COUNTS)
