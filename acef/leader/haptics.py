"""Torque rendering on the leader: a Cartesian force at the tip plus compensation.

τ = Jᵀ·F + g(q) + f(q̇), saturated to the motor limit: the operator feels F and, with F = 0,
an arm that neither sags under gravity nor drags with friction.

Friction compensation sees the velocity through a dead band: the XM430 reports velocity in
quanta of 0.229 rpm (0.024 rad/s), so an arm at rest reads 0 or ±1 quantum, and compensating
that flips the yaw motor's current by ±0.12 A — a buzz under a still hand. Inside the band
there is no compensation; outside it the band is subtracted, so the torque stays continuous.
Non-finite values pass through (nothing is hidden): the loop refuses them before a motor
sees them.
"""

from __future__ import annotations

import numpy as np

from acef.leader.arm import LeaderArm

FRICTION_DEADBAND = 0.036  # rad/s: 1.5 velocity quanta of the XM430 (0.229 rpm)


class HapticRenderer:
    def __init__(self, arm: LeaderArm, friction_compensation: float = 1.0,
                 friction_deadband: float = FRICTION_DEADBAND):
        if not friction_deadband >= 0:
            raise ValueError(f"friction dead band must be >= 0 rad/s, got {friction_deadband}")
        self.arm = arm
        self.friction_compensation = friction_compensation
        self.friction_deadband = friction_deadband

    def torque(self, q: np.ndarray, qd: np.ndarray, tip_force: np.ndarray,
               jacobian: np.ndarray | None = None) -> np.ndarray:
        """Motor torques for a tip force at pose q; pass the tip Jacobian at q if it is known."""
        if jacobian is None:
            jacobian = self.arm.jacobian(q)
        qd = np.asarray(qd, dtype=float)
        moving = np.sign(qd) * np.maximum(np.abs(qd) - self.friction_deadband, 0.0)
        tau = (
            jacobian.T.dot(tip_force)
            + self.arm.gravity_torque(q)
            + self.friction_compensation * self.arm.friction_torque(moving)
        )
        return self.arm.clip_torque(tau)
