"""The loop's side of the live view: `LiveView.publish(tick)` after each tick, nothing more.

`publish` returns at once unless 1/60 s has passed since the last frame; then it copies
MuJoCo's integration state and a dozen numbers into shared memory (a few µs) and returns.
Everything else (the view's physics copy, contacts, markers, text, the web server or the
window) happens in the view's process (`acef.view.process`).
"""

from __future__ import annotations

import multiprocessing
import sys
import time
from typing import Any

import mujoco
import numpy as np

from acef.errors import InputError
from acef.processes import start_helper
from acef.view.frame import SharedFrame
from acef.view.native import display_available
from acef.view.overlay import Status
from acef.view.web import LOOPBACK

VIEWS = ("auto", "web", "native", "none")
PUBLISH_PERIOD_S = 1.0 / 60.0
START_TIMEOUT_S = 60.0


def choose_view(view: str, person: bool) -> str:
    """The view to open: "auto" is native on a display, web without one, when a person is in
    the loop, and none for the simulated operator; native without a display falls back to
    web with one message (GLFW would end the process from C)."""
    if view not in VIEWS:
        raise InputError(f"unknown view '{view}'; valid: {', '.join(VIEWS)}")
    if view == "auto":
        view = ("native" if display_available() else "web") if person else "none"
    if view == "native" and not display_available():
        print("acef: --view native needs a display (DISPLAY and WAYLAND_DISPLAY are unset); "
              "showing the web view instead", file=sys.stderr, flush=True)
        view = "web"
    return view


def camera_for(base: np.ndarray, home_tcp: np.ndarray) -> dict:
    """From behind the robot's base and to its right, above, looking at the workspace: the
    keyboard's and the SpaceMouse's "away" (+x) points into the screen."""
    lookat = base + np.array([home_tcp[0] * 0.8, 0.0, max(home_tcp[2] * 0.5, 0.1)])
    return {"lookat": lookat.tolist(), "distance": 1.7, "azimuth": 55.0, "elevation": -22.0}


class LiveView:
    """A view process showing `follower` (a `SimFollower`) and the cue of `loop`."""

    def __init__(self, kind: str, loop: Any, follower: Any, host: str = LOOPBACK,
                 port: int = 0, status: Status | None = None, title: str = "acef"):
        self.kind, self.loop, self.follower = kind, loop, follower
        self.model, self.data = follower.model, follower.data
        self._sig = int(mujoco.mjtState.mjSTATE_INTEGRATION)
        self.frame = SharedFrame(mujoco.mj_stateSize(self.model, self._sig))
        self.status = status or Status()
        self.recording = False
        self.episodes = 0
        self._next = 0.0
        self._rate = (time.perf_counter(), 0)
        self._rate_hz = 0.0
        self._text = self.status.encode()
        self._clutch = getattr(loop, "clutch", None)
        self._haptics = float(getattr(loop, "haptics", True))
        workspace = getattr(getattr(loop, "spring", None), "workspace", None)
        self._to_robot = workspace.direction_to_robot if workspace is not None else (lambda v: v)
        config = {
            "kind": kind, "host": host, "port": port, "title": title,
            "base": list(follower.base), "tcp_site": int(follower.index.tcp_site),
            "camera": camera_for(follower.base, loop.ik.tcp_pose()[0]),
        }
        ctx = multiprocessing.get_context("spawn")
        self._stop = ctx.Event()
        parent, child = ctx.Pipe(duplex=False)
        from acef.view.process import view_main

        self.process = ctx.Process(target=view_main, name="acef-view", daemon=True,
                                   args=(config, self.model, self.frame.name, child, self._stop))
        # GLFW for a window; the web view renders in the browser
        start_helper(self.process, gl="glfw" if kind == "native" else None)
        child.close()
        if not parent.poll(START_TIMEOUT_S):
            self.close()
            raise InputError(f"the {kind} view did not start within {START_TIMEOUT_S:.0f} s")
        try:
            message, value = parent.recv()
        except EOFError:
            self.close()
            raise InputError(f"the {kind} view process ended at start (for native: no usable "
                             "display? try --view web)") from None
        if message == "error":
            self.close()
            raise InputError(f"the {kind} view could not start: {value}")
        self.url = value
        if kind == "web" and host not in (LOOPBACK, "localhost", "::1"):
            print(f"acef: warning: the web view listens on {host} with no authentication: "
                  "anyone who can reach this port sees the robot", file=sys.stderr, flush=True)

    def set_status(self, **fields: str) -> None:
        """Change the panel's text (mode, task, controls, message); sent with the next frame."""
        self.status = Status(**{**self.status.__dict__, **fields})
        self._text = self.status.encode()

    def publish(self, tick: Any) -> bool:
        """After a tick: a frame for the view if 1/60 s has passed (else nothing); True when
        it wrote one. The numbers go in as one list, in `FIELDS` order."""
        now = time.perf_counter()
        if now < self._next:
            return False
        self._next = now + PUBLISH_PERIOD_S
        clock = self.loop.clock
        start, ticks = self._rate
        if now - start >= 0.5:
            self._rate_hz = (clock.ticks - ticks) / (now - start)
            self._rate = (now, clock.ticks)
        target, force = tick.ee_target, self._to_robot(tick.feedback.force)
        engaged = self._clutch is None or self._clutch.engaged
        frame = self.frame
        frame.begin()
        mujoco.mj_getState(self.model, self.data, frame.state, self._sig)
        frame.numbers[:] = [
            target[0], target[1], target[2], force[0], force[1], force[2],
            tick.feedback.factor, tick.gripper, float(engaged), self._rate_hz, clock.misses,
            float(self.recording), self.episodes, self._haptics, tick.time]
        frame.end(self._text)
        return True

    def hold(self, message: str) -> None:
        """Keep showing the last frame, with `message` on the panel: the session goes on
        without ticks (its summary), and the view stays connected until `close`."""
        self.set_status(message=message)
        self.frame.begin()
        self.frame.end(self._text)

    @property
    def alive(self) -> bool:
        return self.process.is_alive()

    def close(self) -> None:
        self._stop.set()
        if self.process.pid is not None:
            self.process.join(timeout=5.0)
            if self.process.is_alive():
                self.process.terminate()
                self.process.join(timeout=2.0)
        self.frame.close()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_view(view: str, loop: Any, follower: Any, person: bool, host: str = LOOPBACK,
              port: int = 0, status: Status | None = None) -> LiveView | None:
    """The view `choose_view` picks, started and announced (the URL printed), or None."""
    kind = choose_view(view, person)
    if kind == "none":
        return None
    live = LiveView(kind, loop, follower, host, port, status)
    if live.url:
        print(f"live view: {live.url}  (open it in a browser; from another machine: "
              f"ssh -L {live.url.rsplit(':', 1)[1].strip('/')}:localhost:"
              f"{live.url.rsplit(':', 1)[1].strip('/')} this-host)", flush=True)
    else:
        print(f"live view: a {kind} window", flush=True)
    return live
