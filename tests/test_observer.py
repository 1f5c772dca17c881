"""The follower's contact-force estimate on the real simulated follower: the momentum observer
reads a known push at the TCP, stays quiet through fast free motion, and copes with a model as
wrong as a real arm's (a heavier model, friction it does not know, noisy readings)."""

from __future__ import annotations

import numpy as np
import pytest

from acef.errors import InputError
from acef.feedback.observer import MomentumObserver, ObserverConfig
from acef.robots.dynamics import ArmModel
from acef.robots.registry import get_spec
from acef.sim.follower import SimFollower
from acef.sim.model_error import EXACT, ModelError

SPEC = get_spec("panda")
NO_FRICTION = ModelError(friction_share=0.0, friction_min=0.0, torque_noise=0.0,
                         velocity_noise=0.0)  # only the mass is wrong


def _hold(follower: SimFollower, seconds: float, q: np.ndarray | None = None) -> np.ndarray:
    q = follower.q if q is None else q
    for _ in range(round(seconds / follower.dt)):
        follower.step(q, np.zeros_like(q))
    return follower.contact_force()


def _push(follower: SimFollower, force: np.ndarray) -> None:
    body = follower.model.site_bodyid[follower.index.tcp_site]
    follower.data.xfrc_applied[body, :3] = force


@pytest.mark.parametrize("push", [(0.0, 0.0, 15.0), (10.0, -6.0, 0.0), (-5.0, 4.0, -12.0)])
def test_a_known_push_at_the_tcp_is_read_in_size_and_direction(push):
    """The arm holds still (exact model); a force on the hand's body is estimated at the TCP
    (the body's origin is 0.1 m from the TCP: the wrench's force part is the same)."""
    follower = SimFollower(SPEC, model_error=EXACT)
    home = follower.q
    _hold(follower, 0.5, home)
    _push(follower, np.array(push))
    estimate = _hold(follower, 0.6, home)
    truth = np.array(push)
    assert np.linalg.norm(estimate - truth) < 0.05 * np.linalg.norm(truth), (estimate, truth)


def test_fast_free_motion_reads_no_contact_with_the_exact_model():
    """A 1 rad/s swing of the base and elbow: every term of the momentum balance matters
    (a stale mass matrix in Ṁ·q̇ read 7-13 N here)."""
    follower = SimFollower(SPEC, model_error=EXACT)
    home = follower.q
    _hold(follower, 0.5, home)
    worst = 0.0
    for k in range(1500):
        t = k * follower.dt
        q = home + np.array([0.4, 0.0, 0.3, 0.3, 0.0, 0.0, 0.0]) * np.sin(2.5 * t)
        qd = np.array([0.4, 0.0, 0.3, 0.3, 0.0, 0.0, 0.0]) * 2.5 * np.cos(2.5 * t)
        follower.step(q, qd)
        worst = max(worst, float(np.linalg.norm(follower.contact_force())))
    assert np.abs(follower.qd).max() > 0.5  # it really moved fast
    assert worst < 0.5, worst


def test_the_tare_fits_a_heavier_model_so_other_poses_read_no_phantom():
    """The estimator's model is 10 % heavier than the plant. The tare at the start pose fits
    that as κ = 1/1.1 − 1 of the model's bias torque, and a pose 30 cm lower reads ~0 — which
    a constant tare alone (κ = 0) does not."""
    follower = SimFollower(SPEC, model_error=NO_FRICTION)
    _hold(follower, 0.5)
    assert follower.observer.gravity_scale == pytest.approx(1 / 1.1 - 1, abs=0.005)
    low = SPEC.home + np.array([0.0, 0.5, 0.0, 0.4, 0.0, -0.1, 0.0])
    for s in np.linspace(0, 1, 1500):
        follower.step(SPEC.home + s * (low - SPEC.home), np.zeros(7))
    fitted = _hold(follower, 0.5, low)
    follower.observer.gravity_scale = 0.0
    constant = _hold(follower, 0.05, low)
    assert np.linalg.norm(fitted) < 0.3, fitted
    assert np.linalg.norm(constant) > 3 * np.linalg.norm(fitted) + 1.0, (constant, fitted)


def test_unmodelled_friction_is_not_read_as_contact_while_the_joints_slide():
    """The plant's joints carry Coulomb friction the estimator does not model: while they
    slide, the estimate shrinks by what the friction bound puts at the TCP. (Where a joint
    turns round its friction is static and the slack small, so the figure is the rms.)"""
    error = ModelError(mass_scale=1.0, torque_noise=0.0, velocity_noise=0.0)
    slack = SimFollower(SPEC, model_error=error)
    raw = SimFollower(SPEC, model_error=error, observer=ObserverConfig(
        friction_bound=(0.0,) * 7))  # no bound: the friction reads as a push
    worst = {}
    for name, follower in (("slack", slack), ("raw", raw)):
        _hold(follower, 0.5)
        read = []
        for k in range(1500):
            q = SPEC.home + np.array([0.3, 0.2, 0.0, 0.2, 0.0, 0.0, 0.0]) * np.sin(
                1.5 * k * follower.dt)
            follower.step(q, np.zeros(7))
            read.append(float(np.linalg.norm(follower.contact_force())))
        worst[name] = float(np.sqrt(np.mean(np.square(read))))
    assert worst["raw"] > 2.0, worst  # the friction is there to hide
    assert worst["slack"] < 0.4 * worst["raw"], worst


def test_a_push_on_an_arm_held_still_is_read_through_the_full_perturbation():
    follower = SimFollower(SPEC, seed=3)  # +10 % mass, unmodelled friction, noise
    home = follower.q
    _hold(follower, 0.5, home)
    _push(follower, np.array([0.0, 0.0, 20.0]))
    estimate = np.mean([_hold(follower, 0.01, home) for _ in range(60)], axis=0)
    assert estimate[2] > 12.0 and abs(estimate[0]) < 4.0 and abs(estimate[1]) < 4.0, estimate


def test_an_observer_gain_the_discrete_update_cannot_follow_is_refused():
    with pytest.raises(InputError, match="unstable at a 0.01 s period"):
        MomentumObserver(ArmModel(SPEC), 0.01, ObserverConfig(gain=150.0))
    with pytest.raises(InputError, match="friction_bound has 3 values for 7 joints"):
        MomentumObserver(ArmModel(SPEC), 0.001, ObserverConfig(friction_bound=(0.1,) * 3))


def test_the_reflex_stops_the_arm_where_it_was_only_when_armed():
    def pressed(stop: bool) -> SimFollower:
        follower = SimFollower(SPEC, model_error=EXACT, stop_on_reflex=stop)
        home = follower.q
        _hold(follower, 0.5, home)
        _push(follower, np.array([0.0, 0.0, 60.0]))  # over the Panda's 40 N contact limit
        _hold(follower, 0.3, home)
        return follower

    stopped, disarmed = pressed(True), pressed(False)
    for follower in (stopped, disarmed):
        assert follower.reflex is not None and follower.reflex.force > SPEC.contact_limit
    assert stopped.reflex.stopped and "the arm stopped and holds" in str(stopped.reflex)
    assert not disarmed.reflex.stopped and "would have" in str(disarmed.reflex)
    target = SPEC.home + 0.2
    for follower in (stopped, disarmed):
        _push(follower, np.zeros(3))
        _hold(follower, 0.8, target)
    # the push tripped it at once, at home: it stays there, whatever it is commanded
    assert np.abs(stopped.q - SPEC.home).max() < 0.02
    assert np.abs(disarmed.q - target).max() < 0.02  # it followed
