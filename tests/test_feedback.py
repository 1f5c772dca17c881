"""The force-feedback factor and the virtual spring, against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from acef.feedback import VELOCITY_TERMS, FeedbackConfig, VirtualSpring, feedback_factor
from acef.retarget import WorkspaceMap

EXPECTED_H = {"v2": lambda v: v * v, "abs": abs, "exp": math.exp, "tanh": math.tanh}


@pytest.mark.parametrize("term", sorted(VELOCITY_TERMS))
def test_factor_matches_the_paper_formula(term):
    alpha, v_ref = 1e4, 0.02
    for deviation, speed in [(0.0, 0.0), (0.01, 0.0), (0.03, 0.1), (0.05, 0.5)]:
        h = EXPECTED_H[term](speed / v_ref)
        expected = math.sqrt(alpha * deviation**2 / (1 + h))
        got = feedback_factor(deviation, speed, alpha, v_ref, VELOCITY_TERMS[term])
        assert got == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("term", sorted(VELOCITY_TERMS))
def test_speed_lowers_the_factor(term):
    slow = feedback_factor(0.02, 0.0, 1e4, 0.02, VELOCITY_TERMS[term])
    fast = feedback_factor(0.02, 0.5, 1e4, 0.02, VELOCITY_TERMS[term])
    assert fast < slow


def _spring(**kw) -> VirtualSpring:
    ws = WorkspaceMap.anchored(np.zeros(3), np.zeros(3), 2.0)
    return VirtualSpring(FeedbackConfig(speed_hold_s=0.0, **kw), ws)


def test_blocked_follower_pushes_the_leader_back_up():
    """Target 2 cm below where the follower is stuck (the table): the cue points up."""
    spring = _spring()
    state = spring.update(np.array([0.5, 0.0, -0.02]), np.array([0.5, 0.0, 0.0]), np.zeros(3),
                          np.array([0.1, 0.0, 0.2]), np.zeros(3), 0.001)
    np.testing.assert_allclose(state.delta_ee, [0.0, 0.0, -0.02])
    # mapped back: -0.02 / scale 2 = -0.01 on the leader; virtual target 1 cm above the tip
    np.testing.assert_allclose(state.virtual_target, [0.1, 0.0, 0.21])
    assert state.factor == pytest.approx(20.0)  # sqrt(1e6) · 0.02
    np.testing.assert_allclose(state.force, [0.0, 0.0, 150.0 * 0.01], atol=1e-12)


def _force_at(spring: VirtualSpring, lag: float) -> np.ndarray:
    return spring.update(np.array([0.0, 0.0, -lag]), np.zeros(3), np.zeros(3), np.zeros(3),
                         np.zeros(3), 0.001).force


def test_the_cue_is_linear_in_the_error_from_a_millimetre_and_saturates():
    """Below 1/sqrt(alpha) = 1 mm the force grows with the square of the lag (the factor is
    still below 1), above it linearly with K, and it is capped at max_force."""
    spring = _spring()
    # K · f · offset on the leader (scale 2): f = 0.5 at 0.5 mm, then f >= 1
    assert _force_at(spring, 0.0005)[2] == pytest.approx(150.0 * 0.5 * 0.00025)
    linear = [_force_at(spring, lag)[2] for lag in (0.002, 0.004, 0.008)]
    np.testing.assert_allclose(linear, [150.0 * lag / 2 for lag in (0.002, 0.004, 0.008)])
    assert np.linalg.norm(_force_at(spring, 0.5)) == pytest.approx(4.0)


def test_disabled_feedback_renders_nothing_but_still_reports_the_error():
    spring = _spring(enabled=False)
    state = spring.update(np.array([0.0, 0.0, -0.03]), np.zeros(3), np.zeros(3), np.zeros(3),
                          np.zeros(3), 0.001)
    assert np.all(state.force == 0.0)
    assert state.factor > 0


def test_held_speed_keeps_regulating_through_a_turning_point():
    held = VirtualSpring(FeedbackConfig(speed_hold_s=0.15), WorkspaceMap())
    instant = VirtualSpring(FeedbackConfig(speed_hold_s=0.0), WorkspaceMap())
    lag = np.array([0.0, 0.03, 0.0])
    for spring in (held, instant):
        spring.update(lag, np.zeros(3), np.array([0.0, 1.0, 0.0]), np.zeros(3), np.zeros(3),
                      0.001)
    # the follower stops for an instant at the reversal, the lag is still there
    f_held = held.update(lag, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), 0.001)
    f_instant = instant.update(lag, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), 0.001)
    assert f_held.factor < 0.1 * f_instant.factor


def test_bad_config_is_refused():
    with pytest.raises(ValueError, match="unknown velocity term 'v3'"):
        FeedbackConfig(velocity_term="v3")
    with pytest.raises(ValueError, match="stiffness"):
        FeedbackConfig(stiffness=-1.0)
