"""The wrist IMU of a simulated operator: the true hand orientation plus noise and drift."""

from __future__ import annotations

import math
from collections.abc import Callable

import mujoco
import numpy as np


class SimulatedImu:
    """Reads `true_orientation()` (wxyz), adds white angular noise and a slow yaw drift.

    Yaw drift is what a magnetometer-free IMU does; roll and pitch stay gravity-referenced.
    """

    def __init__(
        self,
        true_orientation: Callable[[], np.ndarray],
        clock: Callable[[], float],
        noise_rad: float = 0.002,
        yaw_drift_rad_s: float = 0.0,
        seed: int = 0,
    ):
        self._true = true_orientation
        self._clock = clock
        self.noise_rad = noise_rad
        self.yaw_drift = yaw_drift_rad_s
        self._rng = np.random.default_rng(seed)
        self._error = np.empty(4)
        self._out = np.empty(4)
        self._z = np.array([0.0, 0.0, 1.0])

    def orientation(self) -> np.ndarray:
        rotvec = self._rng.normal(0.0, self.noise_rad, 3)
        rotvec[2] += self.yaw_drift * self._clock()
        angle = math.sqrt(rotvec.dot(rotvec))
        if angle < 1e-12:
            return np.asarray(self._true(), dtype=float).copy()
        mujoco.mju_axisAngle2Quat(self._error, rotvec / angle, angle)
        mujoco.mju_mulQuat(self._out, self._error, self._true())
        return self._out.copy()
