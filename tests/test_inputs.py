"""Leader-less inputs as a person uses them: keys typed into a terminal, SpaceMouse reports.

The keyboard runs `acef teleop --input keyboard` on a pseudo-terminal. The SpaceMouse is
tested at its library's API level: pyspacemouse parses HID report bytes in the device's own
format (13 bytes: id 1 = six int16 axes, id 3 = button bits) handed to it by a stand-in for
easyhid's `Device` with easyhid's semantics (no /dev/hidraw here to emulate a device on).
"""

from __future__ import annotations

import re
import struct
import time

import numpy as np
import pytest

from acef.inputs import keyboard, spacemouse
from acef.inputs.trigger import DoubleSqueeze
from acef.view.browser import TerminalSession

TARGET = re.compile(r"target x=([-+.\d]+) y=([-+.\d]+) z=([-+.\d]+) m, gripper (\w+) \((\w+)\)")
FINAL = re.compile(r"final target \[(.+?)\] m, follower TCP \[(.+?)\] m")


def _targets(text: str) -> list[tuple[np.ndarray, str, str]]:
    return [(np.array([float(m[1]), float(m[2]), float(m[3])]), m[4], m[5])
            for m in TARGET.finditer(text)]


def test_keys_move_the_target_by_the_documented_step_and_the_robot_follows():
    assert keyboard.STEP_M == 0.005  # the README and the key help say 5 mm
    session = TerminalSession(["teleop", "--input", "keyboard", "--view", "none",
                               "--seconds", "120"])
    try:
        session.wait_for(r"\(home\)")
        session.send("wwwsa rr", pause_s=0.1)
        text = session.wait_for(r"\(r\)", count=2)
        time.sleep(1.5)  # let the follower get there
    finally:
        code = session.close()
    text = session.output
    assert code == 0, text
    seen = _targets(text)
    home = seen[0][0]
    assert seen[0][2] == "home"
    last, grip, _ = seen[-1]
    np.testing.assert_allclose(last - home, [2 * 0.005, 0.005, 2 * 0.005], atol=2e-4)
    assert grip == "closed"  # space toggled it
    final = FINAL.search(text)
    assert final, text
    target = np.array([float(v) for v in final[1].split(",")])
    tcp = np.array([float(v) for v in final[2].split(",")])
    np.testing.assert_allclose(target, last, atol=2e-4)
    assert np.linalg.norm(tcp - target) < 0.005, (tcp, target)
    assert "stopped by interrupt" in text  # q ends the session as Ctrl-C does


def test_terminal_input_decodes_letters_enter_space_and_arrows():
    assert keyboard.decode(b"wA \r\n\x1b[A\x1b[D") == [
        "w", "a", "space", "enter", "enter", "up", "left"]


def test_keyboard_needs_a_terminal(tmp_path):
    from acef.errors import InputError

    with (tmp_path / "f").open("w") as f, pytest.raises(InputError, match="terminal"):
        keyboard.KeyboardInput(np.full(3, -1.0), np.ones(3), fd=f.fileno())


class RecordedHid:
    """easyhid's `Device` as pyspacemouse uses it: open/close, non-blocking `read(size)` that
    gives the next report (a bytearray of `size`) or an empty one, HIDException when closed."""

    product_string, manufacturer_string, release_number, serial_number = (
        "SpaceMouse Wireless", "3Dconnexion", 0x0439, "")

    def __init__(self, reports: list[bytes]):
        self.reports = list(reports)
        self.is_open = False

    def open(self) -> None:
        self.is_open = True

    def close(self) -> None:
        self.is_open = False

    def read(self, size: int = 64, timeout: int | None = None) -> bytearray:
        from easyhid import HIDException

        if not self.is_open:
            raise HIDException("HIDDevice not open")
        if not self.reports:
            return bytearray()
        return bytearray(self.reports.pop(0)[:size].ljust(size, b"\0"))

    def feed(self, *reports: bytes) -> None:
        self.reports.extend(reports)


def motion(x=0, y=0, z=0, rx=0, ry=0, rz=0) -> bytes:
    """Report id 1 of a SpaceMouse Wireless: six little-endian int16, HID axes (+y towards
    the user, +z down), full deflection about ±350."""
    return struct.pack("<B6h", 1, x, y, z, rx, ry, rz)


