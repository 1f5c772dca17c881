"""The motion guard every real follower sends through, and the contact force from joint
torques (on a MuJoCo arm with a known force on its tool)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from acef.emulators.arm_plant import ArmPlant
from acef.errors import InputError, SafetyStop
from acef.followers.guard import MotionGuard, MotionLimits, NonFiniteTarget, StartMismatch
from acef.followers.wrench import ContactEstimate, CueConfig, ReportDerivatives
from acef.robots.dynamics import ArmModel
from acef.robots.registry import get_spec

DT = 0.004
LOWER, UPPER = -np.full(3, 2.0), np.full(3, 2.0)


def _guard(limits: MotionLimits | None = None, q0=(0.0, 0.0, 0.0)) -> MotionGuard:
    guard = MotionGuard(np.array(q0), LOWER, UPPER, DT,
                        limits or MotionLimits(ramp_s=0.0, smoothing_s=0.0))
    guard.check_start(np.array(q0), np.array(q0))
    return guard


def _run(guard: MotionGuard, target, steps: int) -> np.ndarray:
    return np.array([guard.next(np.asarray(target, float)) for _ in range(steps)])


def test_refuses_to_start_beyond_the_bound_and_names_the_joint():
    guard = MotionGuard(np.zeros(3), LOWER, UPPER, DT, MotionLimits(start_bound=0.3))
    with pytest.raises(StartMismatch, match="joint 2") as info:
        guard.check_start(np.array([0.1, 0.5, 0.0]), np.zeros(3))
    assert isinstance(info.value, SafetyStop)
    guard.check_start(np.array([0.1, 0.25, 0.0]), np.zeros(3))  # within the bound: starts
    assert guard.started


def test_each_step_respects_the_speed_and_acceleration_bounds():
    limits = MotionLimits(max_speed=1.0, max_accel=10.0, ramp_s=0.0, smoothing_s=0.0)
    commands = _run(_guard(limits), [1.5, -1.0, 0.2], 600)
    velocity = np.diff(np.vstack([np.zeros(3), commands]), axis=0) / DT
    assert np.max(np.abs(velocity)) <= 1.0 + 1e-9
    assert np.max(np.abs(np.diff(velocity, axis=0))) / DT <= 10.0 + 1e-6
    np.testing.assert_allclose(commands[-1], [1.5, -1.0, 0.2], atol=1e-9)  # arrives


def test_brakes_in_time_instead_of_overshooting():
    commands = _run(_guard(MotionLimits(max_speed=1.0, max_accel=5.0, ramp_s=0.0, smoothing_s=0.0)),
                    [0.5, 0.0, 0.0], 400)
    assert commands[:, 0].max() <= 0.5 + 5.0 * DT * DT  # within one acceleration quantum


def test_a_moving_target_is_tracked_at_its_speed_without_a_braking_lag():
    guard = _guard(MotionLimits(max_speed=1.0, max_accel=10.0, ramp_s=0.0, smoothing_s=0.0))
    targets = [np.array([0.5 * DT * k, 0.0, 0.0]) for k in range(1, 400)]  # 0.5 rad/s
    commands = np.array([guard.next(t) for t in targets])
    lag = targets[-1][0] - commands[-1, 0]
    assert abs(lag) < 1e-3  # braking to stop at each target would lag v²/2a = 12.5 mrad


def test_late_periods_count_but_never_as_a_leap():
    guard = _guard(MotionLimits(max_speed=1.0, max_accel=1e6, ramp_s=0.0, smoothing_s=0.0))
    first = guard.next(np.array([1.0, 0, 0]), elapsed=0.1)  # a 100 ms stall
    assert first[0] == pytest.approx(3 * DT * 1.0)  # counted as 3 periods at most


def test_ramp_starts_slowly_from_the_robot():
    limits = MotionLimits(max_speed=10.0, max_accel=1e6, ramp_s=1.0, start_bound=1.0,
                          smoothing_s=0.0)
    guard = _guard(limits)
    commands = _run(guard, [0.8, 0.0, 0.0], round(1.0 / DT))
    steps = np.diff(commands[:, 0])
    assert steps[0] < 0.1 * steps[len(steps) // 2]  # smoothstep: slow at first, then faster
    assert commands[-1, 0] == pytest.approx(0.8, abs=0.01)


def test_smoothing_takes_the_jitter_out_of_a_noisy_target():
    rng = np.random.default_rng(0)
    noisy = 0.2 + rng.normal(0.0, 0.002, (500, 3))
    smooth = _guard(MotionLimits(max_speed=5.0, max_accel=1e3, ramp_s=0.0, smoothing_s=0.03))
    raw = _guard(MotionLimits(max_speed=5.0, max_accel=1e3, ramp_s=0.0, smoothing_s=0.0))
    a = np.array([smooth.next(t) for t in noisy])[250:]
    b = np.array([raw.next(t) for t in noisy])[250:]
    assert np.std(np.diff(a, axis=0)) < 0.3 * np.std(np.diff(b, axis=0))
    assert np.mean(a) == pytest.approx(0.2, abs=0.002)


def test_targets_are_clamped_inside_the_joint_limits():
    commands = _run(_guard(MotionLimits(max_speed=5.0, ramp_s=0.0, smoothing_s=0.0)),
                    [5.0, -5.0, 0.0], 800)
    margin = MotionLimits().limit_margin
    assert commands[:, 0].max() == pytest.approx(2.0 - margin)
    assert commands[:, 1].min() == pytest.approx(-2.0 + margin)


def test_a_nonfinite_target_raises_and_is_never_returned():
    guard = _guard()
    guard.next(np.array([0.1, 0.0, 0.0]))
    with pytest.raises(NonFiniteTarget):
        guard.next(np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(NonFiniteTarget):
        guard.check_start(np.array([np.inf, 0.0, 0.0]), np.zeros(3))


def test_stopping_point_is_where_braking_ends():
    guard = _guard(MotionLimits(max_speed=1.0, max_accel=4.0, ramp_s=0.0, smoothing_s=0.0))
    _run(guard, [2.0, 0.0, 0.0], 200)  # cruising at 1 rad/s
    stop = guard.stopping_point()
    commands = _run(guard, stop, 300)
    assert commands[:, 0].max() <= stop[0] + 4.0 * DT * DT  # one acceleration quantum
    assert commands[-1, 0] == pytest.approx(stop[0])


def test_bad_limits_are_refused():
    with pytest.raises(InputError, match="max_speed"):
        MotionLimits(max_speed=0.0)
    with pytest.raises(InputError, match="stiffness"):
        CueConfig(stiffness=-1.0)


@pytest.mark.parametrize("robot", ["xarm6", "xarm7"])
def test_contact_estimate_recovers_a_known_force_on_the_tool(robot):
    """A MuJoCo arm held by a gravity-compensating servo while a known force pushes its TCP:
    the estimate from the torques the servo applied recovers that force."""
    spec = get_spec(robot)
    plant = ArmPlant(spec)
    plant.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS)
    hold = plant.q
    plant.law = lambda p: 400.0 * (hold - p.q) - 40.0 * p.qd + p.bias()
    force = np.array([4.0, -6.0, 12.0])
    body = plant.model.site_bodyid[plant.index.tcp_site]
    for _ in range(1500):
        plant.data.xfrc_applied[:] = 0.0
        mujoco.mj_applyFT(plant.model, plant.data, force, np.zeros(3),
                          plant.data.site_xpos[plant.index.tcp_site], body,
                          plant.data.qfrc_applied)
        plant.step()
        plant.data.qfrc_applied[:] = 0.0
    arm = ArmModel(spec)
    estimate = ContactEstimate(CueConfig(deadband=0.0), window=1)
    tau_model = arm.update(plant.q, plant.qd, np.zeros(spec.dof))
    found = estimate.update(estimate.raw(plant.tau, tau_model, arm.jacobian()))
    np.testing.assert_allclose(found, force, atol=0.3)
    assert estimate.deflection(found)[2] == pytest.approx(12.0 / CueConfig().stiffness, rel=0.05)


def test_derivatives_follow_the_frame_clock_not_the_arrival_jitter():
    period = 0.01
    t = np.arange(200) * period
    q = np.sin(t)[:, None] * np.ones(2)
    jitter = np.where(np.arange(200) % 2, 0.004, -0.004)  # late, early, late, ...
    steady, jittered = ReportDerivatives(q[0], period), ReportDerivatives(q[0], period)
    for k in range(200):
        qd_a, qdd_a = steady.update(q[k], t[k])
        qd_b, qdd_b = jittered.update(q[k], t[k] + jitter[k])
    np.testing.assert_allclose(qd_b, qd_a, atol=1e-6)
    np.testing.assert_allclose(qdd_b, qdd_a, atol=1e-4)
    assert qd_a[0] == pytest.approx(np.cos(t[-1]), abs=0.05)
