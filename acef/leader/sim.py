"""Simulated leader arm: the MJCF of `mjcf.py` stepped by MuJoCo, standing in for the real one.

Each step runs `mj_step2` then `mj_step1`, so between steps the kinematics and velocities of
the *current* state are computed: the tip force is applied at the true tip, friction sees the
true velocity, and the properties read fresh values without another forward pass.
"""

import math

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from acef.leader.arm import LeaderArm
from acef.leader.mjcf import BODY_NAMES, TIP_SITE, leader_mjcf
from acef.leader.spec import LeaderSpec


class SimulatedLeader:
    """The leader in physics: motor torques (clipped), a hand force at the tip, joint friction."""

    def __init__(self, spec: LeaderSpec | None = None, timestep: float = 0.001) -> None:
        self.arm = LeaderArm(spec)
        self.spec = self.arm.spec
        fr, armature = self.spec.friction, self.spec.motor.armature
        # Friction is integrated explicitly (qfrc_applied); its steepest slope over the smallest
        # joint inertia (≥ armature) bounds the step that does not ring or blow up.
        slope = max(fr.coulomb) / fr.smoothing_velocity + max(fr.viscous)
        if timestep * slope / armature > 1.0:
            raise ValueError(
                f"timestep {timestep} s too large for the friction model: need "
                f"timestep <= armature / slope = {armature / slope:.3g} s"
            )
        self.model = mujoco.MjModel.from_xml_string(leader_mjcf(self.spec, timestep))
        self.data = mujoco.MjData(self.model)
        self._tip = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, TIP_SITE)
        self._tip_body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, BODY_NAMES[2])
        self._no_torque = np.zeros(3)
        self._vel6 = np.zeros(6)
        self.reset()

    def reset(self, q: ArrayLike | None = None, qd: ArrayLike | None = None) -> None:
        """Put the arm at rest (or moving at qd) in pose q (home, q = 0, by default); time 0."""
        mujoco.mj_resetData(self.model, self.data)
        if q is not None:
            self.data.qpos[:] = q
        if qd is not None:
            self.data.qvel[:] = qd
        mujoco.mj_step1(self.model, self.data)

    def step(self, tau_motor: ArrayLike, tip_force_world: ArrayLike | None = None) -> None:
        """Advance one physics step under motor torques (N·m) and a force (N) on the handle."""
        m, d = self.model, self.data
        tau = self.arm.clip_torque(tau_motor)
        if not math.isfinite(tau.dot(tau)):
            raise ValueError(f"non-finite motor torque {tau.tolist()}: the caller must refuse it")
        d.ctrl[:] = tau
        d.qfrc_applied[:] = -self.arm.friction_torque(d.qvel)
        if tip_force_world is not None:
            force = np.asarray(tip_force_world, dtype=np.float64)
            mujoco.mj_applyFT(m, d, force, self._no_torque, d.site_xpos[self._tip],
                              self._tip_body, d.qfrc_applied)
        mujoco.mj_step2(m, d)
        mujoco.mj_step1(m, d)

    @property
    def q(self) -> NDArray[np.float64]:
        """Joint angles (rad)."""
        return self.data.qpos.copy()

    @property
    def qd(self) -> NDArray[np.float64]:
        """Joint velocities (rad/s)."""
        return self.data.qvel.copy()

    @property
    def tip_position(self) -> NDArray[np.float64]:
        """Tip position (m) in the leader base (= world) frame."""
        return self.data.site_xpos[self._tip].copy()

    @property
    def tip_velocity(self) -> NDArray[np.float64]:
        """Tip linear velocity (m/s) in the leader base frame."""
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, self._tip,
                                 self._vel6, 0)
        return self._vel6[3:].copy()

    @property
    def time(self) -> float:
        """Simulated time (s) since the last reset."""
        return float(self.data.time)
