"""The keyboard in the terminal as the EE target: one key press, one documented step.

No X and no /dev/input: the terminal is put in cbreak mode (keys arrive one by one, not
echoed; Ctrl-C still interrupts) and a thread reads them. A terminal reports key presses only
(held keys arrive as the terminal's auto-repeat, no releases), so each press moves the target
by `STEP_M` or turns it by `TURN_RAD` rather than setting a speed.

    w / s   +x / −x (away from / towards the robot's base)   ↑ / ↓ too
    a / d   +y / −y (left / right)                              ← / → too
    r / f   up / down (+z / −z)
    j / l   turn about z (yaw) + / −
    i / k   turn about y (pitch) + / −
    u / o   turn about x (roll) + / −
    space   close / open the gripper
    h       back to the home pose
    Enter   start an episode         y  save it as a success   n  save it as a failure
    x       discard the episode      q  quit (as Ctrl-C)
"""

from __future__ import annotations

import _thread
import contextlib
import os
import select
import sys
import termios
import threading
import tty
from collections.abc import Callable

import numpy as np

from acef.errors import InputError
from acef.inputs.events import EpisodeEvents
from acef.inputs.pose import PoseTarget
from acef.teleop.cartesian import CartesianCommand

STEP_M = 0.005
TURN_RAD = np.deg2rad(5.0)

_X, _Y, _Z = np.eye(3)
MOVES: dict[str, np.ndarray] = {
    "w": STEP_M * _X, "s": -STEP_M * _X, "a": STEP_M * _Y, "d": -STEP_M * _Y,
    "r": STEP_M * _Z, "f": -STEP_M * _Z,
    "up": STEP_M * _X, "down": -STEP_M * _X, "left": STEP_M * _Y, "right": -STEP_M * _Y,
}
TURNS: dict[str, np.ndarray] = {
    "j": TURN_RAD * _Z, "l": -TURN_RAD * _Z, "i": TURN_RAD * _Y, "k": -TURN_RAD * _Y,
    "u": TURN_RAD * _X, "o": -TURN_RAD * _X,
}
EPISODE_KEYS = {"enter": "start", "y": "success", "n": "failure", "x": "discard"}
ARROWS = {"A": "up", "B": "down", "C": "right", "D": "left"}
HELP = ("keys: w/s a/d r/f move 5 mm, j/l i/k u/o turn 5°, space gripper, h home, "
        "q quit")
EPISODE_HELP = "Enter start · y save success · n save failure · x discard · q quit"


def decode(data: bytes) -> list[str]:
    """Key names in a chunk of terminal input: letters, "space", "enter", arrow names."""
    keys, text, i = [], data.decode("utf-8", errors="ignore"), 0
    while i < len(text):
        ch = text[i]
        if ch == "\x1b" and text[i + 1:i + 2] in ("[", "O") and text[i + 2:i + 3] in ARROWS:
            keys.append(ARROWS[text[i + 2]])
            i += 3
            continue
        keys.append({" ": "space", "\r": "enter", "\n": "enter"}.get(ch, ch.lower()))
        i += 1
    return keys


class TerminalKeys:
    """Reads the terminal on `fd` in cbreak mode in a thread, calling `on_key(name)`;
    `close()` gives the terminal back as it was."""

    def __init__(self, on_key: Callable[[str], None], fd: int | None = None):
        self.fd = sys.stdin.fileno() if fd is None else fd
        if not os.isatty(self.fd):
            raise InputError("the keyboard is read from a terminal, and standard input is not "
                             "one: run acef in a terminal (or use --input spacemouse)")
        self.on_key = on_key
        self._saved = termios.tcgetattr(self.fd)
        self._stop = threading.Event()
        tty.setcbreak(self.fd)
        self._thread = threading.Thread(target=self._read, name="keyboard", daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.fd], [], [], 0.1)
            if not ready:
                continue
            try:
                data = os.read(self.fd, 64)
            except OSError:
                return
            if not data:
                return
            for key in decode(data):
                self.on_key(key)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        with contextlib.suppress(termios.error):
            termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)


def episode_key(key: str, events: EpisodeEvents) -> bool:
    """An episode key (or q) applied; False for any other key."""
    if key in EPISODE_KEYS:
        events.push(EPISODE_KEYS[key])
    elif key == "q":
        _thread.interrupt_main()  # as Ctrl-C: the session's own handler ends it
    else:
        return False
    return True


class EpisodeKeys:
    """Only the episode keys, for a session driven by the leader arm."""

    def __init__(self, fd: int | None = None):
        self.events = EpisodeEvents()
        self.keys = TerminalKeys(lambda key: episode_key(key, self.events), fd)

    def pop(self) -> list[str]:
        return self.events.pop()

    def close(self) -> None:
        self.keys.close()


class KeyboardInput:
    """Keys from the terminal on `fd` move a `PoseTarget`; episode keys go to `events`.

    `echo(line)` (default: print to stderr) is told the target after every key that moved it,
    so the person sees numbers even without a view.
    """

    def __init__(self, lower: np.ndarray, upper: np.ndarray, fd: int | None = None,
                 echo: Callable[[str], None] | None = None):
        self.target = PoseTarget(lower, upper)
        self.events = EpisodeEvents()
        self.echo = echo or (lambda line: print(line, file=sys.stderr, flush=True))
        self.keys = TerminalKeys(self.press, fd)

    def reset(self, position: np.ndarray, quat: np.ndarray) -> None:
        self.target.reset(position, quat)
        self.echo(self.describe("home"))

    def command(self, dt: float) -> CartesianCommand:
        return self.target.command()

    def describe(self, why: str) -> str:
        c = self.target.command()
        x, y, z = c.position
        grip = "closed" if c.gripper > 0.5 else "open"
        return f"target x={x:+.4f} y={y:+.4f} z={z:+.4f} m, gripper {grip} ({why})"

    def press(self, key: str) -> None:
        """Apply one key (the reader thread calls this)."""
        if key in MOVES:
            self.target.translate(MOVES[key])
        elif key in TURNS:
            self.target.rotate(TURNS[key])
        elif key == "space":
            self.target.toggle_gripper()
        elif key == "h":
            self.target.go_home()
        else:
            episode_key(key, self.events)
            return
        self.echo(self.describe(key))

    def close(self) -> None:
        self.keys.close()
