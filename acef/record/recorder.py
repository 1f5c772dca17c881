"""Recording off the control thread: numbers are captured in the loop, images in another process.

The control thread's share of a recorded frame is a few copies and `capture_state` (µs); it
puts them on a queue. A render process owns its own model, compiled from the same model XML,
restores each state, renders the cameras with `mujoco.Renderer` and writes the frame through
`DatasetWriter`. Episode control (begin / end / discard) travels on the same queue, so it is
applied in order with the frames.

Why a process and not a thread: software rendering (EGL/OSMesa) costs ~30 ms per 128×128 view
and holds the GIL for much of it; a thread would steal that time from a 1 kHz loop.

Why `spawn`, not `fork`: the child starts from a clean interpreter, so it inherits no GL
context, no threads and no locks that were held at fork time (the queue's feeder thread, the
HDF5 writer's image thread, BLAS pools: forking a threaded process can deadlock), and it
behaves the same on macOS, where fork is unsafe. It needs only the model XML and the schema,
which it receives anyway; the price is ~1–2 s of imports, once per recording session.

Back-pressure is explicit (`on_full`): at most `max_pending` frames are in flight. With
"drop" (interactive and hardware use, where the loop has a deadline) a frame that finds no
room is dropped and counted, never waited for; with "block" (offline simulation, where sim
time does not depend on wall time) the loop waits for the renderer, so nothing is lost.
Control messages are never dropped and never wait.

A blocked loop waits until half of the backlog has rendered, not for one free slot. A
simulation runs ~5× faster than two software-rendered cameras, so one-slot waits put the loop
in lock-step with the renderer: a sleep every 50 ticks, and ticks that start on a cold core
(on the 2-core machine: 5× the misses of a loop that runs ahead, at the same rendering work).

The render process runs with the lowest CPU priority (`SCHED_IDLE` on Linux, else nice 10)
and draws in its own thread (`LP_NUM_THREADS=0`: no llvmpipe worker threads). Where the
process may use two or more CPUs (Linux), the two also get CPUs of their own (`pin_cpus`,
`acef.processes.LoopCpu`): the thread that opens the recorder (the control loop) keeps the
last allowed CPU while the recorder is open; the render process, and any helper started
meanwhile (the live view), get the others. On the 2-core machine the split took the misses of
a 58 s recording from ~50 to ~8.

If the main process dies (even by SIGKILL), a watchdog thread in the render process sees it
through the parent's sentinel and exits at once: the episode being written is lost, committed
episodes stay intact (the storage's commit protocol guarantees it), no process is left behind.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import multiprocessing.connection
import os
import queue
import threading
import time
import traceback
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from acef.errors import AcefError, InputError
from acef.processes import LoopCpu, start_helper
from acef.record.hdf5 import DatasetWriter
from acef.record.observation import StateRenderer
from acef.record.schema import CAMERA_PREFIX, STATE_KEY, Features
from acef.robots.scene import ROBOT_PREFIX

# feature name (frame key "camera/<name>") -> MuJoCo camera in the simulation scene
SIM_CAMERAS: dict[str, str] = {"agentview": "agentview", "wrist": ROBOT_PREFIX + "wrist"}
OnFull = Literal["drop", "block"]
START_TIMEOUT_S = 60.0
MAX_PENDING: dict[str, int] = {"drop": 256, "block": 4096}  # frames; a frame is a few kB
REPORT_S = 0.5  # how often the render process says how far it has got


class RateGate:
    """When to record, in sim time: the first tick of an episode, then every 1/rate_hz s."""

    def __init__(self, rate_hz: float):
        if not rate_hz > 0:
            raise InputError(f"record rate must be positive, got {rate_hz}")
        self.period = 1.0 / rate_hz
        self._next: float | None = None

    def reset(self) -> None:
        self._next = None

    def due(self, t: float) -> bool:
        if self._next is None:
            self._next = t + self.period
            return True
        if t >= self._next - 1e-9:
            self._next += self.period
            if self._next <= t:  # fell behind by more than one period (a pause): resync
                self._next = t + self.period
            return True
        return False


@dataclass(frozen=True)
class EpisodeResult:
    """What the render process did with one episode (reported asynchronously)."""

    number: int | None  # demo number when committed
    frames: int
    success: bool | None
    discarded: bool = False
    error: str | None = None


@dataclass
class RecorderStats:
    """Control-side counts and the render process's own timing (filled in at close)."""

    frames_sent: int = 0
    frames_dropped: int = 0
    frames_taken: int = 0  # of those sent, how many the render process has dealt with
    waits: int = 0  # times a "block" recorder made the loop wait for the renderer
    add_seconds: list[float] = field(default_factory=list)  # control-thread cost per add()
    render: dict[str, float] = field(default_factory=dict)


