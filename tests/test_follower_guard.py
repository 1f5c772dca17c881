"""The motion guard every real follower sends through, the paper cue's deflection on a stiff
robot, and the joint velocities from fixed-rate reports."""

from __future__ import annotations

import numpy as np
import pytest

from acef.errors import InputError, SafetyStop
from acef.followers.guard import MotionGuard, MotionLimits, NonFiniteTarget, StartMismatch
from acef.followers.wrench import CueConfig, ReportDerivatives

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


def test_the_deflection_is_the_force_past_the_dead_band_over_the_stiffness():
    cue = CueConfig(stiffness=500.0, deadband=2.0)
    force = np.array([3.0, -4.0, 12.0])  # |F| = 13 N
    np.testing.assert_allclose(cue.deflection(force), force * (11.0 / 13.0) / 500.0)
    np.testing.assert_array_equal(cue.deflection(np.array([1.0, 1.0, -1.0])), np.zeros(3))


def test_derivatives_follow_the_frame_clock_not_the_arrival_jitter():
    period = 0.01
    t = np.arange(200) * period
    q = np.sin(t)[:, None] * np.ones(2)
    jitter = np.where(np.arange(200) % 2, 0.004, -0.004)  # late, early, late, ...
    steady, jittered = ReportDerivatives(q[0], period), ReportDerivatives(q[0], period)
    dropped = ReportDerivatives(q[0], period)  # report 100 never arrives
    for k in range(200):
        qd_a = steady.update(q[k], t[k]).copy()
        qd_b = jittered.update(q[k], t[k] + jitter[k]).copy()
        if k != 100:
            qd_c = dropped.update(q[k], t[k]).copy()
    np.testing.assert_allclose(qd_b, qd_a, atol=1e-6)
    assert steady.frame == dropped.frame == 199  # the gap counted as the frame it was
    np.testing.assert_allclose(qd_c, qd_a, atol=1e-3)
    assert qd_a[0] == pytest.approx(np.cos(t[-1]), abs=0.05)
