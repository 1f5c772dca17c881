"""Augmented differential IK: EE pose + base-yaw alignment + elbow-up + posture, within limits.

One call of `step` is one differential IK step (one QP) at the control rate, as in a teleop
loop: the solution moves towards the target as fast as the velocity limits allow, so an
unreachable target yields the nearest feasible motion, never a jump.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mink
import mujoco
import numpy as np

from acef.ik.qp import BoundedIK
from acef.ik.tasks import BaseYawTask, ElbowUpTask, HingePostureTask
from acef.robots.model import TABLE_PLANE, TCP_SITE, RobotIndex, compile_arm
from acef.robots.scene import TableLayout
from acef.robots.spec import RobotSpec


@dataclass(frozen=True)
class IKConfig:
    """Weights and limits of the augmented IK. Costs are relative to the EE position cost."""

    position_cost: float = 1.0
    orientation_cost: float = 0.5
    yaw_cost: float = 0.02
    elbow_cost: float = 0.05
    elbow_lift: float = 0.1
    posture_cost: float = 1e-3
    damping: float = 1e-4
    max_joint_velocity: float = 2.5
    solver: str = "bounded"  # acef's direct DAQP step (`acef.ik.qp`); or a qpsolvers name
    use_yaw: bool = True
    use_elbow: bool = True
    table_collision: bool = False


def base_yaw_alignment(
    spec: RobotSpec, model: mujoco.MjModel, index: RobotIndex
) -> tuple[float, float]:
    """(direction, offset) with q1 = direction·azimuth + offset along the base-yaw task.

    The direction is the sign of joint 1's axis (up or down); the offset is the spec's, or
    q1_home − direction·azimuth of the TCP at home when the spec leaves it out.
    """
    data = mujoco.MjData(model)
    data.qpos[index.qpos] = spec.home
    mujoco.mj_kinematics(model, data)
    direction = float(np.sign(data.xaxis[model.joint(spec.arm_joints[0]).id][2]) or 1.0)
    if spec.base_yaw_offset is not None:
        return direction, spec.base_yaw_offset
    p = data.site_xpos[index.tcp_site]
    return direction, float(spec.home[0] - direction * math.atan2(p[1], p[0]))


class AugmentedIK:
    """The paper's augmented IK on mink, for one robot, in the robot's base frame."""

    def __init__(
        self, spec: RobotSpec, config: IKConfig | None = None, table_top: float | None = None
    ):
        """`table_top`: the table's height in the robot's base frame, for the collision limit
        (default: the standard scene's, `TableLayout().table_top_in_base`)."""
        self.spec = spec
        self.config = config = config or IKConfig()
        if table_top is None:
            table_top = TableLayout().table_top_in_base
        self.model = compile_arm(spec, table_height=table_top if config.table_collision else None)
        self.index = RobotIndex.find(self.model, spec)
        self.configuration = mink.Configuration(self.model)
        self.ee_task = mink.FrameTask(
            TCP_SITE, "site", position_cost=config.position_cost,
            orientation_cost=config.orientation_cost,
        )
        self.posture_task = HingePostureTask(self.model, config.posture_cost)
        self.tasks: list[mink.Task] = [self.ee_task, self.posture_task]
        self.yaw_task: BaseYawTask | None = None
        self.elbow_task: ElbowUpTask | None = None
        self.yaw_direction, self.yaw_offset = base_yaw_alignment(spec, self.model, self.index)
        yaw_weight = spec.yaw_weight * config.yaw_cost
        if config.use_yaw and yaw_weight > 0:
            joint1 = self.model.joint(spec.arm_joints[0]).id
            self.yaw_task = BaseYawTask(
                self.model, joint1, self.yaw_offset, yaw_weight, self.yaw_direction
            )
            self.tasks.append(self.yaw_task)
        if config.use_elbow and spec.redundant and self.index.elbow_body is not None:
            self.elbow_task = ElbowUpTask(
                self.model,
                self.index.elbow_body,
                self._home_elbow_height() + config.elbow_lift,
                config.elbow_cost,
            )
            self.tasks.append(self.elbow_task)
        velocities = {
            self.model.joint(int(j)).name: config.max_joint_velocity
            for j in np.flatnonzero(np.isin(self.model.jnt_qposadr, self.index.qpos))
        }
        self.limits: list[mink.Limit] = [
            mink.ConfigurationLimit(self.model),
            mink.VelocityLimit(self.model, velocities),
        ]
        if config.table_collision:
            self.limits.append(self._table_limit())
        self.qp = BoundedIK(self.model, *self.limits[:2], others=self.limits[2:]) \
            if config.solver == "bounded" else None
        self.ee_task.set_target(mink.SE3.identity())  # updated in place by `step`
        self.no_solution = 0  # steps where the QP had no solution and the joints held
        self.reset(spec.home)

    def _home_elbow_height(self) -> float:
        data = mujoco.MjData(self.model)
        data.qpos[self.index.qpos] = self.spec.home
        mujoco.mj_kinematics(self.model, data)
        return float(data.xpos[self.index.elbow_body][2])

    def _table_limit(self) -> mink.CollisionAvoidanceLimit:
        """Keep the arm's links a little above the table plane that the IK model carries."""
        arm_geoms = [
            g for g in range(self.model.ngeom)
            if self.model.geom_bodyid[g] > 0 and self.model.geom_contype[g]
        ]
        return mink.CollisionAvoidanceLimit(
            self.model, [(arm_geoms, [TABLE_PLANE])], minimum_distance_from_collisions=0.01
        )

    def reset(self, q: np.ndarray) -> None:
        """Start from joint angles `q` (arm joints, spec order)."""
        full = self.model.qpos0.copy()
        full[self.index.qpos] = q
        self.configuration.update(full)
        self.posture_task.set_target(full)

    @property
    def q(self) -> np.ndarray:
        return self.configuration.q[self.index.qpos]

    def clamp(self, position: np.ndarray) -> np.ndarray:
        """A target outside the workspace box is moved to its nearest point inside."""
        return np.minimum(np.maximum(position, self.spec.workspace_min), self.spec.workspace_max)

    def step(self, position: np.ndarray, quat_wxyz: np.ndarray, dt: float) -> np.ndarray:
        """One IK step towards the TCP pose (base frame); returns the new arm joint angles."""
        square = float(quat_wxyz.dot(quat_wxyz))
        if not math.isfinite(square + float(position.dot(position))):
            raise ValueError(f"IK target must be finite, got {position} / {quat_wxyz}")
        if square < 1e-18:
            raise ValueError("IK target orientation is a zero quaternion")
        position = self.clamp(position)
        target = self.ee_task.transform_target_to_world
        target.wxyz_xyz[:4] = quat_wxyz / math.sqrt(square)
        target.wxyz_xyz[4:] = position
        if self.yaw_task is not None:
            self.yaw_task.set_target_position(position, float(self.q[0]))
        try:
            if self.qp is not None:
                velocity = self.qp.solve(self.configuration, self.tasks, dt, self.config.damping)
            else:
                velocity = mink.solve_ik(
                    self.configuration, self.tasks, dt, self.config.solver,
                    damping=self.config.damping, limits=self.limits,
                )
        except mink.NoSolutionFound:
            self.no_solution += 1
            return self.q  # hold: the nearest feasible motion is none
        self.configuration.integrate_inplace(velocity, dt)
        return self.q

    def tcp_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Current TCP position and wxyz quaternion of the IK's configuration (base frame)."""
        pose = self.configuration.get_transform_frame_to_world(TCP_SITE, "site")
        return pose.translation().copy(), pose.rotation().wxyz.copy()

