"""The simulated person's fingers inside a data glove: a hand closure becomes finger angles.

A person's open hand, fist and thumb opposition differ (hand size, habit): each is drawn once
per person around typical joint angles. The fingers follow the intended closure (the
operator's `grip`, 0 open … 1 fist) with a hand's time constant, and a little tremor rides on
the angles, so the glove stream passes through intermediate poses as a real closing hand does.
Angles are per finger, proximal joint first (the thumb: rotation across the palm, then its two
flexions), in the glove's units (rad).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from acef.robots.spec import FINGERS

OPEN = {"thumb": (0.05, 0.05, 0.05), "index": (0.05, 0.08, 0.05), "middle": (0.05, 0.08, 0.05),
        "ring": (0.06, 0.08, 0.05), "pinky": (0.08, 0.08, 0.05)}
FIST = {"thumb": (0.95, 0.60, 0.70), "index": (1.45, 1.65, 1.00), "middle": (1.50, 1.70, 1.05),
        "ring": (1.45, 1.70, 1.05), "pinky": (1.40, 1.65, 1.00)}
OPPOSITION = {"thumb": (1.00, 0.15, 0.10)} | {f: OPEN[f] for f in FINGERS[1:]}


@dataclass(frozen=True)
class FingerPoses:
    """One person's glove angles (rad) in the three calibration poses."""

    open: dict[str, np.ndarray]
    fist: dict[str, np.ndarray]
    opposition: dict[str, np.ndarray]


def draw_poses(rng: np.random.Generator, spread: float = 0.1) -> FingerPoses:
    """A person: each pose's angles scaled by ±`spread` per finger around the typical ones."""
    def person(pose: dict[str, tuple[float, ...]], scales: dict[str, float]
               ) -> dict[str, np.ndarray]:
        return {f: np.asarray(pose[f]) * scales[f] for f in FINGERS}

    fist_scale = {f: float(rng.uniform(1 - spread, 1 + spread)) for f in FINGERS}
    open_scale = {f: float(rng.uniform(0.5, 1.5)) for f in FINGERS}
    opposition = person(OPPOSITION, open_scale)
    opposition["thumb"] = np.asarray(OPPOSITION["thumb"]) * fist_scale["thumb"]
    return FingerPoses(person(OPEN, open_scale), person(FIST, fist_scale), opposition)


class SimulatedFingers:
    """Finger angles that close towards the intended closure with time constant `tau` (s)."""

    def __init__(self, poses: FingerPoses, rng: np.random.Generator, tau: float = 0.08,
                 tremor_rad: float = 0.005):
        self.poses = poses
        self.rng = rng
        self.tau = tau
        self.tremor_rad = tremor_rad
        self.closure = 0.0

    def advance(self, dt: float, intended: float) -> None:
        """Move the hand for `dt` s towards `intended` closure (clamped to [0, 1])."""
        goal = min(max(float(intended), 0.0), 1.0)
        self.closure += (goal - self.closure) * min(1.0, dt / self.tau)

    def angles(self) -> dict[str, list[float]]:
        """What the glove measures now: the pose at the current closure, with tremor."""
        return self.pose_angles(self.closure)

    def pose_angles(self, closure: float, opposition: bool = False) -> dict[str, list[float]]:
        """The glove angles of the open→fist path at `closure` (or, `opposition`, the
        opposition pose), with tremor."""
        p = self.poses
        out = {}
        for f in FINGERS:
            base = p.opposition[f] if opposition else p.open[f] + closure * (p.fist[f] - p.open[f])
            out[f] = (base + self.rng.normal(0.0, self.tremor_rad, base.size)).tolist()
        return out
