"""The UR follower: its receive side is the real ur_rtde RTDEReceiveInterface reading the
emulated controller's RTDE stream over TCP 30004 (the emulator in another process: ur_rtde
holds the GIL); its control side is the API-level stand-in, checked against the real
RTDEControlInterface's methods."""

from __future__ import annotations

import functools
import inspect
import re
import time
from collections.abc import Callable

import numpy as np
import pytest

rtde_control = pytest.importorskip("rtde_control")
rtde_receive = pytest.importorskip("rtde_receive")

from acef.emulators.process import EmulatorProcess, loopback_host  # noqa: E402
from acef.emulators.ur import RTDEControlStandIn  # noqa: E402
from acef.followers.guard import ControllerFault, LinkLost, NonFiniteTarget, StartMismatch  # noqa: E402
from acef.followers.ur import VARIABLES, URFollower  # noqa: E402
from acef.ik.solver import AugmentedIK  # noqa: E402
from acef.robots.registry import get_spec  # noqa: E402
from acef.robots.scene import TableLayout  # noqa: E402

SPEC = get_spec("ur5e")
TICK = 0.002


def _emulator() -> EmulatorProcess:
    return EmulatorProcess("acef.emulators.ur:UREmulator", spec="ur5e",
                           host=loopback_host(30004))


def _follower(emu: EmulatorProcess, **kwargs) -> URFollower:
    kwargs.setdefault("watchdog_hz", 1.0)  # a shared, loaded machine stalls; tested on its own
    receive = rtde_receive.RTDEReceiveInterface(emu.address["host"], 500.0, VARIABLES)
    return URFollower(SPEC, RTDEControlStandIn(emu), receive, TICK, **kwargs)


def _unless_starved(test: Callable[[], None]) -> Callable[[], None]:
    """Run `test` again (three tries in all) when the script stopped on its watchdog: with a
    1 s watchdog that means this host gave the command thread no CPU for a second, and the
    follower stopping then is it doing its job. Any other outcome is the test's own."""

    @functools.wraps(test)
    def run() -> None:
        for attempt in range(3):
            try:
                return test()
            except ControllerFault as fault:
                if "control script stopped" not in str(fault) or attempt == 2:
                    raise

    return run


def _drive(follower: URFollower, target: np.ndarray, seconds: float) -> None:
    for _ in range(round(seconds / TICK)):
        follower.step(target, np.zeros_like(target))
        time.sleep(TICK)


def _until_raises(follower, target, error, seconds=5.0):
    with pytest.raises(error) as info:  # the loop is what raises
        for _ in range(round(seconds / TICK)):
            follower.step(target, np.zeros_like(target))
            time.sleep(TICK)
    return info.value


def test_the_stand_in_has_the_real_interfaces_methods_and_arities():
    for name, method in inspect.getmembers(RTDEControlStandIn, inspect.isfunction):
        if name.startswith("_"):
            continue
        real = getattr(rtde_control.RTDEControlInterface, name)
        signature = real.__doc__.splitlines()[0]  # pybind: "name(self: ..., a: t, ...) -> r"
        arguments = re.search(r"\((.*)\)", signature).group(1)
        count = len([a for a in arguments.split(", ") if a]) - 1  # without self
        ours = len(inspect.signature(method).parameters) - 1
        assert ours == count, (name, signature)


@_unless_starved
def test_tracks_a_target_and_every_exit_stops_the_script():
    with _emulator() as emu:
        with _follower(emu) as follower:
            target = follower.q + np.array([0.1, -0.1, 0.1, 0, 0, 0.1])
            _drive(follower, target, 2.0)
            np.testing.assert_allclose(follower.q, target, atol=0.01)
            status = emu.call("status")
            assert status["servo_commands"] > 200 and status["program_running"]
        assert emu.call("status")["program_running"] is False  # stopScript on close


