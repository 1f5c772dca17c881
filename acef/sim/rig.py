"""The leader side in simulation: the simulated leader arm with a simulated operator on it.

It is a `Leader` to the loop, exactly as the Dynamixel leader is, and the operator's trigger
(`GripperInput`) and true wrist orientation; the only extra is `advance(dt)`, which moves the
operator's hand and steps the leader's physics.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from acef.leader.reading import LeaderReading
from acef.leader.sim import SimulatedLeader
from acef.operator.hand import Hand
from acef.retarget.orientation import gripper_command


class SimOperator(Protocol):
    """A simulated person at the leader (`ScriptedOperator`, `ReactiveOperator`)."""

    hand: Hand
    label: str
    done: bool
    duration: float | None

    def force(self, tip: np.ndarray, tip_velocity: np.ndarray, dt: float) -> np.ndarray: ...

    def grip(self) -> float: ...

    def orientation(self) -> np.ndarray: ...


class SimLeaderRig:
    def __init__(self, leader: SimulatedLeader, operator: SimOperator):
        self.leader = leader
        self.operator = operator
        self._tau = np.zeros(3)
        self.stopped = False

    @property
    def label(self) -> str:
        return self.operator.label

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
            force = self.operator.force(self.leader.tip_position, self.leader.tip_velocity, step)
            self.leader.step(self._tau, force)

    def closure(self) -> float:
        """The operator's trigger (a `GripperInput`)."""
        return gripper_command(self.operator.grip())

    def orientation(self) -> np.ndarray:
        """The operator's true wrist orientation (what an ideal IMU would read)."""
        return self.operator.orientation()
