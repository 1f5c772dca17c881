"""The EE target orientation from the wrist IMU, relative to a calibration pose.

At calibration the hand's IMU reading and the robot's TCP orientation are taken as matching.
Afterwards the hand's rotation since calibration, expressed in the leader's base frame, is
carried into the robot's base frame (through the workspace rotation) and applied to the TCP's
calibration orientation. Quaternions are wxyz.

The target is low-passed (`smoothing_s`, 20 ms in the loop): an IMU's sample-to-sample jitter
(±2 mrad) becomes joint-target jitter through the IK, and the controller's velocity and
acceleration feed-forward differentiate it twice; unfiltered, that torque noise made the
follower's fingers chatter on the table in every cue mode. A hand does not turn faster than
the filter follows.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np


def _quat(rotation: np.ndarray) -> np.ndarray:
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.asarray(rotation, dtype=float).reshape(-1))
    return quat


class OrientationMap:
    def __init__(self, robot_reference: np.ndarray, workspace_rotation: np.ndarray | None = None,
                 smoothing_s: float = 0.0, dt: float = 0.001):
        if not (math.isfinite(smoothing_s) and smoothing_s >= 0 and dt > 0):
            raise ValueError(f"need smoothing_s >= 0 and dt > 0, got {smoothing_s}, {dt}")
        self._blend = 1.0 - math.exp(-dt / smoothing_s) if smoothing_s > 0 else 1.0
        self._smoothed: np.ndarray | None = None
        self.robot_reference = np.asarray(robot_reference, dtype=float) / np.linalg.norm(
            robot_reference
        )
        rotation = np.eye(3) if workspace_rotation is None else workspace_rotation
        self._map = _quat(rotation)
        self._map_inv = np.empty(4)
        mujoco.mju_negQuat(self._map_inv, self._map)
        self._hand_reference_inv = np.array([1.0, 0.0, 0.0, 0.0])
        self._a, self._b, self._out = np.empty(4), np.empty(4), np.empty(4)

    def calibrate(self, hand_quat: np.ndarray) -> None:
        """The hand's current orientation now corresponds to the robot reference."""
        mujoco.mju_negQuat(self._hand_reference_inv, hand_quat / np.linalg.norm(hand_quat))
        self._smoothed = None

    def target(self, hand_quat: np.ndarray) -> np.ndarray:
        """Robot TCP target = M · (q_hand · q_ref⁻¹) · M⁻¹ · q_robot_reference."""
        a, b, out = self._a, self._b, self._out
        mujoco.mju_mulQuat(a, hand_quat, self._hand_reference_inv)  # hand delta, leader frame
        mujoco.mju_mulQuat(b, self._map, a)
        mujoco.mju_mulQuat(a, b, self._map_inv)  # the same delta in the robot frame
        mujoco.mju_mulQuat(out, a, self.robot_reference)
        out /= math.sqrt(float(out @ out))
        if self._blend >= 1.0:
            return out.copy()
        if self._smoothed is None:
            self._smoothed = out.copy()
        elif float(out @ self._smoothed) < 0.0:  # q and −q are one rotation: take the near one
            out *= -1.0
        smoothed = self._smoothed
        smoothed += self._blend * (out - smoothed)
        smoothed /= math.sqrt(float(smoothed @ smoothed))
        return smoothed.copy()


def gripper_command(trigger: float, deadband: float = 0.05) -> float:
    """Trigger travel in [0, 1] → gripper closure in [0, 1], with a small dead band at rest."""
    if not math.isfinite(trigger):
        return 0.0
    value = (float(trigger) - deadband) / (1.0 - deadband)
    return min(max(value, 0.0), 1.0)
