"""The follower's soft controller: joint PD plus inverse dynamics, at physics rate.

τ = Kp·(q* − q) + Kd·(q̇* − q̇) + M(q)·q̈* + c(q, q̇), where c holds gravity and Coriolis
terms. The inverse-dynamics feed-forward makes free-space tracking accurate, even for fast
hand motion, while the moderate PD gains keep the arm compliant: contact, payloads and
obstacles show up as a clear tracking error, which is the force cue that the leader renders.
Softness is a design parameter here, not an accident.
"""

from __future__ import annotations

import mujoco
import numpy as np

from acef.robots.model import RobotIndex, as_slice
from acef.robots.spec import RobotSpec


class SoftController:
    """PD + inverse dynamics on one robot's arm joints, saturated to each actuator's limit."""

    def __init__(self, spec: RobotSpec, index: RobotIndex, gain_scale: float = 1.0):
        self.kp = spec.kp * gain_scale
        self.kd = spec.kd * np.sqrt(gain_scale)
        self.index = index
        self._qpos, self._dof = as_slice(index.qpos), as_slice(index.dof)  # views, not copies
        self.limits = index.torque_limits
        self.torque = np.zeros(spec.dof)
        self._acc = np.zeros(0)
        self._inertial = np.zeros(0)

    def compute(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        q_target: np.ndarray,
        qd_target: np.ndarray,
        qdd_target: np.ndarray | None = None,
    ) -> np.ndarray:
        """Joint torques for the current state; M and `qfrc_bias` must be fresh (mj_step1)."""
        dof = self._dof
        q = data.qpos[self._qpos]
        qd = data.qvel[dof]
        tau = self.kp * (q_target - q) + self.kd * (qd_target - qd) + data.qfrc_bias[dof]
        if qdd_target is not None:
            if self._acc.size != model.nv:
                self._acc, self._inertial = np.zeros(model.nv), np.zeros(model.nv)
            self._acc[dof] = qdd_target
            mujoco.mj_mulM(model, data, self._inertial, self._acc)
            tau += self._inertial[dof]
        np.minimum(np.maximum(tau, -self.limits, out=self.torque), self.limits, out=self.torque)
        return self.torque
