"""The force the leader can render at its tip: the motors' torque limit, as newtons at the hand.

The renderer commands τ = Jᵀ·F + g(q) + f(q̇) and saturates it to ±torque_limit, so what is left
for the cue at joint i is the margin m_i = torque_limit − |g_i(q)| − k·coulomb_i: gravity
compensation takes |g_i| at that pose, and friction compensation takes up to its Coulomb
share once the joint moves (k = the renderer's `friction_compensation` gain; the share is
reserved whole because the operator's hand is moving when the cue matters; the viscous term,
0.01 N·m·s/rad, is left out: under 1 rad/s it takes less than 0.01 N·m).

Isotropic capacity, solved exactly: a force f·u loads joint i with f·J_i·u (J_i the Jacobian's
column i), and |J_i·u| ≤ ‖J_i‖ with equality along ±J_i. Over all unit u, joint i is worst
along J_i pushed the way gravity already loads it, where it saturates at f = m_i/‖J_i‖; the
minimum over directions of a minimum over joints is the minimum over joints of each one's
worst direction. Hence

    capacity(q) = min_i (torque_limit − |g_i| − k·coulomb_i) / ‖J_i‖,

with no sampling error; the tests hold it against a fine sphere sampling of `force_along`.

The working volume is where the operator's hand is during teleoperation (see `WORKING_BOX`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from acef.errors import InputError
from acef.leader.arm import WORKING_POSE, LeaderArm

JOINTS = ("base yaw", "shoulder", "elbow")

WORKING_BOX = ((0.08, 0.24), (-0.12, 0.12), (0.03, 0.36))
"""m, leader base frame, (x, y, z) ranges: where the hand works. The session starts the tip at
x = 0.16 m, y = 0 (`acef.assembly.builder.start_tip`), at a height of 0.148-0.358 m over the
built-in robots (their home height above the table, plus the 0.08 m pressing margin, over the
1.5 workspace scale, above the 0.03 m reach floor); the hand travels from there down to the
floor. Forward/back ±0.08 m and sideways ±0.12 m (0.12 m and 0.18 m of robot travel at scale
1.5) are a chosen margin around the start, not measured from the tasks."""

GRID_STEPS = (27, 61, 61)
"""Samples per joint (yaw, shoulder, elbow) across the joint limits for the workspace survey:
0.2 rad in yaw (capacity does not depend on yaw, only membership in the box does) and about
0.04 rad in pitch: about 100 000 poses, of which the box keeps about 10 000."""


def _margins(arm: LeaderArm, q: ArrayLike, friction_compensation: float) -> NDArray[np.float64]:
    """Torque per joint (N·m) left for the cue after gravity and Coulomb compensation, ≥ 0."""
    coulomb = np.asarray(arm.spec.friction.coulomb, dtype=float)
    left = arm.torque_limit - np.abs(arm.gravity_torque(q)) - friction_compensation * coulomb
    return np.maximum(left, 0.0)


@dataclass(frozen=True)
class PoseCapacity:
    """Isotropic capacity at one pose: `force` (N) in every direction; `joint` saturates first,
    pushed along the unit tip direction `worst_direction` (leader base frame)."""

    force: float
    joint: int
    worst_direction: NDArray[np.float64]

    @property
    def joint_name(self) -> str:
        return JOINTS[self.joint]


def pose_capacity(arm: LeaderArm, q: ArrayLike,
                  friction_compensation: float = 1.0) -> PoseCapacity:
    """The largest tip force renderable in every direction at pose q (exact, see the module)."""
    jacobian = arm.jacobian(q)
    margins = _margins(arm, q, friction_compensation)
    reach = np.linalg.norm(jacobian, axis=0)  # ‖J_i‖: N·m per N along the worst direction
    with np.errstate(divide="ignore"):
        per_joint = np.where(reach > 0.0, margins / np.where(reach > 0.0, reach, 1.0), np.inf)
    joint = int(np.argmin(per_joint))
    # The way that adds to gravity's load on that joint (either way when gravity takes none).
    sign = 1.0 if arm.gravity_torque(q)[joint] >= 0.0 else -1.0
    direction = sign * jacobian[:, joint] / reach[joint]
    return PoseCapacity(float(per_joint[joint]), joint, direction)


def force_along(arm: LeaderArm, q: ArrayLike, direction: ArrayLike,
                friction_compensation: float = 1.0) -> float:
    """The largest force (N) renderable at pose q along one direction (e.g. down: (0, 0, -1)):
    gravity's sign counts here, so pressing down and pulling up differ."""
    u = np.asarray(direction, dtype=float)
    norm = float(np.linalg.norm(u))
    if not (math.isfinite(norm) and norm > 0.0):
        raise InputError(f"force direction must be a finite non-zero 3-vector, got {direction}")
    a = arm.jacobian(q).T @ (u / norm)  # N·m per N at each joint
    g = arm.gravity_torque(q)
    coulomb = friction_compensation * np.asarray(arm.spec.friction.coulomb, dtype=float)
    limit = arm.torque_limit
    # |a_i f + g_i| + c_i ≤ limit, f ≥ 0: f ≤ (limit − c_i − sign(a_i) g_i) / |a_i|.
    room = np.maximum(limit - coulomb - np.sign(a) * g, 0.0)
    with np.errstate(divide="ignore"):
        per_joint = np.where(a != 0.0, room / np.where(a != 0.0, np.abs(a), 1.0), np.inf)
    return float(np.min(per_joint))


