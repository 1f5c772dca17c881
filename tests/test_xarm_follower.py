"""The xArm follower through the real, unmodified xarm-python-sdk against the MuJoCo-backed
controller emulator, in its own process on its own loopback address (real sockets: commands
and the 30003 report). Every controller fault is injected, and the physical ones are caused.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from acef.emulators.process import EmulatorProcess, loopback_host
from acef.errors import DeviceError
from acef.followers.guard import (
    ControllerFault,
    LinkLost,
    MotionLimits,
    NonFiniteTarget,
    StartMismatch,
)
from acef.followers.wrench import CueConfig
from acef.followers.xarm import XArmFollower, error_words, open_api
from acef.ik.solver import AugmentedIK
from acef.robots.registry import get_spec
from acef.robots.scene import TableLayout

SPEC = get_spec("xarm7")
TICK = 0.002
STALE_S = 1.0  # generous: a shared, loaded machine stalls; the staleness test sets its own


def _emulator(robot: str = "xarm7", **kwargs) -> EmulatorProcess:
    return EmulatorProcess("acef.emulators.xarm:XArmEmulator", spec=robot,
                           host=loopback_host(30003), **kwargs)


@pytest.fixture(scope="module")
def emulator():
    with _emulator() as emu:
        yield emu


def _connect(emu: EmulatorProcess, spec=SPEC, **kwargs) -> XArmFollower:
    kwargs.setdefault("stale_s", STALE_S)
    return XArmFollower.connect(spec, emu.address["host"], emu.address["control_port"],
                                dt=TICK, **kwargs)


def _drive(follower: XArmFollower, target: np.ndarray, seconds: float) -> None:
    for _ in range(round(seconds / TICK)):
        follower.step(target, np.zeros_like(target))
        time.sleep(TICK)


def _until_raises(follower: XArmFollower, target: np.ndarray, error: type,
                  seconds: float = 5.0) -> BaseException:
    """Tick until the follower raises `error` (the test fails if it never does)."""
    with pytest.raises(error) as info:  # the loop is what raises
        for _ in range(round(seconds / TICK)):
            follower.step(target, np.zeros_like(target))
            time.sleep(TICK)
    return info.value


def test_connects_in_servo_mode_tracks_and_close_stops_the_arm(emulator):
    with _connect(emulator) as follower:
        status = emulator.call("status")
        assert status["enabled"] and status["mode"] == 1 and status["state"] == 2
        start = follower.q
        np.testing.assert_allclose(start, status["q"], atol=1e-4)
        target = start + np.array([0.15, -0.1, 0, 0.1, 0, 0, 0])
        _drive(follower, target, 2.0)
        np.testing.assert_allclose(follower.q, target, atol=0.01)
        np.testing.assert_allclose(emulator.call("status")["q"], target, atol=0.01)
        assert follower.telemetry()["worst_step_rad"] <= MotionLimits().max_speed / 250 + 1e-9
    status = emulator.call("status")
    assert status["state"] == 4 and status["error_code"] == 0  # stopped, not faulted


def test_refuses_a_first_target_far_from_the_robot(emulator):
    with _connect(emulator) as follower:
        before = emulator.call("status")["servo_commands"]
        far = follower.q + np.array([0, 0.6, 0, 0, 0, 0, 0])
        with pytest.raises(StartMismatch, match="joint 2"):
            follower.step(far, np.zeros(7))
        time.sleep(0.1)
        assert emulator.call("status")["servo_commands"] == before  # nothing was sent


def test_refuses_a_controller_of_another_arm(emulator):
    with pytest.raises(DeviceError, match="7 joints"):
        _connect(emulator, spec=get_spec("xarm6"))


@pytest.mark.parametrize("code, words", [(31, "Collision"), (23, "Joints Angle Exceed Limit"),
                                         (24, "Speed Exceeds Limit"), (1, "Emergency Stop")])
def test_an_injected_controller_error_stops_it_in_words(emulator, code, words):
    with _connect(emulator) as follower:
        target = follower.q
        _drive(follower, target, 0.2)
        emulator.call("raise_error", code)
        fault = _until_raises(follower, target, ControllerFault)
        assert f"C{code}" in str(fault) and words in str(fault)
        assert emulator.call("status")["state"] == 4
    # the next session clears the error and starts again
    with _connect(emulator) as follower:
        assert emulator.call("status")["error_code"] == 0
        _drive(follower, follower.q, 0.1)


def test_emulator_trips_over_speed_and_joint_limit_on_an_unguarded_sdk(emulator):
    """What the guard prevents, done by hand through the SDK: the controller's own faults."""
    host, port = emulator.address["host"], emulator.address["control_port"]
    api = open_api(host, port)
    try:
        api.clean_error()
        assert api.motion_enable(True) == 0 and api.set_mode(1) == 0 and api.set_state(0) == 0
        q = np.array(emulator.call("status")["q"])
        api.set_servo_angle_j((q + np.array([0.5, 0, 0, 0, 0, 0, 0])).tolist(), is_radian=True)
        assert api.get_err_warn_code()[1][0] == 24
        api.clean_error()
        api.motion_enable(True)
        api.set_state(0)
        beyond = q.copy()
        beyond[1] = 2.2  # joint 2's range ends at 2.094 rad
        api._arm._check_joint_limit = False  # the SDK checks its own table first
        api.set_servo_angle_j(beyond.tolist(), is_radian=True)
        assert api.get_err_warn_code()[1][0] == 23
    finally:
        api.clean_error()
        api.disconnect()


