"""The nominal dynamics of one arm: what a sensorless estimator knows about the robot.

The arm and its gripper alone, base at the origin, built from the robot's spec: FK, the TCP's
Jacobian, inverse dynamics and the terms of the generalized momentum. Contacts and limits are
off, so everything the environment does shows up as a difference from this model. It is the
spec's model, never the simulator's scene: in simulation `mass_scale` makes it as wrong as a
real arm's identified model is (a heavier or lighter arm than the plant).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from acef.errors import InputError
from acef.robots.model import RobotIndex, as_slice, build_arm
from acef.robots.spec import RobotSpec

FRICTION_SPEED = 0.01  # rad/s: below this a joint's friction is not yet sliding friction


class ArmModel:
    """FK, Jacobian, inverse dynamics and momentum terms of the arm on its arm joints.

    `mass_scale` multiplies every arm body's mass and inertia (1: the spec's model).
    """

    def __init__(self, spec: RobotSpec, mass_scale: float = 1.0):
        if not (math.isfinite(mass_scale) and mass_scale > 0):
            raise InputError(f"model mass scale must be a positive number, got {mass_scale}")
        self.spec = spec
        self.model = build_arm(spec, with_gripper=True).compile()
        self.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        if mass_scale != 1.0:
            self.model.body_mass[1:] *= mass_scale
            self.model.body_inertia[1:] *= mass_scale
        self.data = mujoco.MjData(self.model)
        self.index = RobotIndex.find(self.model, spec)
        self._qpos, self._dof = as_slice(self.index.qpos), as_slice(self.index.dof)
        self.friction = self.model.dof_frictionloss[self._dof].copy()
        self._jac = np.zeros((6, self.model.nv))
        self._mass = np.zeros((self.model.nv, self.model.nv))
        self.data.qpos[self._qpos] = spec.home
        mujoco.mj_forward(self.model, self.data)

    def update(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Set the state; returns τ_model (arm joints): inverse dynamics plus the joints' dry
        friction while they move (smoothed below `FRICTION_SPEED`; at rest friction can hold
        anything up to its limit, which the dead band must cover). FK and Jacobian follow."""
        self.data.qpos[self._qpos] = q
        self.data.qvel[self._dof] = qd
        self.data.qacc[:] = 0.0
        self.data.qacc[self._dof] = qdd
        mujoco.mj_inverse(self.model, self.data)
        friction = self.friction * np.tanh(np.asarray(qd) / FRICTION_SPEED)
        return self.data.qfrc_inverse[self._dof] + friction

    def momentum_terms(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Set the state; returns M(q) on the arm joints and the torque the model's own
        dynamics exert besides the motors, passive forces (joint damping) minus bias
        (gravity, Coriolis): M·q̈ = τ_motor + τ_ext + that. FK and Jacobian follow."""
        d = self.data
        d.qpos[self._qpos] = q
        d.qvel[self._dof] = qd
        mujoco.mj_fwdPosition(self.model, d)
        mujoco.mj_fwdVelocity(self.model, d)
        mujoco.mj_fullM(self.model, d, self._mass)
        free = d.qfrc_passive[self._dof] - d.qfrc_bias[self._dof]
        return self._mass[self._dof][:, self._dof].copy(), free  # a copy: the next call overwrites

    def tcp_position(self) -> np.ndarray:
        return self.data.site_xpos[self.index.tcp_site].copy()

    def jacobian(self) -> np.ndarray:
        """The TCP's 6×n Jacobian (linear rows first) on the arm joints, at the last update."""
        mujoco.mj_jacSite(self.model, self.data, self._jac[:3], self._jac[3:],
                          self.index.tcp_site)
        return self._jac[:, self._dof]
