"""The leader's watchdog: how much of the force cue a remote follower's state still supports.

The cue is Δee = target − follower TCP; with a stale TCP it is a force about the past. So
while the newest state in which the robot follows the leader is fresh (younger than
`stale_s`) the cue is rendered in full; once it is older, the cue fades linearly to zero over
`ramp_s`, and then the leader must let go (torque off): the leader's torque is off at the
latest `stale_s + ramp_s` after the last good state. The torque a tick leaves on stays on
until the next tick, so the leader lets go one tick period (`tick_s`) early: a tick on time
then never leaves the torque on past the budget (a late one only by its lateness). A state
saying the robot holds (its own watchdog fired: our commands stopped reaching it) counts as
no good state. When good states return the leader is re-armed and the cue ramps in from
zero over `ramp_s`; the robot itself only follows again after the operator re-aligned
(`acef.link.engage`), so that is when.

Times are the leader's clock (`time.perf_counter()`); a state's time is its sender stamp
moved onto our clock (`RoundTrip.local`), so a state delayed in the network ages as it should.
"""

from __future__ import annotations

import logging
import math

log = logging.getLogger("acef.link")

STALE_S = 0.05
RAMP_S = 0.1


class CueWatchdog:
    def __init__(self, stale_s: float = STALE_S, ramp_s: float = RAMP_S, tick_s: float = 0.0):
        if not (stale_s > 0 and ramp_s > 0 and tick_s >= 0):
            raise ValueError(f"need stale_s > 0, ramp_s > 0 and tick_s >= 0, got {stale_s}, "
                             f"{ramp_s}, {tick_s}")
        self.stale_s, self.ramp_s, self.tick_s = stale_s, ramp_s, tick_s
        self.gain = 0.0  # the share of the cue to render now, in [0, 1]
        self.lost = False  # the leader must be torque-off (latched until good states return)
        self._good_until = -math.inf  # our time until which the newest good state is fresh
        self._engaged_since: float | None = None
        self._fading = False
        self.fades = 0  # times the state went stale (the cue started to fade)
        self.losses = 0  # times the cue faded out and the leader let go
        self.recoveries = 0  # times good states came back after a loss
        self.worst_age_armed_s = 0.0  # oldest good state while the leader was armed
        self.worst_let_go_s = 0.0  # the good state's age when the leader let go (wall time)

    def update(self, now: float, good_state_time: float | None) -> float:
        """One leader tick at `now`; `good_state_time`: our time of the newest state in which
        the robot followed (None: none yet). Returns the cue's gain."""
        if self._good_until == -math.inf:
            self._good_until = now + self.stale_s  # the session's first tick: a grace period
        if good_state_time is not None:
            self._good_until = max(self._good_until, good_state_time + self.stale_s)
        fresh = now <= self._good_until
        if fresh:
            if self.lost:
                self.lost = False
                self.recoveries += 1
                self._engaged_since = now
                log.warning("link: the robot follows again; leader re-armed, cue ramping in")
            elif self._engaged_since is None and good_state_time is not None:
                self._engaged_since = now
            if self._fading:  # stale for less than the ramp: ramp back up from where it is
                self._fading = False
                self._engaged_since = now - self.gain * self.ramp_s
        elif not self._fading:
            self._fading = True
            self.fades += 1
        fall = min(1.0, (self._good_until + self.ramp_s - self.tick_s - now) / self.ramp_s)
        if fall <= 0.0 and not self.lost:
            self.lost = True
            self.losses += 1
            age = now - self._good_until + self.stale_s
            self.worst_let_go_s = max(self.worst_let_go_s, age)
            log.warning("link: no fresh follower state for %.0f ms; cue faded out, leader "
                        "torque off, the robot holds by itself", age * 1e3)
        if not self.lost:
            age = now - self._good_until + self.stale_s
            if age > self.worst_age_armed_s:
                self.worst_age_armed_s = age
        rise = 0.0 if self._engaged_since is None else \
            min(1.0, (now - self._engaged_since) / self.ramp_s)
        self.gain = max(0.0, min(rise, fall))
        return self.gain

    def summary(self) -> dict[str, float | int]:
        return {"stale_ms": self.stale_s * 1e3, "ramp_ms": self.ramp_s * 1e3,
                "fades": self.fades, "losses": self.losses, "recoveries": self.recoveries,
                "worst_good_state_age_armed_ms": self.worst_age_armed_s * 1e3,
                "worst_let_go_after_ms": self.worst_let_go_s * 1e3}