@dataclass(frozen=True)
class WorkspaceCapacity:
    """Isotropic capacity over the working volume's grid poses (N), and where it is least;
    `forces` holds one value per pose kept."""

    minimum: float
    p5: float
    median: float
    worst_q: NDArray[np.float64]
    worst_tip: NDArray[np.float64]
    worst_joint: int
    forces: NDArray[np.float64]
    torque_limit: float

    @property
    def poses(self) -> int:
        return int(self.forces.size)

    def fraction_below(self, cue_cap: float) -> float:
        """Share of the surveyed poses where a cue capped at `cue_cap` would be clipped."""
        return float(np.mean(self.forces < cue_cap))

    def summary(self) -> str:
        """One line: min, 5th percentile and median, and where the minimum is."""
        tip = ", ".join(f"{v:.3f}" for v in self.worst_tip)
        return (f"min {self.minimum:.2f} N, 5th percentile {self.p5:.2f} N, median "
                f"{self.median:.2f} N over {self.poses} poses; least at tip ({tip}) m, "
                f"limited by the {JOINTS[self.worst_joint]}")


def workspace_capacity(arm: LeaderArm, box: tuple[tuple[float, float], ...] = WORKING_BOX,
                       steps: tuple[int, int, int] = GRID_STEPS,
                       friction_compensation: float = 1.0) -> WorkspaceCapacity:
    """Survey the isotropic capacity over a joint grid within the limits whose tip lies in
    `box` ((x, y, z) ranges in m); raises InputError when no grid pose reaches the box.

    The yaw axis is vertical, along gravity: yawing rotates the tip and the Jacobian about z
    and leaves the gravity torques alone, so the capacity is computed once per pitch pair
    and the yaw samples only decide which rotated tips fall in the box."""
    yaws, shoulders, elbows = (np.linspace(lo, hi, n) for lo, hi, n in
                               zip(arm.joint_lower, arm.joint_upper, steps, strict=True))
    lo = np.array([b[0] for b in box])
    hi = np.array([b[1] for b in box])
    cos, sin = np.cos(yaws), np.sin(yaws)
    forces, poses, tips, joints = [], [], [], []
    for q1 in shoulders:
        for q2 in elbows:
            r, _, z = arm.fk((0.0, q1, q2))
            rotated = np.column_stack((r * cos, r * sin, np.full_like(yaws, z)))
            inside = np.all((rotated >= lo) & (rotated <= hi), axis=1)
            if not inside.any():
                continue
            cap = pose_capacity(arm, (0.0, q1, q2), friction_compensation)
            count = int(inside.sum())
            forces.append(np.full(count, cap.force))
            joints.append(np.full(count, cap.joint))
            poses.append(np.column_stack((yaws[inside], np.full(count, q1), np.full(count, q2))))
            tips.append(rotated[inside])
    if not forces:
        raise InputError(f"no pose of the joint grid puts the leader's tip in the box {box}; "
                         "give a box the arm reaches (see acef.leader.capacity.WORKING_BOX)")
    values = np.concatenate(forces)
    worst = int(np.argmin(values))
    return WorkspaceCapacity(
        float(values[worst]), float(np.percentile(values, 5)), float(np.median(values)),
        np.concatenate(poses)[worst], np.concatenate(tips)[worst],
        int(np.concatenate(joints)[worst]), values, arm.torque_limit)


def cue_cap_exceeds_capacity(cue_cap: float, arm: LeaderArm, q: ArrayLike = WORKING_POSE,
                             friction_compensation: float = 1.0) -> str | None:
    """None when a force cue capped at `cue_cap` (FeedbackConfig.max_force) can be rendered in
    every direction at pose q (default: the arm's working pose); else one line saying by how
    much it exceeds the capacity there, which joint saturates and what to change. Above the
    capacity the renderer's torque saturation clips the cue: it is felt weaker and bent off
    its direction. Raises InputError for a cap that is not a positive number."""
    if not (math.isfinite(cue_cap) and cue_cap > 0.0):
        raise InputError(f"force cue cap must be a positive number of newtons, got {cue_cap}")
    cap = pose_capacity(arm, q, friction_compensation)
    if cue_cap <= cap.force:
        return None
    pose = ", ".join(f"{v:.2f}" for v in np.asarray(q, dtype=float))
    return (f"force cue cap {cue_cap:.2f} N exceeds the leader's tip force capacity "
            f"{cap.force:.2f} N at q = ({pose}) rad (the {cap.joint_name} saturates at "
            f"{arm.torque_limit:.2f} N·m): lower max_force to {cap.force:.2f} N or less, or "
            "expect the cue to be clipped in some directions")
