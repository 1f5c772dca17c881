"""From the leader's tip to the robot's workspace: scale, rotation, offset, and a clutch.

The map is affine, p_robot = offset + scale · R · p_leader, so a displacement of the follower
maps back to the leader as Rᵀ · d / scale: the same map carries the force cue home.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from acef.errors import InputError


@dataclass
class WorkspaceMap:
    """Leader base frame → robot base frame."""

    scale: float = 1.5
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        if not np.isfinite(self.scale) or self.scale <= 0:
            raise InputError(f"workspace scale must be a positive number, got {self.scale}")
        self.rotation = np.asarray(self.rotation, dtype=float).reshape(3, 3)
        if not np.allclose(self.rotation @ self.rotation.T, np.eye(3), atol=1e-6):
            raise InputError("workspace rotation must be a rotation matrix (orthonormal)")
        self.offset = np.asarray(self.offset, dtype=float).reshape(3)

    @classmethod
    def anchored(
        cls, leader_point: np.ndarray, robot_point: np.ndarray, scale: float = 1.5,
        rotation: np.ndarray | None = None,
    ) -> WorkspaceMap:
        """The map that sends `leader_point` to `robot_point` (e.g. both home poses)."""
        rotation = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
        offset = np.asarray(robot_point) - scale * rotation @ np.asarray(leader_point)
        return cls(scale, rotation, offset)

    def to_robot(self, leader_point: np.ndarray) -> np.ndarray:
        return self.offset + self.scale * (self.rotation @ leader_point)

    def vector_to_leader(self, robot_vector: np.ndarray) -> np.ndarray:
        """A robot-frame displacement or force direction, expressed on the leader's scale."""
        return (self.rotation.T @ robot_vector) / self.scale

    def direction_to_robot(self, leader_vector: np.ndarray) -> np.ndarray:
        """A leader-frame force or direction in the robot's axes (rotated, not scaled)."""
        return self.rotation @ leader_vector


class Clutch:
    """Disengage to reposition the hand; re-engage without a jump in the robot target.

    While disengaged the robot target holds. On re-engaging, the map's offset is re-anchored
    so that the current leader tip maps exactly onto the held target.
    """

    def __init__(self, workspace: WorkspaceMap):
        self.workspace = workspace
        self.engaged = True
        self._held: np.ndarray | None = None

    def target(self, leader_point: np.ndarray) -> np.ndarray:
        if not self.engaged:
            assert self._held is not None
            return self._held
        return self.workspace.to_robot(leader_point)

    def disengage(self, leader_point: np.ndarray) -> None:
        if self.engaged:
            self._held = self.workspace.to_robot(leader_point)
            self.engaged = False

    def engage(self, leader_point: np.ndarray) -> None:
        if not self.engaged:
            assert self._held is not None
            ws = self.workspace
            ws.offset = self._held - ws.scale * (ws.rotation @ leader_point)
            self.engaged = True
