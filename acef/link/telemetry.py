"""What the link measures about itself, in fixed memory: arrivals, round trips, clock offset.

`Arrivals` keeps one stream's sequence numbers honest: the newest message wins, an older or
repeated one is counted (reordered, duplicate) and never used, a gap is counted as lost.
`RoundTrip` turns echoed timestamps into the round-trip time and the offset between the two
machines' clocks (NTP's rule: the sample with the smallest round trip is the most honest), so
the one-way age of a state is known without synchronised clocks. `Samples` is a fixed ring
for medians and percentiles, so an hours-long session costs what its first second did.
"""

from __future__ import annotations

import math

import numpy as np

WINDOW = 1 << 14  # samples kept for quantiles (16 s at 1 kHz)
OFFSET_WINDOW_S = 5.0  # the clock offset follows the best round trip of the last 5-10 s


class Samples:
    """The last `window` values of one quantity, and the largest of the whole session."""

    def __init__(self, window: int = WINDOW):
        self._ring = np.zeros(window)
        self.count = 0
        self.worst = 0.0

    def add(self, value: float) -> None:
        self._ring[self.count % len(self._ring)] = value
        self.count += 1
        if value > self.worst:
            self.worst = value

    def summary_ms(self) -> dict[str, float | int | None]:
        """Median, p99 and max in ms; None (not 0) while there is no sample."""
        if not self.count:
            return {"median_ms": None, "p99_ms": None, "max_ms": None, "n": 0}
        kept = self._ring[: min(self.count, len(self._ring))]
        return {"median_ms": float(np.median(kept)) * 1e3,
                "p99_ms": float(np.percentile(kept, 99)) * 1e3,
                "max_ms": self.worst * 1e3, "n": self.count}


class Arrivals:
    """Sequence accounting for one stream; `offer` says whether a message is the newest yet."""

    def __init__(self) -> None:
        self.newest = -1
        self.received = 0
        self.lost = 0  # gaps in the sequence not (yet) filled by a late arrival
        self.reordered = 0  # arrived after a newer one: dropped
        self.duplicates = 0  # the same sequence number again: dropped
        self.superseded = 0  # fresh, but a newer one arrived in the same read: dropped

    def offer(self, seq: int) -> bool:
        self.received += 1
        if seq > self.newest:
            if self.newest >= 0:
                self.lost += seq - self.newest - 1
            self.newest = seq
            return True
        if seq == self.newest:
            self.duplicates += 1
        else:
            self.reordered += 1
            self.lost = max(0, self.lost - 1)  # it was counted lost when the gap opened
        return False

    def restart(self) -> None:
        """A new session or a restarted peer: its sequence starts again."""
        self.newest = -1

    def summary(self) -> dict[str, int]:
        return {"received": self.received, "lost": self.lost, "reordered": self.reordered,
                "duplicates": self.duplicates, "superseded": self.superseded}


class RoundTrip:
    """Round trips from echoed stamps, and the peer's clock offset from the best of them.

    Our message leaves at `sent` (our clock); the peer holds it `dwell` s and answers at
    `remote` (its clock); the answer arrives at `received`. The round trip is
    (received − sent) − dwell and the offset (peer − us) is remote − (sent + dwell + received)/2,
    exact when both directions take as long.
    """

    def __init__(self, window_s: float = OFFSET_WINDOW_S):
        self.window_s = window_s
        self.rtt = Samples()
        self.offset = 0.0
        self._best = (math.inf, 0.0)  # (rtt, offset) of the current window
        self._previous = (math.inf, 0.0)
        self._window_start = -math.inf

    def add(self, sent: float, dwell: float, remote: float, received: float) -> None:
        rtt = max(0.0, received - sent - dwell)
        self.rtt.add(rtt)
        if received - self._window_start > self.window_s:  # clocks drift: forget old samples
            self._previous, self._best = self._best, (math.inf, 0.0)
            self._window_start = received
        if rtt < self._best[0]:
            self._best = (rtt, remote - (sent + dwell + received) / 2)
        self.offset = min(self._best, self._previous)[1]

    def local(self, remote_time: float) -> float:
        """A time on the peer's clock, on ours."""
        return remote_time - self.offset
