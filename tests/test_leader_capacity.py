"""Leader tip force capacity: exact at a pose, surveyed over the working box, in the doctor."""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
from pathlib import Path

import numpy as np
import pytest

from acef.devices import doctor
from acef.errors import InputError
from acef.feedback.spring import FeedbackConfig
from acef.leader import LeaderArm, load_leader_spec
from acef.leader.arm import WORKING_POSE
from acef.leader.capacity import (
    WORKING_BOX,
    cue_cap_exceeds_capacity,
    force_along,
    pose_capacity,
    workspace_capacity,
)
from acef.leader.haptics import HapticRenderer


def _arm(torque_limit: float | None = None, weightless: bool = False,
         coulomb: float | None = None) -> LeaderArm:
    spec = load_leader_spec()
    if torque_limit is not None:
        spec = dataclasses.replace(spec, motor=dataclasses.replace(spec.motor,
                                                                   torque_limit=torque_limit))
    if weightless:  # masses > 0 are required: a microgram leaves gravity torques ~1e-9 N·m
        links = spec.links
        spec = dataclasses.replace(spec, links=dataclasses.replace(
            links, **{n: dataclasses.replace(getattr(links, n), mass=1e-9)
                      for n in ("base", "upper_arm", "forearm")}))
    if coulomb is not None:
        spec = dataclasses.replace(spec, friction=dataclasses.replace(
            spec.friction, coulomb=(coulomb,) * 3))
    return LeaderArm(spec)


def _poses(arm: LeaderArm, n: int = 12) -> list[np.ndarray]:
    rng = np.random.default_rng(3)
    return [np.array(WORKING_POSE), *rng.uniform(arm.joint_lower, arm.joint_upper, (n, 3))]


def _renderer_clips(arm: LeaderArm, q: np.ndarray, force: np.ndarray) -> bool:
    """Whether the real renderer (at rest, no friction compensation) saturates this tip force."""
    renderer = HapticRenderer(arm, friction_compensation=0.0)
    wanted = arm.jacobian(q).T @ force + arm.gravity_torque(q)
    return not np.allclose(renderer.torque(q, np.zeros(3), force), wanted, rtol=0, atol=1e-12)


def test_the_capacity_along_the_worst_direction_brings_one_joint_exactly_to_its_limit() -> None:
    arm = LeaderArm()
    coulomb = np.array(arm.spec.friction.coulomb)
    for q in _poses(arm):
        cap = pose_capacity(arm, q)
        assert 0.0 < cap.force < math.inf
        force = cap.force * cap.worst_direction
        # Gravity and the Coulomb share of friction compensation ride on top of the cue.
        load = np.abs(arm.jacobian(q).T @ force + arm.gravity_torque(q)) + coulomb
        assert load[cap.joint] == pytest.approx(arm.torque_limit, abs=1e-12)
        assert np.all(load <= arm.torque_limit + 1e-12)
        over = np.abs(arm.jacobian(q).T @ (1.001 * force) + arm.gravity_torque(q)) + coulomb
        assert over[cap.joint] > arm.torque_limit


def test_without_friction_reserve_the_real_renderer_starts_clipping_at_the_capacity() -> None:
    arm = LeaderArm()
    for q in _poses(arm):
        cap = pose_capacity(arm, q, friction_compensation=0.0)
        force = cap.force * cap.worst_direction
        assert not _renderer_clips(arm, q, 0.999 * force)
        assert _renderer_clips(arm, q, 1.001 * force)


def test_no_direction_of_a_fine_sphere_sampling_is_weaker_than_the_isotropic_capacity() -> None:
    arm = LeaderArm()
    rng = np.random.default_rng(0)
    directions = rng.normal(size=(20_000, 3))
    for q in _poses(arm, 4):
        cap = pose_capacity(arm, q)
        along = np.array([force_along(arm, q, u) for u in directions])
        assert along.min() >= cap.force - 1e-12
        assert along.min() <= 1.01 * cap.force  # the sampling comes close to the exact value
        assert force_along(arm, q, cap.worst_direction) == pytest.approx(cap.force, rel=1e-12)


def test_force_along_a_direction_is_where_the_renderer_starts_clipping() -> None:
    arm = LeaderArm()
    q = np.array(WORKING_POSE)
    for u in ((0, 0, -1), (0, 0, 1), (1, 0, 0), (0, 1, 0), (1, -1, 1)):
        unit = np.array(u, dtype=float) / np.linalg.norm(u)
        f = force_along(arm, q, u, friction_compensation=0.0)
        assert not _renderer_clips(arm, q, 0.999 * f * unit)
        assert _renderer_clips(arm, q, 1.001 * f * unit)
    # Gravity loads the shoulder forward: pulling up and pressing down differ.
    assert force_along(arm, q, (0, 0, 1)) != pytest.approx(force_along(arm, q, (0, 0, -1)))
    with pytest.raises(InputError, match="non-zero 3-vector"):
        force_along(arm, q, (0, 0, 0))


