"""The hardware session: the loop on the Dynamixel leader and a wrist IMU, paced in real time.

Every device is opened and checked before the leader's motors are armed: the IMU must be
streaming, the leader's pose must match its calibration (torque off), the IK and the follower
are built. Arming starts the motors' bus watchdog (100 ms), so it happens last, right before
the first tick; a slow start of any other device can no longer trip it. Every exit path
leaves the leader's torque off and the follower holding.

The follower is the caller's (a simulated robot today, a real one behind the same interface).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from acef.devices.hand.glove_calibration import open_glove_hand
from acef.devices.imu import ImuAlignment, ImuReader, open_imu
from acef.devices.leader_hw import DynamixelLeader, open_leader
from acef.devices.replica_hw import open_replica
from acef.feedback.spring import FeedbackConfig
from acef.ik.solver import AugmentedIK
from acef.leader.replica import ReplicaKinematics, ReplicaSpec, replica_model
from acef.retarget.workspace import Clutch, WorkspaceMap
from acef.robots.spec import RobotSpec
from acef.teleop.clock import RateClock
from acef.teleop.interfaces import Follower, OrientationSource
from acef.teleop.joint_copy import JointCopyLoop
from acef.teleop.loop import TeleopLoop, Tick

WORKSPACE_SCALE = 1.5


class ImuOrientation:
    """A wrist IMU as the loop's orientation source: the hand's rotation since start-up.

    The reference is captured when the session starts (the operator holds the calibration
    pose); a reading older than `max_age_s` raises `ImuStaleError`, which stops the loop.
    """

    def __init__(self, reader: ImuReader, max_age_s: float = 0.1, mount=(1.0, 0.0, 0.0, 0.0)):
        self.reader = reader
        self.max_age_s = max_age_s
        self.alignment = ImuAlignment(mount)
        self.alignment.calibrate(reader.wait_for_sample(1.0).quat)

    def orientation(self) -> np.ndarray:
        return self.alignment.hand(self.reader.fresh(self.max_age_s).quat)


class FixedOrientation:
    """No IMU: the tool keeps its home orientation."""

    def orientation(self) -> np.ndarray:
        return np.array([1.0, 0.0, 0.0, 0.0])


@dataclass
class HardwareSession:
    """A loop on hardware, every device open and checked, the leader not yet armed."""

    loop: TeleopLoop
    leader: DynamixelLeader

    def arm(self) -> TeleopLoop:
        """Arm the leader's motors and start the clock: tick the loop from now on."""
        self.leader.arm_motors()
        self.loop.clock.start()
        return self.loop


@dataclass
class SessionResult:
    ticks: int
    seconds: float
    rate_hz: float
    loop: dict  # `TeleopLoop.telemetry()`: deadlines, lateness, IK, stage timings
    stopped_by: str
    cue: str  # `cue_line`: what the operator felt and where its force came from


def cue_line(loop: TeleopLoop | JointCopyLoop) -> str:
    """The cue mode and the follower's contact source in one line, for every summary: a
    figure means something different with each (the paper's tracking error, or an estimate
    of the contact force from one adapter's source)."""
    source = getattr(loop.follower, "contact_source", "not named by this follower")
    if isinstance(loop, JointCopyLoop):
        return f"cue: none (a joint-copy leader renders no force); contact source: {source}"
    return f"cue: {loop.cue.config.mode} mode; contact source: {source}"


def open_hardware_session(
    stack: contextlib.ExitStack,
    spec: RobotSpec,
    follower: Follower,
    leader_port: str,
    imu_port: str = "sim",
    imu_kind: str | None = None,
    calibration: str | None = None,
    feedback: FeedbackConfig | None = None,
    trigger_id: int | None = None,
    trigger_calibration: str | None = None,
    accept_slow_usb: bool = False,
    glove_port: int | None = None,
    hand_calibration: str | None = None,
    start_q: np.ndarray | None = None,
) -> HardwareSession:
    """Open the IMU and the leader, check both, build the loop; arm with `session.arm()`.

    Devices close (torque off) when `stack` unwinds. `imu_port="sim"` keeps the tool at its
    home orientation. With `trigger_id` the trigger motor on the leader's bus is the loop's
    gripper input; with `glove_port` a glove on that UDP port drives the robot's dexterous
    hand (the glove profile). A USB adapter whose latency timer is above 1 ms is refused unless
    `accept_slow_usb` (then it is a warning). `start_q`: the follower's joints now, if not
    its home (a real robot, or a robot server's, stays where it was left): the IK and the
    workspace map start there, so the first target is where the robot is.
    """
    ik = AugmentedIK(spec)
    if start_q is not None:
        ik.reset(start_q)
    hand = (open_glove_hand(stack, spec, glove_port, hand_calibration)
            if glove_port is not None else None)
    imu: OrientationSource = (
        FixedOrientation() if imu_port == "sim"
        else ImuOrientation(stack.enter_context(open_imu(imu_kind or "", imu_port)))
    )
    leader = open_leader(
        leader_port, calibration_path=calibration, trigger_id=trigger_id,
        trigger_calibration_path=trigger_calibration,
        latency_policy="warn" if accept_slow_usb else "refuse",
    )
    stack.callback(leader.close)
    leader.connect()
    workspace = WorkspaceMap.anchored(leader.arm.fk(leader.read().q), ik.tcp_pose()[0],
                                      WORKSPACE_SCALE)
    loop = TeleopLoop.anchored(leader, leader.arm, imu, follower, ik, Clutch(workspace),
                               feedback, gripper_input=hand or leader.trigger, hand_input=hand)
    loop.clock = RateClock(1.0 / loop.dt, realtime=True)
    stack.callback(loop.stop)
    return HardwareSession(loop, leader)


def open_joint_copy_session(
    stack: contextlib.ExitStack,
    spec: RobotSpec,
    follower: Follower,
    q_follower: np.ndarray,
    leader_port: str,
    calibration: str | None = None,
    accept_slow_usb: bool = False,
) -> JointCopyLoop:
    """Open the joint-copy leader (read only, torque off) and build its loop, which refuses a
    leader pose too far from the follower's `q_follower`; tick it right away (nothing to arm).
    The leader's bus closes when `stack` unwinds."""
    replica = open_replica(leader_port, spec, calibration_path=calibration,
                           latency_policy="warn" if accept_slow_usb else "refuse")
    stack.callback(replica.close)
    replica.connect()
    shape = ReplicaSpec()  # its size only scales the Tick's leader-frame handle
    kinematics = ReplicaKinematics(replica_model(spec, shape))
    loop = JointCopyLoop(replica, follower, q_follower, kinematics.handle_pose, shape.scale)
    loop.clock = RateClock(1.0 / loop.dt, realtime=True)
    stack.callback(loop.stop)
    loop.clock.start()
    return loop


def drive(loop: TeleopLoop | JointCopyLoop, seconds: float | None,
          on_tick: Callable[[Tick], None] | None = None) -> SessionResult:
    """Tick until `seconds` of loop time (None: until Ctrl-C); the clock must be started.
    `on_tick` (e.g. a live view's `publish`) sees every tick."""
    start = time.perf_counter()
    ticks, stopped_by = 0, "time"
    try:
        while seconds is None or ticks * loop.dt < seconds:
            tick = loop.tick()
            if on_tick is not None:
                on_tick(tick)
            ticks += 1
    except KeyboardInterrupt:
        stopped_by = "interrupt"
    elapsed = time.perf_counter() - start
    return SessionResult(ticks, elapsed, ticks / elapsed if elapsed > 0 else 0.0,
                         loop.telemetry(), stopped_by, cue_line(loop))
