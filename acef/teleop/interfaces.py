"""The small interfaces between the loop and its parts, so simulated and real parts swap.

Shapes: the leader has 3 joints; positions in m, angles in rad, quaternions wxyz, forces in N,
torques in N·m. Frames: leader joint/tip quantities are in the leader's base frame; follower
quantities are in the robot's base frame.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from acef.leader.reading import LeaderReading

__all__ = ["Follower", "GripperInput", "HandInput", "Leader", "LeaderReading",
           "OrientationSource", "RemoteFollower"]


class Leader(Protocol):
    """The 3-DoF leader arm: joints in, motor torques out (sim: SimLeaderRig; hardware: bus)."""

    def read(self) -> LeaderReading: ...

    def command_torque(self, tau: np.ndarray) -> None:
        """Joint torques to render this tick (already compensated, saturated and finite)."""

    def safe_stop(self) -> None:
        """Torque off: called on every exit path and fault."""

    def rearm(self) -> None:
        """Torque on again after `safe_stop`, with the checks of a start (hardware: the pose
        against the calibration); the loop calls it only when a lost remote follower follows
        again."""


class OrientationSource(Protocol):
    """The wrist IMU: the operator's hand orientation (wxyz), already aligned to the hand."""

    def orientation(self) -> np.ndarray: ...


class GripperInput(Protocol):
    """A trigger or a glove, read as the gripper's closure in [0, 1] (0 open, 1 closed)."""

    def closure(self) -> float: ...


class HandInput(Protocol):
    """A glove on a dexterous hand: the hand's joint targets (rad, `HandSpec.joints` order).

    A gripper needs only the closure; a hand adds this vector. A stale glove keeps returning
    the last targets and says so in `telemetry`.
    """

    def targets(self) -> np.ndarray: ...

    def telemetry(self) -> dict: ...


class Follower(Protocol):
    """The robot: joint targets in, state out (sim: SimFollower; real robot: its own servo)."""

    dt: float

    def step(
        self, q_target: np.ndarray, qd_target: np.ndarray, qdd_target: np.ndarray | None = None
    ) -> None: ...

    def set_gripper(self, closure: float) -> None: ...

    def set_hand(self, targets: np.ndarray) -> None:
        """Hand joint targets (followers with a dexterous hand)."""

    def tcp_position(self) -> np.ndarray: ...

    def tcp_velocity(self) -> np.ndarray: ...

    def contact_force(self) -> np.ndarray:
        """The follower's estimate of the force the world exerts on it at the TCP (N, base
        frame; sim: its momentum observer; a real arm: its adapter's source, `contact_source`);
        the observer cue renders it."""


@runtime_checkable
class RemoteFollower(Protocol):
    """What a follower on another machine (`acef.link.LinkFollower`) adds to `Follower`: its
    state comes late or not at all, so it says how far the loop may trust it. (Only these
    members, so that `isinstance` does not hinge on the optional ones of `Follower`.)"""

    def cue_gain(self) -> float:
        """The share of the force cue to render, in [0, 1]: 1 while the state is fresh and the
        robot follows, fading to 0 as it goes stale, ramping back in when it returns."""

    def lost(self) -> bool:
        """The leader must be torque-off: the cue faded out; false again once the robot
        follows the leader anew."""

    def telemetry(self) -> dict:
        """The link's figures for the loop's summary."""
