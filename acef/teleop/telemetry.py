"""Per-stage timing of the loop in fixed memory: where each tick's time goes, stage by stage.

A session may run for hours at 1 kHz, so nothing here grows: the last `window` ticks are kept
in a ring for medians and percentiles, and whole-session figures (ticks, total and worst tick)
are running values. `add` is a row copy and a few float operations, the same cost on the
first tick and the ten-millionth.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

STAGES = ("leader", "retarget", "ik", "follower", "feedback", "render", "world")
WINDOW = 1 << 16  # ticks kept for quantiles: 65 s at 1 kHz, 3.7 MB


class StageTimes:
    """Durations (s) of each stage of the last `window` ticks, and session totals."""

    def __init__(self, window: int = WINDOW):
        if window < 1:
            raise ValueError(f"telemetry window must be >= 1 tick, got {window}")
        self._ring = np.zeros((window, len(STAGES)))
        self.count = 0
        self.total_s = 0.0
        self.worst_s = 0.0

    def add(self, durations: Sequence[float]) -> None:
        self._ring[self.count % len(self._ring)] = durations
        self.count += 1
        tick = sum(durations)
        self.total_s += tick
        if tick > self.worst_s:
            self.worst_s = tick

    @property
    def array(self) -> np.ndarray:
        """The kept ticks' stage durations, oldest first (a copy)."""
        n = len(self._ring)
        if self.count <= n:
            return self._ring[: self.count].copy()
        start = self.count % n
        return np.concatenate([self._ring[start:], self._ring[:start]])

    def tick_times(self) -> np.ndarray:
        """Whole-tick durations of the kept ticks, oldest first."""
        return self.array.sum(axis=1)

    def summary(self) -> dict[str, dict[str, float]]:
        """Median and p99 (µs) of each stage and of the whole tick over the kept ticks; the
        tick's entry adds the session's worst and mean and the number of ticks behind them."""
        out: dict[str, dict[str, float]] = {}
        rows = self.array
        values = np.column_stack([rows, rows.sum(axis=1)]) if self.count else None
        for i, name in enumerate([*STAGES, "tick"]):
            if values is None:
                out[name] = {"median_us": 0.0, "p99_us": 0.0}
                continue
            out[name] = {
                "median_us": float(np.median(values[:, i]) * 1e6),
                "p99_us": float(np.percentile(values[:, i], 99) * 1e6),
            }
        out["tick"].update({
            "worst_us": self.worst_s * 1e6,
            "mean_us": self.total_s / self.count * 1e6 if self.count else 0.0,
            "ticks": float(self.count),
            "window_ticks": float(min(self.count, len(self._ring))),
        })
        return out
