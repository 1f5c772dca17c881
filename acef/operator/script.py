"""Scripted hand motions: minimum-jerk moves between waypoints, and a reactive pause.

A script is a list of (duration, waypoint) segments in the leader's base frame. The operator
may be made to react to what it feels: while the felt force exceeds a threshold, the script
time stops advancing (the hand holds), as a person stops pushing against resistance.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np


def min_jerk(s: float) -> tuple[float, float]:
    """Position and velocity profile (per unit duration) of a minimum-jerk move at s ∈ [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4


@dataclass(frozen=True)
class Segment:
    """Move the hand to `target` in `duration` s while holding the trigger at `grip` (0–1)."""

    duration: float
    target: np.ndarray
    label: str = ""
    grip: float = 0.0


class HandScript:
    def __init__(self, start: np.ndarray, segments: list[Segment]):
        if any(seg.duration <= 0 for seg in segments):
            raise ValueError("every script segment needs a positive duration")
        self.start = np.asarray(start, dtype=float)
        self.segments = segments
        # floats, not numpy scalars: `sample` runs every physics step and bisects them
        self.ends = np.cumsum([seg.duration for seg in segments]).tolist()
        self._begins = [0.0, *self.ends[:-1]]
        self._waypoints = [self.start, *(np.asarray(seg.target, dtype=float) for seg in segments)]
        self.duration = self.ends[-1] if segments else 0.0

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, str]:
        """Hand position and velocity at script time t, and the current segment's label."""
        i = bisect.bisect_right(self.ends, t)  # the segment under way: the first to end after t
        if i == len(self.segments):
            label = self.segments[-1].label if self.segments else ""
            return self._waypoints[-1].copy(), np.zeros(3), label
        seg, previous = self.segments[i], self._waypoints[i]
        s, ds = min_jerk((t - self._begins[i]) / seg.duration)
        delta = self._waypoints[i + 1] - previous
        return previous + s * delta, ds * delta / seg.duration, seg.label

    def grip_at(self, t: float) -> float:
        """Trigger travel at script time t: the grip of the segment under way."""
        if not self.segments:
            return 0.0
        return self.segments[min(bisect.bisect_right(self.ends, t), len(self.segments) - 1)].grip


class ReactivePause:
    """Holds the script while the felt force's magnitude exceeds `threshold` (N)."""

    def __init__(self, threshold: float):
        self.threshold = threshold

    def holds(self, felt_force: np.ndarray) -> bool:
        return float(np.linalg.norm(felt_force)) > self.threshold
