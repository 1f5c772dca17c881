"""Retargeting: the workspace map, the clutch, IMU orientation, the trigger."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from acef.retarget import Clutch, OrientationMap, WorkspaceMap, gripper_command

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _quat_axis(axis, angle) -> np.ndarray:
    q = np.empty(4)
    mujoco.mju_axisAngle2Quat(q, np.asarray(axis, dtype=float), angle)
    return q


def test_anchored_map_sends_leader_home_to_robot_home_and_scales_motion():
    ws = WorkspaceMap.anchored(np.array([0.16, 0.0, 0.2]), np.array([0.5, 0.0, 0.1]), 1.5,
                               _rot_z(np.pi / 2))
    np.testing.assert_allclose(ws.to_robot(np.array([0.16, 0.0, 0.2])), [0.5, 0.0, 0.1])
    # 1 cm forward on the leader = 1.5 cm along the robot's +y (rotated 90° about z)
    moved = ws.to_robot(np.array([0.17, 0.0, 0.2])) - np.array([0.5, 0.0, 0.1])
    np.testing.assert_allclose(moved, [0.0, 0.015, 0.0], atol=1e-12)
    np.testing.assert_allclose(ws.vector_to_leader(moved), [0.01, 0.0, 0.0], atol=1e-12)


def test_bad_map_parameters_are_refused():
    with pytest.raises(ValueError, match="scale"):
        WorkspaceMap(scale=0.0)
    with pytest.raises(ValueError, match="rotation"):
        WorkspaceMap(rotation=np.diag([1.0, 1.0, 2.0]))


def test_clutch_holds_while_disengaged_and_reengages_without_a_jump():
    ws = WorkspaceMap.anchored(np.zeros(3), np.array([0.5, 0.0, 0.2]), 2.0)
    clutch = Clutch(ws)
    before = clutch.target(np.array([0.01, 0.0, 0.0]))
    clutch.disengage(np.array([0.01, 0.0, 0.0]))
    held = clutch.target(np.array([0.2, 0.1, -0.1]))  # the hand repositions
    np.testing.assert_allclose(held, before)
    clutch.engage(np.array([0.2, 0.1, -0.1]))
    np.testing.assert_allclose(clutch.target(np.array([0.2, 0.1, -0.1])), before)
    after = clutch.target(np.array([0.21, 0.1, -0.1]))
    np.testing.assert_allclose(after - before, [0.02, 0.0, 0.0], atol=1e-12)


def test_orientation_is_relative_to_the_calibration_pose():
    robot_ref = _quat_axis([1.0, 0.0, 0.0], np.pi)  # tool pointing down
    omap = OrientationMap(robot_ref)
    hand_at_calibration = _quat_axis([0.3, 0.2, 0.9], 0.7)  # any mounting of the IMU
    omap.calibrate(hand_at_calibration)
    np.testing.assert_allclose(np.abs(omap.target(hand_at_calibration)), np.abs(robot_ref),
                               atol=1e-12)
    # the hand turns 30° about the vertical: so does the tool, in the robot's frame
    turn = _quat_axis([0.0, 0.0, 1.0], np.radians(30))
    hand_now = np.empty(4)
    mujoco.mju_mulQuat(hand_now, turn, hand_at_calibration)
    expected = np.empty(4)
    mujoco.mju_mulQuat(expected, turn, robot_ref)
    got = omap.target(hand_now)
    assert abs(abs(got @ expected) - 1.0) < 1e-12


def test_orientation_follows_the_workspace_rotation():
    omap = OrientationMap(np.array([1.0, 0.0, 0.0, 0.0]), _rot_z(np.pi / 2))
    omap.calibrate(np.array([1.0, 0.0, 0.0, 0.0]))
    roll_on_leader_x = _quat_axis([1.0, 0.0, 0.0], 0.4)
    # the leader's x axis is the robot's y axis
    expected = _quat_axis([0.0, 1.0, 0.0], 0.4)
    assert abs(abs(omap.target(roll_on_leader_x) @ expected) - 1.0) < 1e-12


def test_gripper_command_from_trigger():
    assert gripper_command(0.0) == 0.0
    assert gripper_command(0.04) == 0.0  # dead band
    assert gripper_command(1.0) == 1.0
    assert 0.45 < gripper_command(0.5) < 0.5
    assert gripper_command(float("nan")) == 0.0
    assert gripper_command(3.0) == 1.0


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return 2.0 * math.acos(min(1.0, abs(float(a @ b))))


def _about_z(angle: float) -> np.ndarray:
    return np.array([math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)])


def test_the_orientation_target_is_smoothed_against_imu_jitter_but_follows_a_turn():
    """20 ms at 1 kHz: ±2 mrad of per-sample jitter shrinks several-fold; a 0.3 rad turn of
    the hand is followed within 100 ms; q and −q (the same rotation) do not jump."""
    rng = np.random.default_rng(0)
    raw, smooth = OrientationMap(IDENTITY), OrientationMap(IDENTITY, smoothing_s=0.02, dt=0.001)
    for omap in (raw, smooth):
        omap.calibrate(IDENTITY)
    jitter = {"raw": [], "smooth": []}
    for _ in range(2000):
        noisy = IDENTITY + np.concatenate([[0.0], rng.normal(0.0, 0.001, 3)])
        noisy /= np.linalg.norm(noisy)
        for name, omap in (("raw", raw), ("smooth", smooth)):
            jitter[name].append(_angle(omap.target(noisy), IDENTITY))
    assert np.std(jitter["smooth"][500:]) < np.std(jitter["raw"][500:]) / 3
    turned = _about_z(0.3)
    first = smooth.target(turned)
    assert _angle(first, turned) > 0.25  # not there in one tick
    for k in range(99):
        target = smooth.target(-turned if k % 2 else turned)  # the sign flips every sample
        assert _angle(target, first) < 0.3  # never the long way round
        first = target
    assert _angle(target, turned) < 0.3 * 0.01