def test_capacity_shrinks_with_the_torque_limit_proportionally_once_gravity_is_gone() -> None:
    strong, weak = LeaderArm(), _arm(torque_limit=0.6)
    for q in _poses(strong):
        full, half = pose_capacity(strong, q).force, pose_capacity(weak, q).force
        assert half < full / 2  # gravity's and friction's shares do not shrink with the limit
    free, free_weak = _arm(weightless=True, coulomb=0.0), _arm(0.6, weightless=True, coulomb=0.0)
    for q in _poses(free):
        ratio = pose_capacity(free, q).force / pose_capacity(free_weak, q).force
        assert ratio == pytest.approx(2.0, rel=1e-6)
    assert workspace_capacity(weak).minimum < workspace_capacity(strong).minimum


def test_capacity_does_not_depend_on_yaw() -> None:
    arm = LeaderArm()
    for q in _poses(arm):
        ref = pose_capacity(arm, (0.0, q[1], q[2])).force
        assert pose_capacity(arm, q).force == pytest.approx(ref, rel=1e-12)


def test_the_workspace_survey_matches_a_brute_force_walk_of_the_same_grid() -> None:
    arm = LeaderArm()
    steps = (9, 15, 15)
    survey = workspace_capacity(arm, steps=steps)
    lo, hi = np.array(WORKING_BOX).T
    found = []
    for q in itertools.product(*(np.linspace(a, b, n) for a, b, n in
                                 zip(arm.joint_lower, arm.joint_upper, steps, strict=True))):
        tip = arm.fk(q)
        if np.all(tip >= lo) and np.all(tip <= hi):
            found.append(pose_capacity(arm, q).force)
    assert survey.poses == len(found) > 0
    assert survey.minimum == pytest.approx(min(found), rel=1e-12)
    assert survey.median == pytest.approx(float(np.median(found)), rel=1e-12)
    assert survey.p5 == pytest.approx(float(np.percentile(found, 5)), rel=1e-12)
    assert np.allclose(arm.fk(survey.worst_q), survey.worst_tip, atol=1e-12)
    assert np.all(survey.worst_tip >= lo) and np.all(survey.worst_tip <= hi)
    assert pose_capacity(arm, survey.worst_q).force == pytest.approx(survey.minimum, rel=1e-12)
    with pytest.raises(InputError, match="no pose of the joint grid"):
        workspace_capacity(arm, box=((2.0, 3.0), (0.0, 1.0), (0.0, 1.0)))


def test_a_cue_cap_above_the_capacity_at_the_working_pose_is_named_in_one_line() -> None:
    arm = LeaderArm()
    cap = pose_capacity(arm, WORKING_POSE).force
    assert cue_cap_exceeds_capacity(0.99 * cap, arm) is None
    line = cue_cap_exceeds_capacity(1.01 * cap, arm)
    assert line is not None and "\n" not in line
    assert f"{1.01 * cap:.2f} N exceeds" in line and f"capacity {cap:.2f} N" in line
    assert "shoulder" in line or "elbow" in line or "base yaw" in line
    weak = _arm(torque_limit=0.4)
    assert cue_cap_exceeds_capacity(0.99 * cap, weak) is not None
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(InputError, match="positive number"):
            cue_cap_exceeds_capacity(bad, arm)


def test_the_doctor_reports_the_capacity_in_one_line(tmp_path: Path) -> None:
    checks = doctor.run_doctor(render=False, calibration_path=tmp_path / "none.json")
    (check,) = [c for c in checks if c.name == "leader tip force capacity"]
    survey = workspace_capacity(LeaderArm())
    assert check.status == "ok", check
    assert re.fullmatch(
        rf"min {survey.minimum:.1f} N, median {survey.median:.1f} N over the workspace "
        rf"\(XM430 at its torque limit 1.2 N·m\); the {FeedbackConfig().max_force:g} N cue cap "
        r"exceeds it at \d+% of the poses", check.detail)
    assert check.data["min_N"] == survey.minimum and check.data["median_N"] == survey.median
    assert "[ ok ] leader tip force capacity: min" in doctor.format_report(checks)
    # A cue cap above the median capacity clips the cue over most of the volume: a warning.
    weak = doctor.check_leader_capacity(_arm(torque_limit=0.5))
    assert weak.status == "warn" and "FeedbackConfig.max_force" in weak.fix
    assert weak.data["clipped_fraction"] > 0.5
    assert doctor.check_leader_capacity(cue_cap=1.01 * survey.median).status == "warn"
    assert doctor.check_leader_capacity(cue_cap=0.99 * survey.median).status == "ok"
