"""Both sides' safety logic, on explicit clocks: the robot's hold / align / ramp and the
leader's fade / let-go / re-arm. The same objects run in the server and in `LinkFollower`;
the process tests drive them through real sockets."""

from __future__ import annotations

import numpy as np
import pytest

from acef.errors import InputError
from acef.link.engage import EngageConfig, Engagement
from acef.link.watchdog import CueWatchdog

DT = 0.001
LOWER, UPPER = -np.full(3, 2.0), np.full(3, 2.0)
ZERO = np.zeros(3)


def run(engagement: Engagement, start: float, seconds: float, command=None,
        every: int = 1) -> tuple[float, list[np.ndarray], list[str]]:
    """Step at 1 kHz from `start`; a fresh `command` (a function of time) every `every`
    steps; returns the end time, the targets and the modes."""
    targets, modes = [], []
    n = round(seconds / DT)
    for i in range(n):
        now = start + i * DT
        if command is not None and i % every == 0:
            engagement.command(command(now), ZERO, ZERO, now)
        target, _, _ = engagement.update(now, DT)
        targets.append(target.copy())
        modes.append(engagement.mode)
    return start + n * DT, targets, modes


def test_the_robot_follows_then_holds_within_the_dead_time():
    e = Engagement(ZERO, LOWER, UPPER, EngageConfig(dead_time_s=0.1, ramp_s=0.05))
    moving = lambda t: np.array([0.1 * t, 0.0, 0.0])  # noqa: E731
    t, targets, modes = run(e, 0.0, 0.5, moving)
    assert modes[-1] == "follow" and targets[-1][0] == pytest.approx(moving(t - DT)[0])
    t, targets, modes = run(e, t, 0.3)  # the commands stop
    held = modes.index("hold")
    assert held * DT <= 0.1 + DT  # followed the last command for at most the dead time
    assert all(m == "hold" for m in modes[held:])
    assert np.ptp(np.array(targets[held:]), axis=0).max() == 0.0  # the target froze
    assert e.holds == 1 and e.worst_steps_following_stale <= 100


def test_after_a_hold_the_robot_waits_for_the_leader_then_ramps_in_without_a_jump():
    config = EngageConfig(dead_time_s=0.1, align_bound_rad=0.1, ramp_s=0.5)
    e = Engagement(ZERO, LOWER, UPPER, config)
    t, _, _ = run(e, 0.0, 0.2, lambda _: ZERO)
    t, _, _ = run(e, t, 0.2)  # link lost: hold at zero
    assert e.mode == "hold"
    far = np.array([0.4, 0.0, 0.0])  # the operator moved on meanwhile
    t, targets, modes = run(e, t, 0.5, lambda _: far)
    assert set(modes) == {"align"} and np.abs(targets).max() == 0.0  # it did not move
    assert e.align_error == pytest.approx(0.4)
    start = t  # the operator comes back within the bound, then moves on slowly
    back = lambda now: np.array([0.08 + 0.05 * (now - start), 0.0, 0.0])  # noqa: E731
    t, targets, modes = run(e, t, 1.0, back)
    assert modes[0] == "ramp" and modes[-1] == "follow" and e.engagements == 2
    x = np.array([p[0] for p in targets])
    ramp_speed = (0.08 + 0.05 * 0.5) / 0.5 + 0.05  # the gap closed over 0.5 s, plus the hand's
    assert np.abs(np.diff(x)).max() <= ramp_speed * DT + 1e-12  # a ramp, no jump
    assert x[-1] == pytest.approx(back(t - DT)[0])


def test_a_gap_below_the_dead_time_never_becomes_a_jump():
    config = EngageConfig(dead_time_s=0.1, ramp_s=0.01, max_joint_speed=2.5)
    e = Engagement(ZERO, LOWER, UPPER, config)
    t, before, _ = run(e, 0.0, 0.1, lambda _: ZERO)
    e.command(np.array([0.09, 0.0, 0.0]), ZERO, ZERO, t)  # 90 ms of motion in one message
    _, targets, _ = run(e, t, 0.05)
    steps = np.abs(np.diff([p[0] for p in before[-1:] + targets]))
    assert steps.max() <= 2.5 * DT + 1e-12 and targets[-1][0] == pytest.approx(0.09)


