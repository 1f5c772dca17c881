"""A real joint-copy leader (GELLO-style): a Dynamixel chain, one motor per joint, read only.

GELLO's arms read their servos' positions and never drive them; so does this one: torque
stays off, there is no goal write and no bus watchdog to arm, one sync read per tick. It
shares the ACE-F leader's bus driver (`DynamixelBus`), its calibration file format and
procedure (`calibrate_leader` with the robot's home pose as the calibration pose and the
robot's joint limits), and the XM430 emulator in tests. Like the ACE-F leader it refuses a
reading outside the joint limits (a slipped horn, a stale file) before anything moves; the
start-up check against the follower's pose is the loop's (`acef.teleop.joint_copy`).
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from acef.devices.calibration import (
    CalibrationMismatchError,
    CalibrationMissingError,
    LeaderCalibration,
    load_calibration,
    read_positions,
)
from acef.devices.commands import calibrate_command
from acef.devices.dynamixel.bus import DynamixelBus
from acef.leader.reading import LeaderReading
from acef.leader.replica import ReplicaChain
from acef.robots.spec import RobotSpec

LIMIT_MARGIN_RAD = 0.15  # as the ACE-F leader's: stops sit a little beyond the limits


def replica_calibration_path(robot: str) -> Path:
    """``$XDG_CONFIG_HOME/acef/joint_copy_<robot>.json`` (``~/.config`` by default)."""
    base = os.environ.get("XDG_CONFIG_HOME") or os.path.join(Path.home(), ".config")
    return Path(base) / "acef" / f"joint_copy_{robot}.json"


class DynamixelReplica:
    """`JointLeader` on a chain of Dynamixels whose positions are the robot's joint angles."""

    def __init__(self, bus: DynamixelBus, calibration: LeaderCalibration, chain: ReplicaChain,
                 robot: str, limit_margin: float = LIMIT_MARGIN_RAD) -> None:
        calibration.check_spec(chain)  # type: ignore[arg-type]  (same fields as a LeaderSpec)
        if tuple(bus.ids) != tuple(calibration.ids):
            raise CalibrationMismatchError(
                f"the bus reads motors {list(bus.ids)} but the calibration is for "
                f"{list(calibration.ids)}; re-run calibration: "
                f"`{calibrate_command(bus.port_name, robot)}`")
        self.bus = bus
        self.calibration = calibration
        self.robot = robot
        self.lower = np.array(chain.joints.lower)
        self.upper = np.array(chain.joints.upper)
        self.limit_margin = limit_margin
        self._turns = np.zeros(len(calibration.ids), dtype=np.int64)
        self._t0 = 0.0
        self._connected = False

    def connect(self) -> DynamixelReplica:
        """Open the bus (torque off: the arm is moved by hand) and check the pose is possible."""
        self.bus.__enter__()
        self.bus.torque_off()
        raw = read_positions(self.bus)
        cal = self.calibration
        turns = cal.turns(raw, self.lower, self.upper)
        q = cal.joint_positions(raw, turns)
        low, high = self.lower - self.limit_margin, self.upper + self.limit_margin
        outside = [j + 1 for j in range(q.size) if not low[j] <= q[j] <= high[j]]
        if outside:
            raise CalibrationMismatchError(
                f"joint-copy leader reads q={np.round(q, 3).tolist()} rad, outside the "
                f"{self.robot}'s joint limits at joint(s) {outside}; if the arm is within its "
                "range, the calibration does not match it; re-run calibration: "
                f"`{calibrate_command(self.bus.port_name, self.robot)}`")
        self._turns = turns
        self._t0 = time.perf_counter()
        self._connected = True
        return self

    def read(self) -> LeaderReading:
        """Joint q (rad) and qd (rad/s) from one sync read; time in s since `connect`."""
        if not self._connected:
            raise RuntimeError("the joint-copy leader is not connected (use connect())")
        pos, vel, _ = self.bus.read_state()
        cal = self.calibration
        return LeaderReading(cal.joint_positions(pos, self._turns), cal.joint_velocities(vel),
                             time.perf_counter() - self._t0)

    def safe_stop(self) -> None:
        """Torque off (it never went on: a read-only chain)."""
        self.bus.torque_off()

    def close(self) -> None:
        self._connected = False
        self.bus.close()

    def __enter__(self) -> DynamixelReplica:
        try:
            return self.connect()
        except BaseException:
            self.close()
            raise

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def open_replica(port: str, robot: RobotSpec, *, calibration_path: str | Path | None = None,
                 **bus_options: Any) -> DynamixelReplica:
    """A `DynamixelReplica` of `robot` on `port` from its calibration (IDs and baud from it);
    a missing calibration is refused with the command that creates it. Not connected."""
    path = Path(calibration_path or replica_calibration_path(robot.name))
    if not path.is_file():
        raise CalibrationMissingError(
            f"no joint-copy leader calibration at {path}; the leader will not start "
            f"uncalibrated. Create it with: `{calibrate_command(port, robot.name)}`")
    calibration = load_calibration(path, port)
    bus = DynamixelBus(port, calibration.ids, baud=calibration.baud, **bus_options)
    return DynamixelReplica(bus, calibration, ReplicaChain.of(robot), robot.name)
