"""The gripper trigger as a 4th Dynamixel on the leader's bus, end to end through the emulator.

Leader joints (IDs 1..3, current control) and the trigger (ID 4, current-based position mode
springing back to its open position) come back in one sync read; the trigger's position
becomes the gripper closure the loop hands to the follower.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from acef.devices.calibration import CalibrationMissingError, LeaderCalibration
from acef.devices.dynamixel import DynamixelBus, PositionServo
from acef.devices.dynamixel.control_table import CURRENT_UNIT_A, POSITION_UNIT_RAD
from acef.devices.hand import TriggerCalibration, TriggerSpring
from acef.devices.leader_hw import (
    load_trigger_calibration,
    open_leader,
    save_trigger_calibration,
    trigger_calibration_file,
)
from acef.emulators.dynamixel import DynamixelEmulator
from acef.emulators.leader_plant import LeaderPlant
from acef.ik import AugmentedIK
from acef.leader import LeaderArm
from acef.retarget import Clutch, WorkspaceMap
from acef.robots import get_spec
from acef.sim.follower import SimFollower
from acef.teleop.loop import TeleopLoop
from acef.teleop.session import FixedOrientation

LEADER_IDS = (1, 2, 3)
TRIGGER_ID = 4
OFFSETS = (1.0, -0.5, 2.0)
DIRECTIONS = (1, -1, 1)
POSE = np.array([0.0, 0.3, 0.3])
OPEN_RAD, CLOSED_RAD = 0.4 + 2 * math.pi, 1.2  # the motor reads one turn up at power-on
BUS: dict[str, Any] = {
    "install_signal_handlers": False, "latency_ms": 10.0, "max_failures": 50,
    "fault_budget_s": 2.0,
}


class FingerOnTrigger:
    """The leader plant for motors 1..3 and, as motor 4, a trigger held where a finger puts it
    (whatever its spring pulls); it records the current the spring commands."""

    def __init__(self, leader: LeaderPlant, trigger_rad: float) -> None:
        self.leader = leader
        self.trigger_rad = trigger_rad
        self.trigger_amps = 0.0

    def set_goal_currents(self, amps: np.ndarray) -> None:
        self.leader.set_goal_currents(np.asarray(amps)[:3])
        self.trigger_amps = float(amps[3])

    def advance(self, dt: float) -> None:
        self.leader.advance(dt)

    def positions(self) -> np.ndarray:
        return np.append(self.leader.positions(), self.trigger_rad)

    def velocities(self) -> np.ndarray:
        return np.append(self.leader.velocities(), 0.0)

    def currents(self) -> np.ndarray:
        return np.append(self.leader.currents(), self.trigger_amps)


@pytest.fixture
def plant() -> FingerOnTrigger:
    leader = LeaderPlant(offsets=OFFSETS, directions=DIRECTIONS)
    leader.hold(POSE)
    return FingerOnTrigger(leader, OPEN_RAD)


@pytest.fixture
def emu(plant: FingerOnTrigger) -> Iterator[DynamixelEmulator]:
    with DynamixelEmulator((*LEADER_IDS, TRIGGER_ID), plant) as e:
        yield e


def _calibration_files(tmp_path) -> str:
    cal = LeaderCalibration(
        ids=LEADER_IDS, offsets=tuple(o % (2 * math.pi) for o in OFFSETS), directions=DIRECTIONS,
        leader_spec=LeaderArm().spec.name, model_numbers=(1020,) * 3, baud=4_000_000,
    )
    path = cal.save(tmp_path / "leader.json")
    save_trigger_calibration(
        TriggerCalibration(OPEN_RAD % (2 * math.pi), CLOSED_RAD), trigger_calibration_file(path),
        trigger_id=TRIGGER_ID,
    )
    return str(path)


def test_bus_runs_the_trigger_in_current_based_position_mode(emu: DynamixelEmulator,
                                                            plant: FingerOnTrigger) -> None:
    servo = PositionServo(OPEN_RAD % (2 * math.pi), 0.15, 400)
    with DynamixelBus(emu.port, LEADER_IDS, servos={TRIGGER_ID: servo}, **BUS) as bus:
        bus.configure()
        assert [emu.register(i, "operating_mode") for i in LEADER_IDS] == [0, 0, 0]
        assert emu.register(TRIGGER_ID, "operating_mode") == 5
        assert emu.register(TRIGGER_ID, "position_p_gain") == 400
        # the goal sits on the turn the motor is on, not a turn away
        assert emu.register(TRIGGER_ID, "goal_position") == round(OPEN_RAD / POSITION_UNIT_RAD)
        cap = round(0.15 / CURRENT_UNIT_A)
        assert emu.register(TRIGGER_ID, "goal_current") == cap
        plant.trigger_rad = CLOSED_RAD + 2 * math.pi
        for _ in range(20):
            pos, _, _ = bus.read_state()
            bus.write_currents([0.2, -0.2, 0.1])  # the leader's 3 only
        assert pos.shape == (3,)
        assert bus.servo_position(TRIGGER_ID) == pytest.approx(plant.trigger_rad, abs=1e-3)
        goal = [emu.register(i, "goal_current") for i in LEADER_IDS]
        np.testing.assert_allclose(np.array(goal) * CURRENT_UNIT_A, [0.2, -0.2, 0.1],
                                   atol=CURRENT_UNIT_A)
        assert emu.register(TRIGGER_ID, "goal_current") == cap  # a constant spring cap
        # pulled away from open, the spring pushes back with at most its cap
        assert plant.trigger_amps == pytest.approx(-cap * CURRENT_UNIT_A, abs=1e-6)
    assert emu.register(TRIGGER_ID, "torque_enable") == 0


def test_trigger_position_is_the_followers_gripper_closure(tmp_path, emu: DynamixelEmulator,
                                                           plant: FingerOnTrigger) -> None:
    spec = get_spec("panda")
    follower = SimFollower(spec)
    ik = AugmentedIK(spec)  # built before the bus arms its watchdog
    gripper: list[float] = []
    follower_set = follower.set_gripper
    follower.set_gripper = lambda c: (gripper.append(c), follower_set(c))[1]  # type: ignore
    path = _calibration_files(tmp_path)
    with open_leader(emu.port, calibration_path=path, trigger_id=TRIGGER_ID, **BUS) as leader:
        assert leader.trigger is not None
        np.testing.assert_allclose(leader.read().q, POSE, atol=3e-3)
        arm = LeaderArm()
        clutch = Clutch(WorkspaceMap.anchored(arm.fk(leader.read().q), ik.tcp_pose()[0]))
        loop = TeleopLoop.anchored(leader, arm, FixedOrientation(), follower, ik, clutch,
                                   gripper_input=leader.trigger)
        seen = {}
        for label, rad in [("open", OPEN_RAD), ("half", (OPEN_RAD + CLOSED_RAD) / 2 - math.pi),
                           ("closed", CLOSED_RAD + 2 * math.pi), ("again", OPEN_RAD)]:
            plant.trigger_rad = rad
            tick = loop.tick()
            seen[label] = (tick.gripper, gripper[-1])
            np.testing.assert_allclose(tick.leader_q, POSE, atol=3e-3)  # joints still read
        # and the joints are still commanded: the loop's torque arrives as goal current
        leader.command_torque(np.array([0.5, 0.0, 0.0]))
        amps = LeaderArm().torque_to_current(np.array([0.5, 0.0, 0.0]))[0]
        want = amps / CURRENT_UNIT_A
        deadline = time.perf_counter() + 0.5  # the emulator applies it a moment later
        while abs(emu.register(1, "goal_current") - want) > 1 and time.perf_counter() < deadline:
            time.sleep(0.001)
        assert emu.register(1, "goal_current") == pytest.approx(want, abs=1)
        loop.stop()
    # wrap_pi: the half-way point is found the short way round whatever the turn
    assert seen["open"] == (0.0, 0.0) and seen["again"] == (0.0, 0.0)
    assert seen["closed"] == (1.0, 1.0)
    assert seen["half"][0] == pytest.approx(0.5, abs=0.01) and seen["half"][1] == seen["half"][0]
    assert [emu.register(i, "torque_enable") for i in (1, 2, 3, 4)] == [0, 0, 0, 0]


def test_trigger_calibration_file_round_trip_and_missing(tmp_path) -> None:
    leader_path = tmp_path / "leader.json"
    path = trigger_calibration_file(leader_path)
    assert path == tmp_path / "leader.trigger.json"
    with pytest.raises(CalibrationMissingError, match=r"no trigger calibration at .*motor 4"):
        load_trigger_calibration(path, 4)
    save_trigger_calibration(TriggerCalibration(0.1, 0.9), path, trigger_id=4,
                             spring=TriggerSpring(0.2, 300))
    cal, spring = load_trigger_calibration(path, 4)
    assert cal == TriggerCalibration(0.1, 0.9) and spring == TriggerSpring(0.2, 300)
    with pytest.raises(Exception, match="not 5"):
        load_trigger_calibration(path, 5)


def test_teleop_cli_refuses_a_missing_trigger_calibration(tmp_path) -> None:
    cal = LeaderCalibration(
        ids=LEADER_IDS, offsets=tuple(o % (2 * math.pi) for o in OFFSETS), directions=DIRECTIONS,
        leader_spec=LeaderArm().spec.name, model_numbers=(1020,) * 3, baud=4_000_000,
    )
    path = cal.save(tmp_path / "leader.json")
    run = subprocess.run(
        [sys.executable, "-m", "acef.cli", "teleop", "--leader", "/dev/null",
         "--calibration", str(path), "--trigger-id", "4"],
        capture_output=True, text=True, timeout=120,
    )
    assert run.returncode == 2, run.stderr
    assert f"no trigger calibration at {tmp_path / 'leader.trigger.json'}" in run.stderr
    assert "torque is off" in run.stderr