def test_a_lost_link_stops_it_and_the_arm_holds(emulator):
    with _connect(emulator, stale_s=0.1) as follower:
        target = follower.q + np.array([0.05, 0, 0, 0, 0, 0, 0])
        _drive(follower, target, 1.0)
        held = np.array(emulator.call("status")["q"])
        emulator.call("drop_link", 2.0)
        fault = _until_raises(follower, target, LinkLost)
        assert "link is lost" in str(fault)
        time.sleep(0.3)
        np.testing.assert_allclose(emulator.call("status")["q"], held, atol=2e-3)
    time.sleep(2.0)  # the link comes back for the other tests


def test_a_nonfinite_target_is_never_sent(emulator):
    with _connect(emulator) as follower:
        target = follower.q
        _drive(follower, target, 0.2)
        bad = target.copy()
        bad[3] = np.nan
        with pytest.raises(NonFiniteTarget):
            follower.step(bad, np.zeros(7))
        status = emulator.call("status")
        assert status["nonfinite_commands"] == 0 and status["state"] == 4


def test_error_words_name_the_code_and_the_fix():
    words = error_words(31)
    assert "C31" in words and "Collision" in words and "free it" in words


def _press(follower: XArmFollower, spec, stop_at_n: float, seconds: float = 16.0):
    """Down onto the table through the IK, slowly, until the estimated force reaches
    `stop_at_n`; then hold. Yields nothing; returns (times, estimates, tcp, fk) per tick."""
    ik = AugmentedIK(spec)
    ik.reset(follower.q)
    home, quat = ik.tcp_pose()
    table = TableLayout().table_top_in_base
    position = home.copy()
    rows = []
    speed = 0.0
    for i in range(round(seconds / TICK)):
        force = follower.contact_force()
        if force[2] < stop_at_n:  # a hand's speed changes smoothly: 0.3 m/s² at most
            wanted = 0.08 if position[2] > table + 0.04 else 0.004
            speed += float(np.clip(wanted - speed, -0.3 * TICK, 0.3 * TICK))
            position[2] -= speed * TICK
        else:
            speed = 0.0
        q = ik.step(position, quat, TICK)
        follower.step(q, np.zeros_like(q))
        if i % 5 == 0:
            state = follower.state()
            rows.append((time.perf_counter(), *force, *follower.tcp_position(), *state.tcp))
        time.sleep(TICK)
    return np.array(rows)


@pytest.mark.parametrize("robot", ["xarm6", "xarm7"])
def test_contact_force_from_joint_torques_follows_the_true_contact(robot):
    """Press on the table: the force the observer estimates from the reported torques points
    up (the table pushes the robot +z), grows and holds with the physics' contact force, and
    displaces the reported TCP by F/k_cue past the dead band (the paper cue mode)."""
    spec = get_spec(robot)
    with _emulator(robot) as emu:
        with _connect(emu, spec=spec) as follower:
            emu.call("record")
            rows = _press(follower, spec, stop_at_n=12.0)
        truth = emu.call("recorded")
        assert emu.call("status")["error_code"] == 0  # pressed gently: no collision
    t, estimate, tcp, fk = rows[:, 0], rows[:, 1:4], rows[:, 4:7], rows[:, 7:10]
    true = np.stack([np.interp(t, truth[:, 0], truth[:, k]) for k in (1, 2, 3)], axis=1)
    contact = true[:, 2] > 2.0
    assert contact.sum() > 150  # more than 1.5 s of contact
    assert np.corrcoef(true[:, 2], estimate[:, 2])[0, 1] > 0.9  # 0.99 on an idle host
    held = contact & (np.arange(len(t)) > np.argmax(contact) + 100)
    ratio = np.median(estimate[held, 2]) / np.median(true[held, 2])
    assert 0.8 < ratio < 1.2  # 0.98–0.99 on an idle host
    lift = tcp[held, 2] - fk[held, 2]  # the cue: the TCP reads above where the arm is
    deadband = CueConfig().deadband
    assert np.median(lift) == pytest.approx((np.median(estimate[held, 2]) - deadband) / 1000.0,
                                            rel=0.1)
    free = true[:, 2] < 0.1
    # free motion reads below the press (how far below depends on how loaded the host is:
    # stalls jerk the arm between two 100 Hz reports)
    assert np.percentile(np.linalg.norm(estimate[free], axis=1), 95) < 0.5 * np.median(
        estimate[held, 2])


def test_a_known_push_on_the_tool_is_estimated_in_direction_and_size(emulator):
    """A hand pushes the held arm's TCP with known forces: the momentum observer on the
    reported joint torques recovers each within 1 N and 5°, and lets go when the hand does."""
    with _connect(emulator) as follower:
        assert "momentum observer" in follower.contact_source
        assert follower.observer.config.gain * follower.report_period < 0.5  # stable update
        q = follower.q
        try:
            for push in ([0.0, 0.0, 10.0], [8.0, -6.0, 0.0], [-5.0, 4.0, -12.0]):
                emulator.call("push", push)
                _drive(follower, q, 1.0)
                found = np.mean([follower.contact_force() for _ in range(20)], axis=0)
                assert np.linalg.norm(found - push) < 1.0, (push, found)
                cosine = found @ push / (np.linalg.norm(found) * np.linalg.norm(push))
                assert cosine > np.cos(np.radians(5.0)), (push, found)
                emulator.call("push", [0.0, 0.0, 0.0])
                _drive(follower, q, 0.6)
                assert np.linalg.norm(follower.contact_force()) < 1.0
        finally:
            emulator.call("push", [0.0, 0.0, 0.0])


def test_pressing_hard_trips_the_collision_error(emulator):
    with _emulator() as emu, _connect(emu) as follower:
        fault = None
        try:
            _press(follower, SPEC, stop_at_n=1e9, seconds=12.0)
        except ControllerFault as exc:
            fault = exc
        assert fault is not None and "C31" in str(fault)
        assert emu.call("status")["state"] == 4
