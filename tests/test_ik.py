"""The augmented IK: convergence, the base-yaw and elbow-up tasks, limits and bad targets."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from acef.ik import AugmentedIK, IKConfig
from acef.ik.bench import pose_errors
from acef.robots import builtin_robots, get_spec

ROBOTS = builtin_robots()
REDUNDANT = [n for n in ROBOTS if get_spec(n).redundant]
# The base-yaw and elbow-up tasks apply to arms with a vertical joint 1 and a named elbow (not
# to a humanoid's shoulder); the elbow test starts from the elbow folded down near the base,
# where a hand's palm 9 cm beside the flange keeps the Panda folded with or without the task.
YAWING = [n for n in REDUNDANT if get_spec(n).yaw_weight > 0]
ELBOWED = [n for n in YAWING if get_spec(n).elbow_joint and get_spec(n).hand is None]
DT = 0.002


def _fk(ik: AugmentedIK, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    data = mujoco.MjData(ik.model)
    data.qpos[ik.index.qpos] = q
    mujoco.mj_kinematics(ik.model, data)
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, data.site_xmat[ik.index.tcp_site])
    return data.site_xpos[ik.index.tcp_site].copy(), quat


@pytest.mark.parametrize("name", ROBOTS)
def test_converges_on_reachable_targets(name):
    """Targets are the FK of random configurations near home: reachable by construction."""
    spec = get_spec(name)
    ik = AugmentedIK(spec)
    rng = np.random.default_rng(1)
    for _ in range(3):
        target_pos, target_quat = _fk(ik, spec.home + rng.uniform(-0.25, 0.25, spec.dof))
        ik.reset(spec.home)
        for _ in range(1500):
            ik.step(target_pos, target_quat, DT)
        e_pos, e_rot = pose_errors(*ik.tcp_pose(), target_pos, target_quat)
        assert e_pos < 1e-3, f"{name}: {e_pos * 1e3:.2f} mm"
        assert math.degrees(e_rot) < 1.0, f"{name}: {math.degrees(e_rot):.2f} deg"


@pytest.mark.parametrize("name", YAWING)
def test_joint1_follows_target_azimuth(name):
    spec = get_spec(name)
    home_pos, home_quat = AugmentedIK(spec).tcp_pose()
    radius = float(np.hypot(*home_pos[:2]))
    errors = {}
    for use_yaw in (True, False):
        ik = AugmentedIK(spec, IKConfig(use_yaw=use_yaw))
        err = []
        for k in range(2500):
            azimuth = 0.6 * math.sin(2 * math.pi * k * DT / 5.0)
            target = np.array([radius * math.cos(azimuth), radius * math.sin(azimuth), home_pos[2]])
            turn, quat = np.empty(4), np.empty(4)
            mujoco.mju_axisAngle2Quat(turn, np.array([0.0, 0.0, 1.0]), azimuth)
            mujoco.mju_mulQuat(quat, turn, home_quat)
            ik.step(target, quat, DT)
            err.append(abs(ik.q[0] - (ik.yaw_direction * azimuth + ik.yaw_offset)))
        errors[use_yaw] = float(np.mean(err))
    assert errors[True] < 0.05, errors
    assert errors[True] < 0.5 * errors[False], errors


def _elbow_down_start(spec) -> np.ndarray:
    """Same TCP pose as home, elbow swung low: the IK with the elbow pulled down instead."""
    down = AugmentedIK(spec, IKConfig(elbow_lift=-0.3, elbow_cost=0.5))
    pos, quat = down.tcp_pose()
    for _ in range(2000):
        down.step(pos, quat, DT)
    return down.q.copy()


def _loop_near_base(ik: AugmentedIK, seconds: float = 4.0, loops: int = 3):
    """Swings ±70° around the base at 0.3 m radius, 0.1 m up, rolling the tool ±35°."""
    p0, q0 = ik.tcp_pose()
    t = np.arange(int(seconds * loops / DT)) * DT
    w = 2 * math.pi / seconds
    ease = np.minimum(1.0, t / 2.0)
    r0 = float(np.hypot(*p0[:2]))
    radius, azimuth = r0 + ease * (0.3 - r0), ease * 1.2 * np.sin(w * t)
    height = p0[2] + ease * (0.1 - p0[2])
    for k in range(t.size):
        yaw, roll = np.empty(4), np.empty(4)
        mujoco.mju_axisAngle2Quat(yaw, np.array([0.0, 0.0, 1.0]), azimuth[k])
        roll_angle = ease[k] * 0.6 * np.sin(2 * w * t[k])
        mujoco.mju_axisAngle2Quat(roll, np.array([1.0, 0.0, 0.0]), roll_angle)
        quat, out = np.empty(4), np.empty(4)
        mujoco.mju_mulQuat(quat, yaw, q0)
        mujoco.mju_mulQuat(out, roll, quat)
        a = azimuth[k]
        pos = np.array([radius[k] * math.cos(a), radius[k] * math.sin(a), height[k]])
        yield pos, out


def _min_elbow_height_last_loop(spec, use_elbow: bool, start: np.ndarray) -> float:
    ik = AugmentedIK(spec, IKConfig(use_elbow=use_elbow))
    targets = list(_loop_near_base(ik))
    ik.reset(start)
    heights = []
    for pos, quat in targets:
        ik.step(pos, quat, DT)
        heights.append(ik.configuration.data.xpos[ik.index.elbow_body, 2])
    return float(min(heights[-len(heights) // 3 :]))


ELBOW_THRESHOLD = 0.3  # m above the robot base


@pytest.mark.parametrize("name", ELBOWED)
def test_elbow_stays_up_with_the_elbow_task(name):
    spec = get_spec(name)
    assert _min_elbow_height_last_loop(spec, True, _elbow_down_start(spec)) > ELBOW_THRESHOLD


@pytest.mark.parametrize("name", ["kinova3", "jaco"])
def test_elbow_falls_without_the_elbow_task(name):
    """Where nothing else holds the elbow up, the arm folds it down near the base."""
    spec = get_spec(name)
    start = _elbow_down_start(spec)
    with_task = _min_elbow_height_last_loop(spec, True, start)
    without = _min_elbow_height_last_loop(spec, False, start)
    assert without < ELBOW_THRESHOLD < with_task, (without, with_task)


@pytest.mark.parametrize("name", ["panda", "ur5e"])
def test_unreachable_target_moves_smoothly_without_nan(name):
    spec = get_spec(name)
    config = IKConfig()
    ik = AugmentedIK(spec, config)
    _, quat = ik.tcp_pose()
    far = np.array([3.0, 2.0, 2.5])  # outside the workspace box and out of reach
    previous = ik.q.copy()
    for _ in range(1000):
        q = ik.step(far, quat, DT)
        assert np.all(np.isfinite(q))
        assert np.max(np.abs(q - previous)) <= config.max_joint_velocity * DT * 1.001
        previous = q.copy()
    pos, _ = ik.tcp_pose()
    box_point = np.clip(far, spec.workspace_min, spec.workspace_max)
    home_pos = AugmentedIK(spec).tcp_pose()[0]
    assert np.linalg.norm(pos - box_point) < np.linalg.norm(home_pos - box_point)


def test_workspace_box_clamps_targets():
    spec = get_spec("panda")
    ik = AugmentedIK(spec)
    clamped = ik.clamp(np.array([5.0, -5.0, -5.0]))
    np.testing.assert_allclose(clamped, [spec.workspace_max[0], spec.workspace_min[1],
                                         spec.workspace_min[2]])
    inside = np.array([0.5, 0.1, 0.2])
    np.testing.assert_allclose(ik.clamp(inside), inside)


def test_non_finite_target_is_refused():
    ik = AugmentedIK(get_spec("panda"))
    pos, quat = ik.tcp_pose()
    with pytest.raises(ValueError, match="finite"):
        ik.step(np.array([np.nan, 0.0, 0.0]), quat, DT)
    with pytest.raises(ValueError, match="zero quaternion"):
        ik.step(pos, np.zeros(4), DT)


def test_table_collision_limit_keeps_links_above_table():
    spec = get_spec("panda")
    ik = AugmentedIK(spec, IKConfig(table_collision=True))
    pos, quat = ik.tcp_pose()
    target = pos.copy()
    target[2] = -0.25  # well below the table top (-0.112 in the base frame)
    for _ in range(1500):
        ik.step(target, quat, DT)
    assert ik.tcp_pose()[0][2] > -0.112


@pytest.mark.parametrize("name,collision", [("panda", False), ("ur5e", False),
                                            ("kinova3", True)])
def test_direct_daqp_step_matches_mink_and_qpsolvers(name, collision):
    """acef's bounded QP (limits as DAQP simple bounds) is the same problem as mink's: from
    the same configuration both take the same step, also where the limits are active."""
    spec = get_spec(name)
    fast = AugmentedIK(spec, IKConfig(table_collision=collision))
    reference = AugmentedIK(spec, IKConfig(table_collision=collision, solver="daqp"))
    pos0, quat = fast.tcp_pose()
    worst = 0.0
    for k in range(300):  # a fast reach down and sideways: velocity and table limits bind
        target = pos0 + np.array([0.25 * np.sin(k / 40), 0.2, -0.6 * k / 300])
        reference.configuration.update(fast.configuration.q.copy())
        q_fast = fast.step(target, quat, DT).copy()
        q_reference = reference.step(target, quat, DT)
        worst = max(worst, float(np.max(np.abs(q_fast - q_reference))))
    assert worst < 1e-9, worst
