"""The teleoperation loop: one tick is the paper's Algorithm 1.

leader read → retarget (tip + IMU → EE target) → IK → follower command → follower state →
Δee and the contact estimate → the cue (`FeedbackConfig.mode`) → leader torque. Parts are
interchangeable behind the interfaces in
`acef.teleop.interfaces`; simulated parts are moved by `advance(dt)` at the end of the tick.

Every value that crosses a stage boundary is checked once per tick: a NaN or an infinity
(a sensor glitch, a bug) puts the leader in its safe state and stops the loop with a
`NonFiniteError` that names the stage and the value; it never reaches a motor.

With a `RemoteFollower` (the robot on another machine) the rendered force is scaled by its
`cue_gain`, and while it is `lost` the leader is torque-off; it is re-armed when the robot
follows again. The loop never waits for it: the follower's state is the newest that arrived.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from acef.control.targets import TargetDerivatives
from acef.errors import NonFiniteError
from acef.feedback.modes import Cue, make_cue
from acef.feedback.spring import FeedbackConfig, FeedbackState
from acef.ik.solver import AugmentedIK
from acef.leader.arm import LeaderArm
from acef.leader.haptics import HapticRenderer
from acef.retarget.orientation import OrientationMap
from acef.retarget.workspace import Clutch
from acef.teleop.clock import RateClock
from acef.teleop.interfaces import (
    Follower,
    GripperInput,
    HandInput,
    Leader,
    OrientationSource,
    RemoteFollower,
)
from acef.teleop.telemetry import StageTimes

ORIENTATION_SMOOTHING_S = 0.02  # the IMU's jitter off the target (`acef.retarget.orientation`)


class Simulated(Protocol):
    def advance(self, dt: float) -> None: ...


@dataclass
class Tick:
    """What one tick computed, for logging and recording (arrays are this tick's copies)."""

    time: float
    leader_q: np.ndarray
    tip: np.ndarray
    ee_target: np.ndarray
    ee_quat_target: np.ndarray
    q_target: np.ndarray
    gripper: float
    ee: np.ndarray
    ee_velocity: np.ndarray
    feedback: FeedbackState
    leader_torque: np.ndarray
    work_s: float
    hand: np.ndarray | None = None  # the hand's joint targets (a dexterous hand only)


class OpenGripper:
    """No trigger or glove attached: the gripper stays open."""

    def closure(self) -> float:
        return 0.0


def _finite(*values: np.ndarray) -> bool:
    """One check for several arrays: a sum of squares is finite only if every entry is (squares
    cannot cancel an infinity, and a NaN spreads). A plain loop: a generator and `sum` cost
    more than the dot products, and `v.dot(v)` half as much as `v @ v` on a 3-vector."""
    total = 0.0
    for v in values:
        total += v.dot(v)
    return math.isfinite(total)


class TeleopLoop:
    def __init__(
        self,
        leader: Leader,
        arm: LeaderArm,
        imu: OrientationSource,
        follower: Follower,
        ik: AugmentedIK,
        clutch: Clutch,
        orientation: OrientationMap,
        cue: Cue,
        gripper_input: GripperInput | None = None,
        simulated: Sequence[Simulated] = (),
        clock: RateClock | None = None,
        hand_input: HandInput | None = None,
    ):
        self.leader = leader
        self.arm = arm
        self.imu = imu
        self.follower = follower
        self.ik = ik
        self.clutch = clutch
        self.orientation = orientation
        self.cue = cue
        self.renderer = HapticRenderer(arm)
        self.gripper_input = gripper_input or OpenGripper()
        self.hand_input = hand_input
        self.simulated = list(simulated)
        self.dt = follower.dt
        self.clock = clock or RateClock(1.0 / self.dt, realtime=False)
        self.times = StageTimes()
        self.derivatives = TargetDerivatives(ik.q, self.dt)
        self.sim_time = 0.0
        self.remote = follower if isinstance(follower, RemoteFollower) else None
        self.leader_off = False  # torque off because the remote follower is lost
        self.leader_stops = 0

    @classmethod
    def anchored(
        cls,
        leader: Leader,
        arm: LeaderArm,
        imu: OrientationSource,
        follower: Follower,
        ik: AugmentedIK,
        clutch: Clutch,
        feedback: FeedbackConfig | None = None,
        gripper_input: GripperInput | None = None,
        simulated: Sequence[Simulated] = (),
        hand_input: HandInput | None = None,
    ) -> TeleopLoop:
        """The loop with the IMU's current reading as the robot's home orientation (the
        operator holds the calibration pose at start, so nothing jumps); the clutch's map is
        anchored likewise: `Clutch(WorkspaceMap.anchored(arm.fk(leader.read().q), home, s))`.

        Build the IK before arming a hardware leader: its bus watchdog (100 ms) must not see
        the host fall silent while the IK model compiles.
        """
        workspace = clutch.workspace
        orientation = OrientationMap(ik.tcp_pose()[1], workspace.rotation,
                                     ORIENTATION_SMOOTHING_S, follower.dt)
        orientation.calibrate(imu.orientation())
        cue = make_cue(feedback or FeedbackConfig(), workspace, ik.spec.contact_limit)
        return cls(leader, arm, imu, follower, ik, clutch, orientation, cue,
                   gripper_input=gripper_input, simulated=simulated, hand_input=hand_input)

    def tick(self) -> Tick:
        t0 = time.perf_counter()
        reading = self.leader.read()
        tip, jacobian = self.arm.fk_jacobian(reading.q)
        tip_velocity = jacobian.dot(reading.qd)
        t1 = time.perf_counter()
        ee_target = self.clutch.target(tip)
        quat_target = self.orientation.target(self.imu.orientation())
        gripper = self.gripper_input.closure()
        hand = self.hand_input.targets() if self.hand_input is not None else None
        if not (_finite(tip, tip_velocity, quat_target) and math.isfinite(gripper)
                and (hand is None or _finite(hand))):
            self._stop_on_nonfinite("leader/retarget", {
                "leader q": reading.q, "leader qd": reading.qd, "orientation": quat_target,
                "gripper": np.array([gripper]), "hand": np.zeros(0) if hand is None else hand})
        t2 = time.perf_counter()
        q_target = self.ik.step(ee_target, quat_target, self.dt)
        if not _finite(q_target):
            self._stop_on_nonfinite("ik", {"q_target": q_target})
        t3 = time.perf_counter()
        if hand is None:
            self.follower.set_gripper(gripper)
        else:
            self.follower.set_hand(hand)
        qd_target, qdd_target = self.derivatives.update(q_target)
        self.follower.step(q_target, qd_target, qdd_target)
        ee = self.follower.tcp_position()
        ee_velocity = self.follower.tcp_velocity()
        contact = self.follower.contact_force()
        if not _finite(ee, ee_velocity, contact):
            self._stop_on_nonfinite("follower", {"follower TCP": ee,
                                                 "follower TCP velocity": ee_velocity,
                                                 "follower contact estimate": contact})
        t4 = time.perf_counter()
        feedback = self.cue.update(ee_target, ee, ee_velocity, tip, tip_velocity, self.dt,
                                   contact)
        if self.remote is not None and (gain := self.remote.cue_gain()) < 1.0:
            feedback.force *= gain
        t5 = time.perf_counter()
        tau = self.renderer.torque(reading.q, reading.qd, feedback.force, jacobian)
        if not _finite(feedback.force, tau):
            self._stop_on_nonfinite("feedback/render", {"feedback force": feedback.force,
                                                        "leader torque": tau})
        if self.remote is None or not self._leader_off_while_lost():
            self.leader.command_torque(tau)
        t6 = time.perf_counter()
        for part in self.simulated:
            part.advance(self.dt)
        t7 = time.perf_counter()
        self.times.add((t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t6 - t5, t7 - t6))
        self.clock.wait(t7 - t0)
        self.sim_time += self.dt
        return Tick(
            self.sim_time, reading.q, tip, ee_target, quat_target, q_target, gripper, ee,
            ee_velocity, feedback, tau, t7 - t0, hand,
        )

    def _leader_off_while_lost(self) -> bool:
        """Torque off when the remote follower is lost, re-armed when it follows again."""
        lost = self.remote.lost()
        if lost != self.leader_off:
            if lost:
                self.leader.safe_stop()
                self.leader_stops += 1
            else:
                self.leader.rearm()
            self.leader_off = lost
        return lost

    def _stop_on_nonfinite(self, stage: str, values: dict[str, np.ndarray]) -> None:
        self.stop()
        name, value = next(((k, v) for k, v in values.items() if not _finite(v)),
                           next(iter(values.items())))
        raise NonFiniteError(stage, name, np.round(np.asarray(value, dtype=float), 6).tolist())

    def telemetry(self) -> dict:
        """The loop's health: clock figures, stage timings, IK ticks without a solution, and
        with a remote follower the link's figures and the leader's stops for it."""
        out = {
            **self.clock.summary(),
            "ik_no_solution_ticks": self.ik.no_solution,
            **(self.hand_input.telemetry() if self.hand_input is not None else {}),
            "stages": self.times.summary(),
        }
        if self.remote is not None:
            out["link"] = {**self.remote.telemetry(), "leader_stops": self.leader_stops}
        return out

    def stop(self) -> None:
        """Safe state: leader torque off; the follower holds its last target."""
        self.leader.safe_stop()