def test_refuses_a_far_first_target_and_never_sends_a_nonfinite_one():
    with _emulator() as emu, _follower(emu) as follower:
        with pytest.raises(StartMismatch, match="joint 1"):
            follower.step(follower.q + np.array([0.5, 0, 0, 0, 0, 0]), np.zeros(6))
        target = follower.q
        _drive(follower, target, 0.2)
        with pytest.raises(NonFiniteTarget):
            follower.step(np.full(6, np.inf), np.zeros(6))
        status = emu.call("status")
        assert status["nonfinite_commands"] == 0 and not status["program_running"]


@pytest.mark.parametrize("fault, words", [("protective_stop", "protective stop"),
                                          ("emergency_stop", "robot emergency stop")])
def test_a_safety_stop_stops_it_in_words(fault, words):
    with _emulator() as emu, _follower(emu) as follower:
        target = follower.q
        _drive(follower, target, 0.2)
        emu.call(fault)
        error = _until_raises(follower, target, ControllerFault)
        assert words in str(error) and ("teach pendant" in str(error) or "release" in str(error))


def test_an_unguarded_fast_servoj_is_a_protective_stop():
    with _emulator() as emu:
        control = RTDEControlStandIn(emu)
        q = np.array(emu.call("status")["q"])
        assert not control.servoJ((q + 0.3).tolist(), 0, 0, 0.002, 0.1, 300)
        status = emu.call("status")
        assert status["safety_mode"] == 3 and "speed" in status["stop_reason"]


def test_the_watchdog_stops_the_script_when_the_host_falls_silent():
    with _emulator() as emu:
        control = RTDEControlStandIn(emu)
        control.setWatchdog(20.0)
        time.sleep(0.3)  # no command, no kick
        assert not control.isProgramRunning()
        receive = rtde_receive.RTDEReceiveInterface(emu.address["host"], 500.0, VARIABLES)
        with pytest.raises(ControllerFault, match="control script stopped"):
            URFollower(SPEC, control, receive, TICK)
        receive.disconnect()


@_unless_starved
def test_a_lost_link_stops_it():
    with _emulator() as emu, _follower(emu) as follower:
        target = follower.q
        _drive(follower, target, 0.2)
        emu.call("drop_link")
        error = _until_raises(follower, target, LinkLost)
        assert "RTDE link is lost" in str(error)


@_unless_starved
def test_tcp_force_is_the_cue_when_pressing_on_the_table():
    """Pressing down on the table reads +z, the force the table exerts on the robot (the sign
    UR documents for actual_TCP_force), in size with the physics' contact force."""
    with _emulator() as emu, _follower(emu) as follower:
        assert "actual_TCP_force" in follower.contact_source
        ik = AugmentedIK(SPEC)
        ik.reset(follower.q)
        position, quat = ik.tcp_pose()
        table = TableLayout().table_top_in_base
        emu.call("record")
        rows, speed = [], 0.0
        for i in range(round(14.0 / TICK)):
            force = follower.contact_force()
            if force[2] < 15.0:
                wanted = 0.08 if position[2] > table + 0.05 else 0.004
                speed += float(np.clip(wanted - speed, -0.3 * TICK, 0.3 * TICK))
                position = position - np.array([0, 0, speed * TICK])
            q = ik.step(position, quat, TICK)
            follower.step(q, np.zeros(6))
            if i % 5 == 0:
                rows.append((time.perf_counter(), force[2], follower.tcp_position()[2]))
            time.sleep(TICK)
        truth = emu.call("recorded")
    rows = np.array(rows)
    true = np.interp(rows[:, 0], truth[:, 0], truth[:, 3])
    assert (true > 5.0).sum() > 100
    assert np.corrcoef(true, rows[:, 1])[0, 1] > 0.8
    held = true > 5.0
    assert np.median(rows[held, 1]) == pytest.approx(np.median(true[held]), rel=0.3)
    assert np.median(rows[held, 1]) > 5.0  # up, on the robot
