"""A fixed-rate clock for the loop, which counts missed deadlines, late wake-ups and lateness.

Tick k is due to start at t0 + k·T and to finish by t0 + (k+1)·T. In real time the clock
sleeps (then spins the last 0.2 ms) until the next start; it counts a *missed deadline* when a
tick finishes after its due end, a *late wake-up* when the OS hands the thread back more than
`wake_tolerance` after the due start, and keeps the worst lateness. When not in real time
(simulation) only the tick's own work is held against the period.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

from acef.errors import InputError

log = logging.getLogger("acef.teleop")

SPIN_S = 2e-4  # the last part of each wait is spun, not slept: sleep overshoots by ~60 µs


class RateClock:
    """Paces ticks at `rate_hz` when `realtime`; otherwise only measures."""

    def __init__(self, rate_hz: float, realtime: bool = True, wake_tolerance: float = 0.2,
                 sleep: Callable[[float], None] = time.sleep):
        """`wake_tolerance`: the share of a period a wake-up may be late before it counts."""
        if not rate_hz > 0:
            raise InputError(f"loop rate must be positive, got {rate_hz}")
        self.period = 1.0 / rate_hz
        self.realtime = realtime
        self._sleep = sleep
        self.wake_tolerance_s = wake_tolerance * self.period
        self.ticks = 0
        self.misses = 0
        self.late_wakeups = 0
        self.worst_lateness_s = 0.0
        self._due = time.perf_counter()  # when the current tick was due to start
        self._last_warning = 0.0

    def start(self) -> None:
        """The first tick starts now (call right before the loop's first tick)."""
        self._due = time.perf_counter()

    def wait(self, work_seconds: float) -> None:
        """Call at the end of each tick with the time its work took."""
        now = time.perf_counter()
        self.ticks += 1
        lateness = (now - (self._due + self.period)) if self.realtime \
            else work_seconds - self.period
        if lateness > 0:
            self.misses += 1
            self.worst_lateness_s = max(self.worst_lateness_s, lateness)
            self._warn(work_seconds, now)
        if not self.realtime:
            return
        self._due += self.period
        if now - self._due > self.period:  # fell behind: start afresh rather than catch up
            self._due = now
            return
        remaining = self._due - time.perf_counter()
        if remaining > SPIN_S:
            self._sleep(remaining - SPIN_S)
        woke = time.perf_counter()
        while woke < self._due:
            woke = time.perf_counter()
        if woke - self._due > self.wake_tolerance_s:
            self.late_wakeups += 1

    def _warn(self, work_seconds: float, now: float) -> None:
        """At most once a second, so a slow machine is told, not flooded."""
        if now - self._last_warning > 1.0:
            log.warning(
                "tick took %.0f µs of a %.0f µs period (%d of %d ticks missed their deadline)",
                work_seconds * 1e6, self.period * 1e6, self.misses, self.ticks,
            )
            self._last_warning = now

    def summary(self) -> dict[str, float]:
        return {
            "rate_hz": 1.0 / self.period,
            "ticks": self.ticks,
            "deadline_misses": self.misses,
            "late_wakeups": self.late_wakeups,
            "worst_lateness_us": self.worst_lateness_s * 1e6,
        }