def buttons(left: bool = False, right: bool = False) -> bytes:
    return bytes([3, int(left) | int(right) << 1]) + bytes(11)


def _spacemouse(reports: list[bytes]):
    from pyspacemouse.config_helpers import apply_axis_convention
    from pyspacemouse.device import SpaceMouseDevice
    from pyspacemouse.loader import get_device_specs
    from pyspacemouse.types import AxisConvention

    spec = apply_axis_convention(get_device_specs()["SpaceMouseWireless"],
                                 AxisConvention.HID_Z_UP)
    hid = RecordedHid([])
    device = SpaceMouseDevice(spec, hid)
    device.open()
    source = spacemouse.SpaceMouseInput(device, np.full(3, -1.0), np.ones(3))
    source.reset(np.array([0.4, 0.0, 0.2]), np.array([1.0, 0, 0, 0]))
    hid.feed(*reports)
    return source, hid


def _wait(predicate, timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert predicate()


def test_spacemouse_reports_move_the_target_at_the_documented_speed():
    assert len(motion()) == 13
    source, _ = _spacemouse([motion(y=-350, z=-175)])  # away from the user, half up
    try:
        _wait(lambda: source.reports >= 1)
        for _ in range(50):
            command = source.command(0.01)
        np.testing.assert_allclose(
            command.position - [0.4, 0.0, 0.2],
            [spacemouse.MAX_SPEED_M_S * 0.5, 0.0, spacemouse.MAX_SPEED_M_S * 0.25], atol=1e-9)
    finally:
        source.close()


def test_spacemouse_ignores_a_resting_hand_and_turns_with_a_twist():
    source, hid = _spacemouse([motion(x=10, y=-12, z=8)])  # below the dead band
    try:
        _wait(lambda: source.reports >= 1)
        start = source.command(0.01).position
        assert np.allclose(source.command(0.5).position, start)
        hid.feed(motion(rz=-350))  # HID +z is down: twisting to −z is +yaw about up
        _wait(lambda: source.reports >= 2)
        quat = source.command(0.5).quat
        angle = 2 * np.arctan2(quat[3], quat[0])
        assert angle == pytest.approx(spacemouse.MAX_RATE_RAD_S * 0.5, rel=1e-6)
    finally:
        source.close()


def test_spacemouse_buttons_grip_and_control_episodes():
    source, hid = _spacemouse([buttons(left=True), buttons()])
    try:
        _wait(lambda: source.reports >= 2)
        assert source.command(0.01).gripper == 1.0
        hid.feed(buttons(right=True), buttons())  # a tap
        _wait(lambda: source.reports >= 4)
        hid.feed(buttons(right=True), buttons(left=True, right=True), buttons())  # both
        _wait(lambda: source.reports >= 7)
        assert source.events.pop() == ["toggle", "discard"]
        assert source.command(0.01).gripper == 1.0  # "both" is not a gripper click
        hid.feed(buttons(right=True))
        _wait(lambda: source.reports >= 8)
        time.sleep(spacemouse.HOLD_S + 0.05)
        hid.feed(buttons())  # held past HOLD_S: a failure
        _wait(lambda: source.reports >= 9)
        assert source.events.pop() == ["failure"]
    finally:
        source.close()


class Trigger:
    """A trigger whose closure a hand sets (the GripperInput interface)."""

    value = 0.0

    def closure(self) -> float:
        return self.value


def test_a_double_squeeze_of_the_trigger_toggles_an_episode_and_passes_the_closure():
    now = [0.0]
    trigger = Trigger()
    squeeze = DoubleSqueeze(trigger, clock=lambda: now[0])

    def hold(value: float, seconds: float) -> None:
        trigger.value = value
        for _ in range(10):
            now[0] += seconds / 10
            assert squeeze.closure() == value

    hold(1.0, 0.2), hold(0.0, 0.2), hold(1.0, 0.2), hold(0.0, 0.2)
    assert squeeze.pop() == ["toggle"]
    hold(1.0, 0.2), hold(0.0, 1.0), hold(1.0, 0.2), hold(0.5, 0.2), hold(1.0, 0.2)
    assert squeeze.pop() == []  # too slow, then never released
