"""Helper processes beside the control loop (the recorder's renderer, the live view, a replay's
video): how they start, and which CPUs they run on.

`start_helper` starts a spawn-context process. mujoco picks its GL backend when it is
imported, so the child gets `MUJOCO_GL` (the one asked for, else the caller's, else "egl" for
headless machines). Spawn re-runs the caller's main script in the child unless it is a
module: the child needs nothing from it, and a script without the `__main__` guard would
start its work again, so it is hidden.

`LoopCpu` gives the control loop a CPU of its own: while it is held, the thread that took it
runs on the last allowed CPU alone, and every helper started through `start_helper` gets the
others (a child inherits the CPUs of the thread that starts it). A low priority alone still
lets the scheduler put a helper on the loop's core now and then, a stall of a few ms.
"""

from __future__ import annotations

import contextlib
import multiprocessing.process
import os
import signal
import sys
import threading
import types
from collections.abc import Iterator


class LoopCpu:
    """The calling thread on one CPU, helpers on the rest; a no-op where CPUs cannot be
    pinned (not Linux), fewer than two are allowed, or another `LoopCpu` is held."""

    held: LoopCpu | None = None  # one control loop per process

    def __init__(self) -> None:
        self.allowed: frozenset[int] = frozenset()
        self.loop: int | None = None

    @property
    def helpers(self) -> frozenset[int]:
        return self.allowed - {self.loop}

    def pin(self) -> None:
        if LoopCpu.held is not None or not hasattr(os, "sched_setaffinity"):
            return
        allowed = frozenset(os.sched_getaffinity(0))
        if len(allowed) < 2:
            return
        self.allowed, self.loop = allowed, max(allowed)
        os.sched_setaffinity(0, {self.loop})  # Linux: this thread only
        LoopCpu.held = self

    def release(self) -> None:
        if LoopCpu.held is self:
            os.sched_setaffinity(0, self.allowed)
            LoopCpu.held = None
            self.loop = None

    def __enter__(self) -> LoopCpu:
        self.pin()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


@contextlib.contextmanager
def _helper_cpus() -> Iterator[None]:
    """The calling thread on the helpers' CPUs while a child starts (it inherits them)."""
    held = LoopCpu.held
    if held is None:
        yield
        return
    before = os.sched_getaffinity(0)
    os.sched_setaffinity(0, held.helpers)
    try:
        yield
    finally:
        os.sched_setaffinity(0, before)


@contextlib.contextmanager
def _no_ctrl_c() -> Iterator[None]:
    """SIGINT ignored while a child starts: it inherits that, and Python then installs no
    KeyboardInterrupt handler in it, so Ctrl-C in the terminal (sent to the whole process
    group) stops only the parent, which closes its helpers in order (the recorder keeps
    what it committed), and no child prints a traceback."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def start_helper(process: multiprocessing.process.BaseProcess, gl: str | None = None) -> None:
    """Start a spawn-context process with GL backend `gl` (default: the caller's, else egl),
    off the loop's CPU while a `LoopCpu` is held."""
    saved = os.environ.get("MUJOCO_GL")
    os.environ["MUJOCO_GL"] = gl or saved or "egl"
    main = sys.modules["__main__"]
    sys.modules["__main__"] = types.ModuleType("__main__")
    try:
        with _helper_cpus(), _no_ctrl_c():
            process.start()
    finally:
        sys.modules["__main__"] = main
        if saved is None:
            del os.environ["MUJOCO_GL"]
        else:
            os.environ["MUJOCO_GL"] = saved