class Recorder:
    """The control thread's handle on the render process; use as a context manager.

    `features` is the frame schema (`frame_features`); every `camera/<name>` in it needs a
    MuJoCo camera in `cameras`. Frames given to `add` hold every other key (numbers and
    `sim/state`); the render process adds the images. With `cameras` empty (and no image
    features) it only writes, e.g. for a real robot recorded without simulator state.
    """

    def __init__(
        self,
        path: str | Path,
        model_xml: str,
        features: Features,
        env_args: Mapping[str, Any],
        *,
        cameras: Mapping[str, str] = SIM_CAMERAS,
        on_full: OnFull = "drop",
        max_pending: int | None = None,
        gzip_level: int | None = 1,
        pin_cpus: bool = True,
    ):
        if on_full not in ("drop", "block"):
            raise ValueError(f"on_full must be 'drop' or 'block', got {on_full!r}")
        image_keys = [k for k in features if k.startswith(CAMERA_PREFIX)]
        missing = [k for k in image_keys if k.removeprefix(CAMERA_PREFIX) not in cameras]
        if missing:
            raise InputError(f"no MuJoCo camera given for {missing}; cameras: {dict(cameras)}")
        if image_keys and STATE_KEY not in features:
            raise ValueError("rendering images needs 'sim/state' in the schema")
        self.on_full = on_full
        self.max_pending = max(1, int(max_pending or MAX_PENDING[on_full]))
        self.stats = RecorderStats()
        self._config = {
            "path": str(path), "model_xml": model_xml, "features": dict(features),
            "env_args": dict(env_args), "gzip_level": gzip_level,
            "cameras": {k.removeprefix(CAMERA_PREFIX): cameras[k.removeprefix(CAMERA_PREFIX)]
                        for k in image_keys},
        }
        self._pin_cpus = pin_cpus
        self._loop_cpu = LoopCpu()  # releasing one never pinned is a no-op
        ctx = multiprocessing.get_context("spawn")
        self._queue: multiprocessing.Queue = ctx.Queue()
        self._results: multiprocessing.Queue = ctx.Queue()
        self._slots = ctx.Semaphore(self.max_pending)
        self._process = ctx.Process(
            target=_render_main, args=(self._config, self._queue, self._results, self._slots),
            name="acef-render", daemon=True,
        )
        self._episode_frames = 0
        self._episode_dropped = 0
        self._open = False
        self._done: list[EpisodeResult] = []
        self._closed = False
        self._start()

    def _start(self) -> None:
        if self._pin_cpus:
            self._loop_cpu.pin()
        start_helper(self._process)
        kind, payload = self._next_result(START_TIMEOUT_S)
        if kind != "ready":
            self._process.join(5)
            self._loop_cpu.release()
            if kind == "refused":
                raise InputError(payload)
            raise RuntimeError(f"the render process did not start: {payload}")
        self.pid: int = int(payload)

    def _next_result(self, timeout: float | None) -> tuple[str, Any]:
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            try:
                return self._results.get(timeout=0.5)
            except queue.Empty:
                if not self._process.is_alive():
                    with contextlib.suppress(queue.Empty):
                        return self._results.get(timeout=0.5)
                    return "error", f"render process exited (code {self._process.exitcode})"
                if deadline is not None and time.monotonic() > deadline:
                    return "error", "render process did not answer in time"

    @property
    def recording(self) -> bool:
        return self._open

    def begin_episode(self, attrs: Mapping[str, Any] | None = None,
                      model_xml: str | None = None) -> None:
        """Open an episode; `model_xml` when this episode's scene differs (randomised tasks)."""
        if self._open:
            raise RuntimeError("an episode is already open: end or discard it first")
        self._open = True
        self._episode_frames = self._episode_dropped = 0
        self._queue.put(("begin", dict(attrs or {}), model_xml))

    def add(self, frame: dict[str, np.ndarray]) -> bool:
        """Queue one frame (numbers and `sim/state`); False if it was dropped (`on_full`).

        The arrays are pickled later by the queue's feeder thread: pass fresh ones (as
        `SimFrames` does) and do not modify them afterwards.
        """
        t0 = time.perf_counter()
        if not self._open:
            raise RuntimeError("no open episode: call begin_episode() first")
        if self.on_full == "drop":
            if not self._slots.acquire(block=False):
                self.stats.frames_dropped += 1
                self._episode_dropped += 1
                self.stats.add_seconds.append(time.perf_counter() - t0)
                return False
        elif not self._slots.acquire(block=False):
            self._wait_for_half_the_backlog()
        self._queue.put(("frame", frame))
        self.stats.frames_sent += 1
        self._episode_frames += 1
        self.stats.add_seconds.append(time.perf_counter() - t0)
        return True

    def _wait_for_half_the_backlog(self) -> None:
        """Block until half of `max_pending` frames have rendered; hold one slot for the
        frame being added and give the others back (see the module docstring: why half)."""
        wanted = max(1, self.max_pending // 2)
        self.stats.waits += 1
        for _ in range(wanted):
            while not self._slots.acquire(timeout=1.0):
                if not self._process.is_alive():
                    raise RuntimeError("the render process died; see its error output")
        for _ in range(wanted - 1):
            self._slots.release()

    def end_episode(self, success: bool, extra_attrs: Mapping[str, Any] | None = None) -> None:
        """Commit the open episode (asynchronously: see `poll` / `close` for the result)."""
        self._require_open()
        attrs = {**dict(extra_attrs or {}), "dropped_frames": self._episode_dropped}
        if self._episode_frames == 0:
            self._queue.put(("discard",))
        else:
            self._queue.put(("end", bool(success), attrs))
        self._open = False

    def discard_episode(self) -> None:
        """Drop the open episode (no-op without one)."""
        if self._open:
            self._queue.put(("discard",))
            self._open = False

    def _require_open(self) -> None:
        if not self._open:
            raise RuntimeError("no open episode: call begin_episode() first")

    def _take(self, item: tuple[str, Any]) -> None:
        kind, payload = item
        if kind == "episode":
            self._done.append(payload)
        elif kind == "taken":
            self.stats.frames_taken = payload
        elif kind == "closed":
            self.stats.render = payload
            self.stats.frames_taken = self.stats.frames_sent
        elif kind == "error":
            raise RuntimeError(f"render process failed:\n{payload}")

    def poll(self) -> list[EpisodeResult]:
        """Episodes the render process finished since the last call (never waits)."""
        while True:
            try:
                self._take(self._results.get_nowait())
            except queue.Empty:
                break
        done, self._done = self._done, []
        return done

    @property
    def frames_waiting(self) -> int:
        """Frames sent that the render process has not yet rendered (as of its last report,
        at most `REPORT_S` old)."""
        return self.stats.frames_sent - self.stats.frames_taken

    def close(self, timeout: float | None = None,
              waiting: Callable[[int], None] | None = None) -> list[EpisodeResult]:
        """Discard an open episode, let the render process finish the queue, and stop it.

        Returns the results not yet returned by `poll`. Waits as long as rendering the queued
        frames takes unless `timeout` (s) is given; then the process is killed. `waiting` is
        told how many frames are left to render, about every `REPORT_S` while it waits.
        """
        if self._closed:
            return self.poll()
        self._closed = True
        self.discard_episode()
        self._queue.put(("stop",))
        deadline = None if timeout is None else time.monotonic() + timeout
        try:
            while not self.stats.render:
                left = None if deadline is None else max(0.0, deadline - time.monotonic())
                kind, payload = self._next_result(left)
                if kind == "error" and not self._process.is_alive():
                    raise RuntimeError(f"render process failed:\n{payload}")
                self._take((kind, payload))
                if waiting is not None and not self.stats.render:
                    waiting(self.frames_waiting)
        finally:
            self._process.join(5.0)
            if self._process.is_alive():
                self._process.kill()
                self._process.join()
                self._queue.cancel_join_thread()  # its frames have no reader now: exit anyway
            self._queue.close()
            self._loop_cpu.release()
        done, self._done = self._done, []
        return done

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close(timeout=None if exc[0] is None else 10.0)


def _watch_parent() -> None:
    """Exit as soon as the parent dies, whatever the main thread is doing (even blocked)."""
    parent = multiprocessing.parent_process()
    if parent is None:
        return
    multiprocessing.connection.wait([parent.sentinel])
    os._exit(3)


def _yield_to_the_loop() -> None:
    """Lowest CPU priority for this process and the threads it starts; software GL draws in
    the calling thread (llvmpipe reads LP_NUM_THREADS when its first context is made)."""
    try:
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    except (AttributeError, OSError):  # not Linux
        with contextlib.suppress(OSError):
            os.nice(10)
    os.environ.setdefault("LP_NUM_THREADS", "0")


def _render_main(config: dict[str, Any], inbox: multiprocessing.Queue,
                 results: multiprocessing.Queue, slots: Any) -> None:
    """The render process: one `DatasetWriter`, frames rendered and written in queue order."""
    _yield_to_the_loop()
    threading.Thread(target=_watch_parent, name="parent-watchdog", daemon=True).start()
    features: Features = config["features"]
    cameras: dict[str, str] = config["cameras"]
    size = next((tuple(f["shape"][:2]) for k, f in features.items()
                 if k.startswith(CAMERA_PREFIX)), (0, 0))
    try:
        scene_xml = config["model_xml"]
        scene = StateRenderer(scene_xml, cameras, size)
        writer = DatasetWriter(config["path"], config["env_args"], config["model_xml"],
                               features, gzip_level=config["gzip_level"])
    except AcefError as exc:  # the dataset refused (held by another recorder, other settings)
        results.put(("refused", str(exc)))
        return
    except BaseException:
        results.put(("error", traceback.format_exc()))
        return
    results.put(("ready", os.getpid()))
    rendered, render_s, write_s, busy_s = 0, 0.0, 0.0, 0.0
    taken, reported = 0, time.perf_counter()
    frames = 0  # of the open episode
    failed: str | None = None  # the open episode's error: its frames are skipped, it is dropped
    while (message := inbox.get())[0] != "stop":
        kind = message[0]
        t0 = time.perf_counter()
        if kind == "frame":
            slots.release()
            taken += 1
            if t0 - reported > REPORT_S:
                results.put(("taken", taken))
                reported = t0
        try:
            if kind == "begin":
                failed, frames = None, 0
                _, attrs, xml = message
                if xml is not None and xml != scene_xml:
                    scene.close()
                    scene_xml, scene = xml, StateRenderer(xml, cameras, size)
                writer.begin_episode(attrs, model_xml=xml)
            elif kind == "frame" and failed is None:
                t1 = time.perf_counter()
                images = scene.images(message[1][STATE_KEY]) if cameras else {}
                t2 = time.perf_counter()
                writer.add_frame({**message[1], **images})
                frames += 1
                rendered += 1
                render_s += t2 - t1
                write_s += time.perf_counter() - t2
            elif kind == "end" and failed is None:
                _, success, attrs = message
                number = writer.end_episode(success, attrs)
                results.put(("episode", EpisodeResult(number, frames, success)))
            elif kind in ("end", "discard"):
                writer.discard_episode()
                results.put(("episode", EpisodeResult(None, frames, None, True, failed)))
        except Exception:
            failed = traceback.format_exc()
            if kind == "end":
                writer.discard_episode()
                results.put(("episode", EpisodeResult(None, frames, None, True, failed)))
        busy_s += time.perf_counter() - t0
    writer.close()
    scene.close()
    results.put(("closed", {
        "frames": rendered, "render_s": render_s, "write_s": write_s, "busy_s": busy_s,
        "fps": rendered / busy_s if busy_s > 0 else 0.0,
        "render_ms_per_frame": 1e3 * render_s / rendered if rendered else 0.0,
    }))
