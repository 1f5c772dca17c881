"""The view's own process: reads the shared frame at 60 Hz and shows it (web or native).

Why a process and not a thread: the studio viewer, MuJoCo's `mj_forward` for the view's copy
of the physics, the WebSocket server and the ImGui frames all run Python; in a thread they
would hold the GIL for milliseconds at a time (the switch interval is 5 ms) and the 1 kHz
control tick would wait behind them. In its own process the view costs the control thread
only the copy into shared memory, at most 60 times a second.

Started with `spawn` (as the recorder's renderer, and for the same reasons: no inherited GL
state, threads or locks); it exits when the parent asks, when the window is closed, or at
once if the parent dies.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import multiprocessing.connection
import os
import threading
import time
from typing import Any

import mujoco
import numpy as np

from acef.sim.contact import ContactForce
from acef.view.frame import SharedFrame
from acef.view.overlay import as_seen, marker_geoms, status_lines

FRAME_PERIOD_S = 1.0 / 60.0


def _watch_parent() -> None:
    parent = multiprocessing.parent_process()
    if parent is not None:
        multiprocessing.connection.wait([parent.sentinel])
        os._exit(3)


def _open_backend(config: dict[str, Any], model: mujoco.MjModel) -> Any:
    if config["kind"] == "native":
        from acef.view.native import NativeView

        return NativeView(model, config["camera"], config["title"])
    from acef.view.web import WebView

    return WebView(model, config["camera"], config["host"], config["port"], config["title"])


def view_main(config: dict[str, Any], model: mujoco.MjModel, shm_name: str,
              conn: multiprocessing.connection.Connection, stop: Any) -> None:
    """Tell the parent ("ready", url) or ("error", message), then show frames until `stop`."""
    threading.Thread(target=_watch_parent, name="parent-watchdog", daemon=True).start()
    with contextlib.suppress(OSError):
        os.nice(5)  # the control loop comes first on a shared machine
    state_size = mujoco.mj_stateSize(model, int(mujoco.mjtState.mjSTATE_INTEGRATION))
    shared = SharedFrame(state_size, name=shm_name)  # the parent owns it and unlinks it
    try:
        backend = _open_backend(config, as_seen(model))
    except Exception as exc:  # the parent prints it as one line and goes on without a view
        conn.send(("error", str(exc)))
        shared.close()
        return
    conn.send(("ready", backend.url))
    data = mujoco.MjData(model)
    contact = ContactForce(model)
    base = np.asarray(config["base"], dtype=float)
    tcp_site, sig, seq = config["tcp_site"], int(mujoco.mjtState.mjSTATE_INTEGRATION), -1
    try:
        while not stop.is_set() and backend.running():
            started = time.monotonic()
            frame = shared.read(after=seq)
            if frame is not None:
                seq = frame.seq
                mujoco.mj_setState(model, data, frame.state, sig)
                mujoco.mj_forward(model, data)
                force = float(np.linalg.norm(contact.on_robot(data)))
                geoms = marker_geoms(frame, base, data.site_xpos[tcp_site].copy())
                backend.show(data, geoms, status_lines(frame, force))
            time.sleep(max(0.0, FRAME_PERIOD_S - (time.monotonic() - started)))
    finally:
        with contextlib.suppress(Exception):
            backend.close()
        shared.close()
