"""The leader side in simulation: a simulated leader with a simulated operator's hand on it.

`SimLeaderRig` is ACE-F's 3-DoF leader: a `Leader` to the loop, exactly as the Dynamixel
leader is, and the operator's trigger (`GripperInput`) and true wrist orientation (for the
IMU). `JointCopyRig` is the joint-copy replica: a `JointLeader` whose joints the loop copies;
the hand drags its handle by position and turns it by the wrist. The only extra of either is
`advance(dt)`, which moves the hand and steps the leader's physics; before each of the
operator's decisions it hands the operator a camera snapshot (`SceneCameras`), so the
operator sees the scene without holding the simulator.
"""

from __future__ import annotations

from typing import Protocol

import mujoco
import numpy as np

from acef.leader.reading import LeaderReading
from acef.leader.replica import SimulatedReplica
from acef.leader.sim import SimulatedLeader
from acef.operator.hand import Hand
from acef.retarget.orientation import gripper_command
from acef.sim.cameras import SceneCameras


class SimOperator(Protocol):
    """A simulated person at the leader (`ScriptedOperator`, `ReactiveOperator`)."""

    hand: Hand
    label: str
    done: bool
    duration: float | None

    def force(self, tip: np.ndarray, tip_velocity: np.ndarray, dt: float) -> np.ndarray: ...

    def grip(self) -> float: ...

    def orientation(self) -> np.ndarray: ...


class _Rig:
    """What both rigs share: the operator, its trigger and wrist, its camera views."""

    def __init__(self, operator: SimOperator, cameras: SceneCameras | None):
        self.operator = operator
        self.cameras = cameras
        self.stopped = False

    @property
    def label(self) -> str:
        return self.operator.label

    def _show(self, step: float) -> None:
        """A fresh view for an operator about to decide (reactive operators only)."""
        if self.cameras is not None and self.operator.view_due(step):
            self.operator.observe(self.cameras.snapshot())

    def closure(self) -> float:
        """The operator's trigger (a `GripperInput`)."""
        return gripper_command(self.operator.grip())

    def orientation(self) -> np.ndarray:
        """The operator's true wrist orientation (what an ideal IMU would read)."""
        return self.operator.orientation()


class SimLeaderRig(_Rig):
    def __init__(self, leader: SimulatedLeader, operator: SimOperator,
                 cameras: SceneCameras | None = None):
        super().__init__(operator, cameras)
        self.leader = leader
        self._tau = np.zeros(3)

    def read(self) -> LeaderReading:
        return LeaderReading(self.leader.q, self.leader.qd, self.leader.time)

    def command_torque(self, tau: np.ndarray) -> None:
        if not self.stopped:
            self._tau = tau

    def safe_stop(self) -> None:
        self._tau = np.zeros(3)
        self.stopped = True

    def rearm(self) -> None:
        self.stopped = False

    def advance(self, dt: float) -> None:
        """Move the hand along its script and step the leader's physics to cover `dt`."""
        step = float(self.leader.model.opt.timestep)
        for _ in range(max(1, round(dt / step))):
            self._show(step)
            force = self.operator.force(self.leader.tip_position, self.leader.tip_velocity, step)
            self.leader.step(self._tau, force)


class JointCopyRig(_Rig):
    """The replica in the operator's hand: a force at the handle towards the hand, a torque
    turning it to the hand's orientation (the wrist's yaw on the handle's home orientation)."""

    def __init__(self, replica: SimulatedReplica, operator: SimOperator,
                 cameras: SceneCameras | None = None):
        super().__init__(operator, cameras)
        self.replica = replica
        self._home = replica.handle_rotation
        self._wrist = np.empty(9)
        self._error = np.empty(4)
        self._rotvec = np.empty(3)

    def read(self) -> LeaderReading:
        return LeaderReading(self.replica.q, self.replica.qd, self.replica.time)

    def safe_stop(self) -> None:
        self.stopped = True  # a passive arm: nothing to switch off

    def advance(self, dt: float) -> None:
        r = self.replica
        step = float(r.model.opt.timestep)
        for _ in range(max(1, round(dt / step))):
            self._show(step)
            velocity, omega = r.handle_velocity()
            force = self.operator.force(r.handle_position, velocity, step)
            mujoco.mju_quat2Mat(self._wrist, self.operator.orientation())
            target = self._wrist.reshape(3, 3) @ self._home
            mujoco.mju_mat2Quat(self._error, (target @ r.handle_rotation.T).reshape(-1))
            mujoco.mju_quat2Vel(self._rotvec, self._error, 1.0)
            r.step(force, self.operator.hand.torque_on_handle(self._rotvec, omega))
