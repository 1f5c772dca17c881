"""The command thread of a real follower: the newest target, bounded, sent at the robot's rate.

The teleop loop ticks at its own rate (500 Hz to 1 kHz) and must never wait for a robot's
request/reply; the robot takes commands at its own (xArm ≤ 250 Hz, UR 500 Hz). `CommandStream`
decouples the two: `post` stores the newest target (latest wins, older ones are dropped and
counted), and a thread of its own sends one `MotionGuard` command per period. Any exception in
the thread — a controller fault, a lost link, a non-finite target — stops it, runs the robot's
`stop`, and is re-raised to the loop by the next `post` or `check`.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

import numpy as np

from acef.followers.guard import MotionGuard

log = logging.getLogger("acef.followers")


class Pacer:
    """A period of wall-clock time: `begin` marks its start, `wait` sleeps to its end."""

    def __init__(self, period_s: float):
        self.period_s = period_s

    def begin(self) -> float:
        return time.perf_counter()

    def wait(self, started: float) -> None:
        time.sleep(max(0.0, started + self.period_s - time.perf_counter()))


class CommandStream:
    """Sends `guard.next(newest target)` through `send` once per `pacer` period.

    `check()` (each period, before sending) raises what must stop the robot: a controller
    error, a silent report, a closed link. `idle()` runs in periods with no target yet (a
    watchdog to kick). `stop()` puts the robot in its safe state; it runs once, on the first
    exception or on `close`.
    """

    def __init__(
        self,
        guard: MotionGuard,
        send: Callable[[np.ndarray], None],
        stop: Callable[[], None],
        pacer: Pacer,
        check: Callable[[], None] = lambda: None,
        idle: Callable[[], None] = lambda: None,
        name: str = "follower-commands",
    ):
        self.guard = guard
        self._send, self._stop, self._check, self._idle = send, stop, check, idle
        self.pacer = pacer
        self.name = name
        self._lock = threading.Lock()
        self._target: np.ndarray | None = None
        self.posted = 0
        self.sent = 0
        self.superseded = 0  # targets replaced before the thread sent them
        self.fault: BaseException | None = None
        self._running = False
        self._stopped = False
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self._running = True
        self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)
        self._thread.start()

    def post(self, q_target: np.ndarray) -> None:
        """Offer the newest target; raises the fault that stopped the thread, if any."""
        self.raise_fault()
        with self._lock:
            if self._target is not None:
                self.superseded += 1
            self._target = np.array(q_target, dtype=float)
            self.posted += 1

    def raise_fault(self) -> None:
        if self.fault is not None:
            raise self.fault

    @property
    def running(self) -> bool:
        return self._running

    def _take(self) -> np.ndarray | None:
        with self._lock:
            target, self._target = self._target, None
        return target

    def _run(self) -> None:
        last: np.ndarray | None = None
        sent_at: float | None = None
        try:
            while self._running:
                started = self.pacer.begin()
                self._check()
                target = self._take()
                last = target if target is not None else last
                if last is None:
                    self._idle()
                else:
                    now = time.perf_counter()
                    elapsed = None if sent_at is None else now - sent_at
                    self._send(self.guard.next(last, elapsed))
                    sent_at = now
                    self.sent += 1
                self.pacer.wait(started)
        except BaseException as exc:
            self.fault = exc
            log.error("follower stopped: %s", exc)
        finally:
            self._running = False
            self._safe_stop()

    def _safe_stop(self) -> None:
        with self._lock:
            if self._stopped:
                return
            self._stopped = True
        try:
            self._stop()
        except Exception as exc:
            log.error("could not stop the robot: %s", exc)

    def close(self) -> None:
        """Stop the thread, then the robot (idempotent)."""
        self._running = False
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self._safe_stop()

    def summary(self) -> dict:
        return {"posted": self.posted, "sent": self.sent, "superseded": self.superseded,
                "worst_step_rad": self.guard.worst_step,
                "fault": None if self.fault is None else str(self.fault)}
