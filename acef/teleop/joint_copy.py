"""The joint-copy loop (GELLO-style): the leader's joint angles are the follower's joint targets.

Why a loop of its own rather than a mode of `TeleopLoop`: a joint-copy leader has no IK, no
workspace map, no IMU and no motors to render a cue, so four of the seven stages of ACE-F's
tick do not exist for it. A branch or a pluggable "mapping" stage in `TeleopLoop.tick` would
put a test or an indirection on ACE-F's 1 kHz path and give every ACE-F part an unused
joint-copy twin. Instead this loop shares what both have (the `Follower` interface, the same
soft controller through `follower.step`, `TargetDerivatives`, `RateClock`, `StageTimes`,
`Tick`, `telemetry()`, `stop()`), so the builder, trials and sessions drive either loop alike.

Start-up safety, as GELLO's `run_env.py`: refuse to start when a leader joint is more than
`max_start_error` (0.8 rad) from the follower's, so the robot never lunges to a pose nobody
meant; then ramp the joint targets from the follower's pose to the leader's at `ramp_speed`;
after that every target step stays bounded by `max_speed`·dt (GELLO's xArm driver clamps each
step likewise), so a glitch on the bus cannot become a jump of the robot.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Protocol

import mujoco
import numpy as np

from acef.control.targets import TargetDerivatives
from acef.errors import NonFiniteError, SafetyStop
from acef.feedback.spring import FeedbackState
from acef.leader.reading import LeaderReading
from acef.teleop.clock import RateClock
from acef.teleop.interfaces import Follower, GripperInput
from acef.teleop.loop import OpenGripper, Simulated, Tick, _finite
from acef.teleop.telemetry import StageTimes

MAX_START_ERROR = 0.8  # rad: GELLO refuses to start beyond this joint disagreement
RAMP_SPEED = 0.5  # rad/s: joint-target speed while ramping to the leader's pose
MAX_SPEED = 2.5  # rad/s: largest joint-target speed ever commanded (the IK's limit too)

HandlePose = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]  # q → handle pos, rotation


class JointLeader(Protocol):
    """A joint-copy leader: the replica's joint angles (the follower's order), nothing out."""

    def read(self) -> LeaderReading: ...

    def safe_stop(self) -> None:
        """Called on every exit path (a replica read-only on its bus has nothing to stop)."""


class StartMismatchError(SafetyStop):
    """The leader's pose is too far from the follower's to start copying it."""


def check_start(q_leader: np.ndarray, q_follower: np.ndarray,
                bound: float = MAX_START_ERROR) -> None:
    """Refuse (StartMismatchError) when any joint disagrees by more than `bound` rad."""
    error = np.abs(np.asarray(q_leader, dtype=float) - np.asarray(q_follower, dtype=float))
    worst = int(np.argmax(error))
    if not np.isfinite(error).all() or error[worst] > bound:
        raise StartMismatchError(
            f"joint-copy leader and follower disagree by {error[worst]:.2f} rad at joint "
            f"{worst + 1} (bound {bound} rad); put the leader in the robot's pose "
            f"{np.round(q_follower, 2).tolist()} rad and start again"
        )


class JointTargets:
    """Joint targets from leader readings: a ramp from the follower's pose, then bounded steps."""

    def __init__(self, q_follower: np.ndarray, dt: float, ramp_speed: float = RAMP_SPEED,
                 max_speed: float = MAX_SPEED):
        self.target = np.array(q_follower, dtype=float)
        self._ramp_step = ramp_speed * dt
        self._max_step = max_speed * dt
        self.ramping = True

    def update(self, q_leader: np.ndarray) -> np.ndarray:
        step = self._ramp_step if self.ramping else self._max_step
        delta = q_leader - self.target
        self.target += np.minimum(np.maximum(delta, -step), step)
        if self.ramping and float(np.max(np.abs(q_leader - self.target))) < 1e-4:
            self.ramping = False
        return self.target


class JointCopyLoop:
    """One tick: read the leader's joints → bounded joint targets → follower (soft controller)."""

    def __init__(
        self,
        leader: JointLeader,
        follower: Follower,
        q_follower: np.ndarray,
        handle_pose: HandlePose,
        scale: float,
        gripper_input: GripperInput | None = None,
        simulated: Sequence[Simulated] = (),
        clock: RateClock | None = None,
        max_start_error: float = MAX_START_ERROR,
    ):
        """`q_follower`: the follower's joints now; `handle_pose`: the replica's kinematics,
        `scale` its size relative to the robot (for the Tick's robot-frame target)."""
        self.leader = leader
        self.follower = follower
        self.handle_pose = handle_pose
        self.scale = scale
        self.gripper_input = gripper_input or OpenGripper()
        self.simulated = list(simulated)
        self.dt = follower.dt
        self.clock = clock or RateClock(1.0 / self.dt, realtime=False)
        self.times = StageTimes()
        check_start(leader.read().q, q_follower, max_start_error)
        self.targets = JointTargets(q_follower, self.dt)
        self.derivatives = TargetDerivatives(q_follower, self.dt)
        self.sim_time = 0.0
        self._no_feedback = FeedbackState(np.zeros(3), 0.0, np.zeros(3), np.zeros(3))
        self._no_torque = np.zeros(0)

    def tick(self) -> Tick:
        t0 = time.perf_counter()
        reading = self.leader.read()
        gripper = self.gripper_input.closure()
        if not (_finite(reading.q) and math.isfinite(gripper)):
            self.stop()
            raise NonFiniteError("leader", "leader q", np.round(reading.q, 6).tolist())
        t1 = time.perf_counter()
        q_target = self.targets.update(reading.q).copy()
        t2 = time.perf_counter()
        self.follower.set_gripper(gripper)
        qd_target, qdd_target = self.derivatives.update(q_target)
        self.follower.step(q_target, qd_target, qdd_target)
        ee = self.follower.tcp_position()
        ee_velocity = self.follower.tcp_velocity()
        t3 = time.perf_counter()
        for part in self.simulated:
            part.advance(self.dt)
        t4 = time.perf_counter()
        self.times.add((t1 - t0, 0.0, t2 - t1, t3 - t2, 0.0, 0.0, t4 - t3))
        self.clock.wait(t4 - t0)
        self.sim_time += self.dt
        tip, rotation = self.handle_pose(reading.q)
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, rotation.reshape(-1))
        return Tick(self.sim_time, reading.q, tip, tip / self.scale, quat, q_target, gripper,
                    ee, ee_velocity, self._no_feedback, self._no_torque, t4 - t0)

    def telemetry(self) -> dict:
        """The loop's health, as `TeleopLoop.telemetry()` (no IK: nothing fails to solve)."""
        return {**self.clock.summary(), "ik_no_solution_ticks": 0,
                "stages": self.times.summary()}

    def stop(self) -> None:
        """Safe state: nothing to switch off on the leader; the follower holds its target."""
        self.leader.safe_stop()

