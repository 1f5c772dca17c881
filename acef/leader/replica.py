"""The joint-copy leader (GELLO-style): a scaled kinematic replica of the follower arm.

GELLO builds, for each robot, a small passive arm with the robot's joint axes and link
proportions; its joint angles, read from hobby servos, are the robot's joint targets. So the
replica here is the follower's own arm model (any 6- or 7-DoF spec) with every length scaled
by `scale`: the handle (the replica's TCP) sits at `scale` × the robot's TCP for the same
joint angles, the joints, their limits and the redundancy are the robot's, and no IK is
needed. Its dynamics are a hobby servo's, not the robot's: light links, a little rotor
inertia, Coulomb friction and viscous damping in every joint, no motor torque (position is
read only). GELLO balances its arm (springs, counterweights), so the replica has no gravity.

`replica_model` builds the MuJoCo model; `ReplicaKinematics` gives the handle's pose for
joint angles (for a hardware replica too); `SimulatedReplica` steps it under the forces of a
hand on its handle; `ReplicaChain` describes a built replica's joints for its calibration.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from acef.robots.model import TCP_SITE, RobotIndex, build_arm, compile_arm
from acef.robots.spec import RobotSpec

STRIPPED = ("geoms", "meshes", "textures", "materials", "actuators", "sensors", "cameras",
            "lights", "tendons", "equalities", "excludes", "pairs")


@dataclass(frozen=True)
class ReplicaSpec:
    """A replica's build: length scale and per-joint servo dynamics (SI units)."""

    scale: float = 1.0 / 1.5  # the hand moves as much as on ACE-F (workspace scale 1.5)
    link_mass: float = 0.05  # kg per link: a 3D-printed link and its servo
    link_inertia: float = 5e-5  # kg·m² about each axis of a link's centre
    armature: float = 8e-4  # kg·m²: a hobby servo's rotor through its ~288:1 gearbox
    friction: float = 0.03  # N·m Coulomb friction per joint (back-driving the gearbox)
    damping: float = 0.01  # N·m·s/rad viscous damping per joint

    def __post_init__(self) -> None:
        for name in ("scale", "link_mass", "link_inertia", "armature"):
            if not getattr(self, name) > 0:
                raise ValueError(f"replica {name} must be > 0, got {getattr(self, name)}")
        if self.friction < 0 or self.damping < 0:
            raise ValueError("replica friction and damping must be >= 0")


@dataclass(frozen=True)
class JointRange:
    lower: tuple[float, ...]
    upper: tuple[float, ...]


@dataclass(frozen=True)
class ReplicaChain:
    """A replica as its calibration sees it: a name, and one motor per joint with the robot's
    limits (the replica's stops are the robot's)."""

    name: str
    joints: JointRange

    @classmethod
    def of(cls, robot: RobotSpec) -> ReplicaChain:
        model = compile_arm(robot)
        index = RobotIndex.find(model, robot)
        ids = [int(np.flatnonzero(model.jnt_qposadr == a)[0]) for a in index.qpos]
        ranges = model.jnt_range[ids]
        return cls(f"joint_copy_{robot.name}",
                   JointRange(tuple(map(float, ranges[:, 0])), tuple(map(float, ranges[:, 1]))))


def replica_model(robot: RobotSpec, replica: ReplicaSpec | None = None,
                  timestep: float = 0.001) -> mujoco.MjModel:
    """The replica of `robot`'s arm: its kinematics scaled, a servo's dynamics, no geoms."""
    r = replica or ReplicaSpec()
    arm = build_arm(robot, with_gripper=False)
    for kind in STRIPPED:
        for element in list(getattr(arm, kind)):
            arm.delete(element)
    for body in arm.bodies[1:]:
        body.pos = np.asarray(body.pos) * r.scale
        body.explicitinertial = True
        body.mass = r.link_mass
        body.ipos = np.asarray(body.ipos) * r.scale
        body.fullinertia = [np.nan] * 6
        body.inertia = [r.link_inertia] * 3
    for joint in arm.joints:
        joint.pos = np.asarray(joint.pos) * r.scale
        joint.damping = [r.damping, 0.0, 0.0]
        joint.frictionloss = r.friction
        joint.armature = r.armature
    for site in arm.sites:
        site.pos = np.asarray(site.pos) * r.scale
    arm.option.gravity = [0.0, 0.0, 0.0]
    arm.option.timestep = timestep
    arm.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    arm.modelname = f"{robot.name}_replica"
    return arm.compile()


class ReplicaKinematics:
    """The handle's pose (replica base frame) for joint angles: what the hand holds."""

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        self.data = mujoco.MjData(model)
        self.handle = model.site(TCP_SITE).id

    def handle_pose(self, q: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Handle position (m) and rotation matrix at joint angles `q`."""
        self.data.qpos[:] = q
        mujoco.mj_kinematics(self.model, self.data)
        return (self.data.site_xpos[self.handle].copy(),
                self.data.site_xmat[self.handle].reshape(3, 3).copy())


class SimulatedReplica:
    """The passive replica in physics, moved only by a force and a torque on its handle.

    Each step runs `mj_step2` then `mj_step1` (as `SimulatedLeader`), so between steps the
    handle's pose and velocity are those of the current state."""

    def __init__(self, robot: RobotSpec, replica: ReplicaSpec | None = None,
                 timestep: float = 0.001):
        self.spec = replica or ReplicaSpec()
        self.model = replica_model(robot, self.spec, timestep)
        self.data = mujoco.MjData(self.model)
        self.kinematics = ReplicaKinematics(self.model)
        self.handle = self.model.site(TCP_SITE).id
        self._handle_body = int(self.model.site_bodyid[self.handle])
        self._vel6 = np.zeros(6)
        self.reset(robot.home)

    def reset(self, q: ArrayLike) -> None:
        """At rest in pose `q`, time 0."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = q
        mujoco.mj_step1(self.model, self.data)

    def step(self, force: ArrayLike, torque: ArrayLike) -> None:
        """One physics step under a hand's force (N) and torque (N·m) at the handle (world)."""
        m, d = self.model, self.data
        d.qfrc_applied[:] = 0.0
        mujoco.mj_applyFT(m, d, np.asarray(force, dtype=float), np.asarray(torque, dtype=float),
                          d.site_xpos[self.handle], self._handle_body, d.qfrc_applied)
        mujoco.mj_step2(m, d)
        mujoco.mj_step1(m, d)  # positions and velocities of the new state, for the hand

    @property
    def q(self) -> NDArray[np.float64]:
        return self.data.qpos.copy()

    @property
    def qd(self) -> NDArray[np.float64]:
        return self.data.qvel.copy()

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def handle_position(self) -> NDArray[np.float64]:
        return self.data.site_xpos[self.handle].copy()

    @property
    def handle_rotation(self) -> NDArray[np.float64]:
        return self.data.site_xmat[self.handle].reshape(3, 3).copy()

    def handle_velocity(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Linear (m/s) and angular (rad/s) velocity of the handle, world frame."""
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, self.handle,
                                 self._vel6, 0)
        return self._vel6[3:].copy(), self._vel6[:3].copy()
