"""The Panda follower on panda-py's API, against a MuJoCo-backed stand-in that enforces the
library's semantics (FCI itself is not emulated: this is not a robot). The stand-in's names
and arities are checked against the real panda-py classes."""

from __future__ import annotations

import importlib
import inspect
import re
import time

import numpy as np
import pytest
from conftest import eventually

panda_py = pytest.importorskip("panda_py")

from acef.emulators import franka  # noqa: E402
from acef.followers.franka import PandaFollower  # noqa: E402
from acef.followers.guard import ControllerFault, MotionLimits, NonFiniteTarget, StartMismatch  # noqa: E402
from acef.ik.solver import AugmentedIK  # noqa: E402
from acef.robots.registry import get_spec  # noqa: E402
from acef.robots.scene import TableLayout  # noqa: E402

SPEC = get_spec("panda")
TICK = 0.002


@pytest.fixture
def robot():
    stand_in = franka.PandaStandIn(max_missed_cycles=10_000)  # a loaded host stalls threads
    yield stand_in
    stand_in.close()


def _arity(doc: str) -> int:
    arguments = re.search(r"\((.*?)\) ->", doc.splitlines()[0]).group(1)
    return len(re.findall(r"\w+: ", arguments)) - 1  # without self


@pytest.mark.parametrize("ours, theirs", [
    (franka.PandaStandIn, "Panda"), (franka.JointPosition, "controllers.JointPosition")])
def test_the_stand_in_has_panda_pys_methods_and_arities(ours, theirs):
    real = importlib.import_module("panda_py." + theirs.rsplit(".", 1)[0]) if "." in theirs \
        else panda_py
    real = getattr(real, theirs.rsplit(".", 1)[-1])
    for name, method in inspect.getmembers(ours, inspect.isfunction):
        if name.startswith("_") or name in ("stall", "mass_matrix", "record", "recorded",
                                            "close", "torque"):
            continue
        assert hasattr(real, name), name
        expected = _arity(getattr(real, name).__doc__)
        assert len(inspect.signature(method).parameters) - 1 == expected, name


def _drive(follower, q, seconds, qdd=None):
    for _ in range(round(seconds / TICK)):
        follower.step(q, np.zeros(7), qdd)
        time.sleep(TICK)


def test_names_libfrankas_estimate_as_its_contact_source(robot):
    with PandaFollower(SPEC, robot, franka.controllers, TICK) as follower:
        assert "O_F_ext_hat_K" in follower.contact_source


def test_follows_softly_and_close_stops_the_controller(robot):
    follower = PandaFollower(SPEC, robot, franka.controllers, TICK)
    target = robot.q + np.array([0.2, 0.1, 0, -0.1, 0, 0.1, 0])
    _drive(follower, target, 2.5)
    np.testing.assert_allclose(robot.q, target, atol=0.02)
    assert robot.mode == franka.K_MOVE
    follower.close()
    assert robot.mode == franka.K_IDLE and robot.controller is None


def test_refuses_a_far_start_and_a_nonfinite_target(robot):
    follower = PandaFollower(SPEC, robot, franka.controllers, TICK)
    with pytest.raises(StartMismatch):
        follower.step(robot.q + 0.5, np.zeros(7))
    assert robot.controller is None  # never started
    _drive(follower, robot.q, 0.1)
    with pytest.raises(NonFiniteTarget):
        follower.step(np.full(7, np.nan), np.zeros(7))
    assert robot.controller is None


def test_the_setpoint_carries_the_inertial_feedforward(robot):
    """PD + inverse dynamics robot-side: q_d = guard command + K⁻¹·M(q)·q̈* once the ramp is
    over (libfranka adds gravity; panda-py's JointPosition adds Coriolis)."""
    follower = PandaFollower(SPEC, robot, franka.controllers, TICK,
                             limits=MotionLimits(ramp_s=0.0, smoothing_s=0.0),
                             qdd_filter_s=0.0)
    q = robot.q
    qdd = np.array([2.0, -1.0, 0.5, 1.0, 0.0, -2.0, 1.0])
    follower.step(q, np.zeros(7), None)
    follower.step(q, np.zeros(7), qdd)
    offset = robot.controller.position - follower.guard.command
    expected = robot.mass_matrix() @ qdd / SPEC.kp
    np.testing.assert_allclose(offset, expected, rtol=0.05, atol=1e-5)
    assert np.abs(offset).max() > 1e-3  # not vanishingly small
    follower.close()


