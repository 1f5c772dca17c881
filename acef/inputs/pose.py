"""The EE pose target that a leader-less input moves, shared by its reader thread and the loop.

The reader thread (keys, HID reports) changes it; the control thread copies it once per tick.
A lock guards the few floats (uncontended it costs ~0.1 µs); the position is held inside the
robot's workspace box, so a held key cannot run the target away from where the IK can follow.
"""

from __future__ import annotations

import threading

import mujoco
import numpy as np

from acef.teleop.cartesian import CartesianCommand


class PoseTarget:
    def __init__(self, lower: np.ndarray, upper: np.ndarray):
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.lock = threading.Lock()
        self.home = (np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
        self.position = np.zeros(3)
        self.quat = np.array([1.0, 0.0, 0.0, 0.0])
        self.gripper = 0.0

    def reset(self, position: np.ndarray, quat: np.ndarray) -> None:
        """Back to this pose (kept as home), gripper open."""
        with self.lock:
            self.home = (np.array(position, dtype=float), np.array(quat, dtype=float))
            self.position = np.minimum(np.maximum(self.home[0], self.lower), self.upper)
            self.quat = self.home[1].copy()
            self.gripper = 0.0

    def go_home(self) -> None:
        self.reset(*self.home)

    def translate(self, delta: np.ndarray) -> None:
        """Move by `delta` (m, robot base frame), staying inside the workspace box."""
        with self.lock:
            self.position = np.minimum(np.maximum(self.position + delta, self.lower), self.upper)

    def rotate(self, rotation_vector: np.ndarray) -> None:
        """Turn by the axis·angle `rotation_vector` (rad, about the base frame's axes)."""
        angle = float(np.linalg.norm(rotation_vector))
        if angle == 0.0:
            return
        turn = np.empty(4)
        mujoco.mju_axisAngle2Quat(turn, rotation_vector / angle, angle)
        with self.lock:
            out = np.empty(4)
            mujoco.mju_mulQuat(out, turn, self.quat)
            self.quat = out / np.linalg.norm(out)

    def toggle_gripper(self) -> None:
        with self.lock:
            self.gripper = 0.0 if self.gripper > 0.5 else 1.0

    def command(self) -> CartesianCommand:
        """This instant's target, as copies (the loop keeps them in its `Tick`)."""
        with self.lock:
            return CartesianCommand(self.position.copy(), self.quat.copy(), self.gripper)