def test_targets_stay_inside_the_joint_limits():
    e = Engagement(ZERO, LOWER, UPPER, EngageConfig(ramp_s=0.01))
    run(e, 0.0, 0.05, lambda _: ZERO)
    _, targets, _ = run(e, 0.05, 2.0, lambda t: np.array([min(t, 0.09) * 30, 0.0, -3.0]))
    assert np.array(targets).min() >= -2.0 and np.array(targets).max() <= 2.0


def test_a_new_leader_must_align_like_any_other():
    e = Engagement(ZERO, LOWER, UPPER, EngageConfig())
    run(e, 0.0, 0.6, lambda _: ZERO)
    e.restart()
    _, targets, modes = run(e, 0.6, 0.2, lambda _: np.array([0.5, 0.0, 0.0]))
    assert set(modes) == {"align"} and np.abs(targets).max() == 0.0


def test_bad_server_parameters_are_refused():
    with pytest.raises(InputError, match="dead_time_s"):
        EngageConfig(dead_time_s=0.0)


def watch(w: CueWatchdog, start: float, seconds: float, good=None) -> tuple[float, list, list]:
    """Leader ticks at 1 kHz; `good(now)`: our time of the newest good state, or None."""
    gains, lost = [], []
    n = round(seconds / DT)
    for i in range(n):
        now = start + i * DT
        gains.append(w.update(now, None if good is None else good(now)))
        lost.append(w.lost)
    return start + n * DT, gains, lost


def test_the_cue_ramps_in_fades_when_stale_and_the_leader_lets_go():
    w = CueWatchdog(stale_s=0.05, ramp_s=0.1)
    t, gains, lost = watch(w, 0.0, 0.3, good=lambda now: now - 0.001)
    assert gains[0] == 0.0 and gains[-1] == 1.0 and not any(lost)  # ramped in
    assert max(np.diff(gains)) <= DT / 0.1 + 1e-9
    last_good = t - DT - 0.001
    t, gains, lost = watch(w, t, 0.3, good=lambda now: last_good)  # states stop
    ages = np.array([t - 0.3 + i * DT - last_good for i in range(len(gains))])
    assert all(g == 1.0 for g, a in zip(gains, ages, strict=True) if a < 0.05 - 1e-9)
    assert np.all(np.diff(gains) <= 0) and max(-np.diff(gains)) <= DT / 0.1 + 1e-9  # a fade
    first_lost = lost.index(True)
    assert ages[first_lost] == pytest.approx(0.15, abs=DT)  # torque off at stale + ramp
    assert gains[first_lost] == 0.0 and all(lost[first_lost:])
    assert w.losses == 1 and w.worst_age_armed_s < 0.15


def test_a_stalled_tick_lets_go_at_once():
    w = CueWatchdog(stale_s=0.05, ramp_s=0.1)
    watch(w, 0.0, 0.2, good=lambda now: now)
    assert w.update(0.2 + 0.4, 0.2) == 0.0 and w.lost  # the next tick came 400 ms late


def test_after_a_loss_good_states_re_arm_with_the_cue_ramping_from_zero():
    w = CueWatchdog(stale_s=0.05, ramp_s=0.1)
    t, _, _ = watch(w, 0.0, 0.2, good=lambda now: now)
    t, _, lost = watch(w, t, 0.3, good=lambda now: 0.2)
    assert lost[-1]
    t, gains, lost = watch(w, t, 0.2, good=lambda now: now)
    assert not lost[0] and gains[0] == 0.0 and gains[-1] == 1.0 and w.recoveries == 1
    assert max(np.diff(gains)) <= DT / 0.1 + 1e-9


def test_a_short_stale_spell_fades_and_comes_back_smoothly():
    w = CueWatchdog(stale_s=0.05, ramp_s=0.1)
    t, _, _ = watch(w, 0.0, 0.3, good=lambda now: now)
    t, gains_a, lost_a = watch(w, t, 0.1, good=lambda now: 0.3)  # 50 ms fresh, 50 ms fading
    t, gains_b, lost_b = watch(w, t, 0.2, good=lambda now: now)
    gains = gains_a + gains_b
    assert not any(lost_a + lost_b) and min(gains) == pytest.approx(0.5, abs=0.02)
    assert max(np.abs(np.diff(gains))) <= DT / 0.1 + 1e-9 and w.fades == 1