def test_contact_is_a_tracking_error_then_a_cartesian_reflex_in_words(robot):
    ik = AugmentedIK(SPEC)
    follower = PandaFollower(SPEC, robot, franka.controllers, TICK)
    position, quat = ik.tcp_pose()
    table = TableLayout().table_top_in_base
    lags, forces, fault = [], [], None
    try:
        for _ in range(round(12.0 / TICK)):
            position = position - np.array([0, 0, 0.05 * TICK])
            q = ik.step(np.maximum(position, [-1, -1, table - 0.2]), quat, TICK)
            follower.step(q, np.zeros(7))
            lags.append((ik.tcp_pose()[0] - follower.tcp_position())[2])
            forces.append((follower.contact_force(), robot.get_state().O_F_ext_hat_K[:3]))
            time.sleep(TICK)
    except ControllerFault as exc:
        fault = exc
    assert fault is not None and "cartesian_reflex" in str(fault) and "move the arm" in str(fault)
    assert min(lags) < -0.003  # before the reflex, the soft arm lagged below its target
    ours, libfranka = (np.array(f) for f in zip(*forces, strict=True))
    pressed = np.argmax(ours[:, 2])
    # the table pushes the robot up: +z on the robot, and libfranka's sign (the robot's push
    # on the environment) is the opposite
    assert ours[pressed, 2] > 20.0 and libfranka[pressed, 2] < -20.0
    assert ours[pressed, 2] > np.abs(ours[pressed, :2]).max()  # mostly the normal force


def test_the_missed_deadline_is_a_communication_constraints_violation():
    robot = franka.PandaStandIn(max_missed_cycles=20)
    try:
        follower = PandaFollower(SPEC, robot, franka.controllers, TICK)
        _drive(follower, robot.q, 0.2)
        robot.stall(0.1)  # 100 cycles without a packet
        with pytest.raises(ControllerFault, match="communication_constraints_violation"):
            _drive(follower, robot.q, 1.0)
        assert robot.mode == franka.K_REFLEX
        robot.recover()
        assert robot.mode == franka.K_IDLE
    finally:
        robot.close()


def test_a_joint_velocity_violation_is_caught_on_the_next_step(robot):
    follower = PandaFollower(SPEC, robot, franka.controllers, TICK)
    _drive(follower, robot.q, 0.1)
    robot.controller.set_stiffness(np.full(7, 80.0))  # what a bad gain would do, by hand
    robot.controller.set_damping(np.zeros(7))
    robot.controller.set_control(robot.q + np.array([0, 0, 0, 0, 0, 1.5, 0]))
    # asynchronous: the stand-in's thread stops on the error, which surfaces only when asked
    assert eventually(lambda: bool(robot.errors), timeout=5.0)
    with pytest.raises(ControllerFault, match="joint_velocity_violation|joint_reflex"):
        follower.step(robot.q, np.zeros(7))


def test_the_operators_noisy_stream_trips_no_reflex_past_the_ramp(robot):
    """The loop's q̈* is a second difference of IK solutions under IMU noise: its feed-forward,
    unfiltered and unbounded, tripped the joint reflex as the ramp ended."""
    from acef.assembly.session import sim_operator_on
    from acef.teleop.clock import RateClock

    follower = PandaFollower(SPEC, robot, franka.controllers, TICK)
    loop = sim_operator_on(follower, SPEC).loop
    loop.clock = RateClock(1 / TICK, realtime=True)
    loop.clock.start()
    try:
        for _ in range(round(2.0 / TICK)):
            loop.tick()
    finally:
        loop.stop()
        follower.close()
    assert follower.guard.elapsed > 1.5 and not robot.errors
