"""The paper's cue on a stiff robot, and the joint velocities of a robot's fixed-rate reports.

The paper's cue is the tracking error of a *soft* follower. A position-servoed arm (xArm in
servo mode, UR servoJ) barely deviates: it pushes as hard as its motors allow. Its adapter
estimates the contact force instead (`contact_force`: the UR's flange sensor, the xArm's joint
torques through the momentum observer), and for the paper cue mode that force, past a dead
band that swallows the estimate's error, becomes a virtual deflection: the follower reports
its TCP at x + F/k_cue, where a spring of stiffness k_cue pushed by F would be. The loop's Δee
then is −F/k_cue in contact, and the same virtual-spring renderer turns it into the felt
force. So on these robots the paper cue means "the arm is pushing on something with F",
scaled by 1/k_cue — not "the arm lags its target". (The observer cue mode renders
`contact_force` itself and ignores the deflection.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acef.errors import InputError


@dataclass(frozen=True)
class CueConfig:
    """`stiffness`: N/m, the contact force that reads as 1 m of lag (1000: 10 N ≈ 1 cm, where
    the default factor reaches 1). `deadband`: N of estimate treated as no contact."""

    stiffness: float = 1000.0
    deadband: float = 2.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.stiffness) and self.stiffness > 0):
            raise InputError(f"cue stiffness must be a positive number (N/m), got {self.stiffness}")
        if not (math.isfinite(self.deadband) and self.deadband >= 0):
            raise InputError(f"cue deadband must be >= 0 (N), got {self.deadband}")

    def deflection(self, force: np.ndarray) -> np.ndarray:
        """Where a spring of stiffness k_cue pushed by `force` past the dead band would put
        the TCP (m). The dead band is a soft one, so the cue does not step where the estimate
        crosses it."""
        norm = float(np.sqrt(force @ force))
        if norm <= self.deadband:
            return np.zeros(3)
        return force * ((norm - self.deadband) / norm) / self.stiffness


class ReportDerivatives:
    """q̇ from positions a robot reports at a fixed `period` (s) without timestamps: the
    difference since the previous report over the frames between them, unfiltered (the
    momentum observer wants the arm's own velocity; a low-pass here lags its momentum behind
    its torques, which read as a force in free motion — 3 N rms with 10 ms on the emulated
    xArm against 1.1 N without — and the observer smooths its force itself).

    Each report is placed on the robot's frame clock: the frame after the previous one, or
    later when reports were dropped, by its arrival time against a clock that follows the
    arrivals slowly. The host's scheduling jitter (a late report, then an early one) is not
    the robot's motion, and must not become a spike in q̇.
    """

    def __init__(self, q0: np.ndarray, period: float, clock_gain: float = 0.02):
        self.period = period
        self.clock_gain = clock_gain
        self.q = np.array(q0, dtype=float)
        self.qd = np.zeros_like(self.q)
        self.frame = 0
        self.origin: float | None = None  # arrival time of frame 0 on the followed clock

    def update(self, q: np.ndarray, t: float) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if self.origin is None:
            self.q[:] = q
            self.origin = t
            return self.qd
        frame = max(self.frame + 1, round((t - self.origin) / self.period))
        self.origin += self.clock_gain * (t - (self.origin + frame * self.period))
        self.qd = (q - self.q) / ((frame - self.frame) * self.period)
        self.frame = frame
        self.q[:] = q
        return self.qd
