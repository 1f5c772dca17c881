"""A 3Dconnexion SpaceMouse as the EE target: the cap's deflection is the target's velocity.

Reports come through `pyspacemouse` (its device tables and HID parsing; `easyhid` over the
system's hidapi library). 3Dconnexion reports are 13 bytes: id 1 carries translation (and, on
the newer models, rotation) as little-endian int16 pairs, id 2 rotation on the older ones,
id 3 the buttons' bits. pyspacemouse scales each axis to about ±1 in its right-handed,
z-up convention (x right, y away from the user, z up).

The person sits behind the robot's base, looking along its +x: pushing the cap away moves the
target along +x, to the right along −y, up along +z; tilting and twisting turn it about the
same axes. Full deflection is `MAX_SPEED_M_S` and `MAX_RATE_RAD_S`; below `DEADBAND` an axis
reads as zero, so a hand resting on the cap does not drift the robot.

Buttons: the left one closes / opens the gripper. The right one is the episode button: a tap
starts an episode or saves it as a success, a hold of `HOLD_S` or more saves it as a failure,
both buttons together discard it.
"""

from __future__ import annotations

import contextlib
import threading
import time
from typing import Any

import numpy as np

from acef.errors import DeviceError
from acef.inputs.events import EpisodeEvents
from acef.inputs.pose import PoseTarget
from acef.teleop.cartesian import CartesianCommand

MAX_SPEED_M_S = 0.15
MAX_RATE_RAD_S = 0.8
DEADBAND = 0.05
HOLD_S = 1.0
POLL_S = 0.002
HELP = ("SpaceMouse: push / tilt the cap to move / turn, left button gripper; right button: "
        "tap start or save success, hold 1 s save failure, both buttons discard")


def _dead(value: float) -> float:
    return 0.0 if abs(value) < DEADBAND else max(-1.0, min(1.0, value))


class SpaceMouseInput:
    """`device` is an open `pyspacemouse.SpaceMouseDevice` (z-up axis convention)."""

    def __init__(self, device: Any, lower: np.ndarray, upper: np.ndarray):
        self.device = device
        self.target = PoseTarget(lower, upper)
        self.events = EpisodeEvents()
        self._velocity = (np.zeros(3), np.zeros(3))  # replaced whole: one atomic assignment
        self._buttons = (0, 0)
        self._right_down: float | None = None
        self._both = False
        self.reports = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, name="spacemouse", daemon=True)
        self._thread.start()

    def reset(self, position: np.ndarray, quat: np.ndarray) -> None:
        self.target.reset(position, quat)

    def command(self, dt: float) -> CartesianCommand:
        linear, angular = self._velocity
        if linear.any():
            self.target.translate(linear * dt)
        if angular.any():
            self.target.rotate(angular * dt)
        return self.target.command()

    def apply(self, state: Any) -> None:
        """One parsed state (`pyspacemouse.SpaceMouseState`): new velocities, button edges."""
        x, y, z = _dead(state.x), _dead(state.y), _dead(state.z)
        roll, pitch, yaw = _dead(state.roll), _dead(state.pitch), _dead(state.yaw)
        self._velocity = (MAX_SPEED_M_S * np.array([y, -x, z]),
                          MAX_RATE_RAD_S * np.array([pitch, -roll, yaw]))
        left, right = (int(b) for b in (list(state.buttons) + [0, 0])[:2])
        was_left, was_right = self._buttons
        self._buttons = (left, right)
        now = time.monotonic()
        if left and right and not self._both:
            self._both = True
            self.events.push("discard")
        if self._both:
            if not (left or right):
                self._both, self._right_down = False, None
            return
        if left and not was_left:
            self.target.toggle_gripper()
        if right and not was_right:
            self._right_down = now
        elif was_right and not right and self._right_down is not None:
            held = now - self._right_down
            self._right_down = None
            self.events.push("failure" if held >= HOLD_S else "toggle")

    def _read(self) -> None:
        """Poll the non-blocking device; pyspacemouse stamps its state when a report arrives."""
        last = -1.0  # pyspacemouse's stamp before any report
        while not self._stop.is_set():
            state = self.device.read()
            if state.t != last:
                last = state.t
                self.reports += 1
                self.apply(state)
            else:
                time.sleep(POLL_S)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        with contextlib.suppress(Exception):
            self.device.close()


def open_spacemouse() -> Any:
    """The first SpaceMouse on USB, through pyspacemouse, non-blocking, z-up axes."""
    try:
        import pyspacemouse
        from pyspacemouse.types import AxisConvention
    except ImportError as exc:
        raise DeviceError(f"--input spacemouse needs pyspacemouse ({exc}): "
                          "pip install pyspacemouse==2.1.0") from exc
    try:
        found = pyspacemouse.get_connected_devices()
    except RuntimeError as exc:
        raise DeviceError("--input spacemouse needs the hidapi library: "
                          "apt-get install libhidapi-hidraw0") from exc
    if not found:
        raise DeviceError("no SpaceMouse found on USB (3Dconnexion, vendor 0x256F): plug it "
                          "in, and allow your user to read /dev/hidraw* (a udev rule)")
    try:
        return pyspacemouse.open(device=found[0], nonblocking=True,
                                 axis_convention=AxisConvention.HID_Z_UP)
    except (RuntimeError, OSError) as exc:
        raise DeviceError(f"cannot open the SpaceMouse '{found[0]}' ({exc}): check the "
                          "permissions of /dev/hidraw* (a udev rule for vendor 256f)") from exc
