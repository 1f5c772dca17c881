"""The force cue on a stiff robot: the contact force estimated from the robot's own joint
torques, rendered as the tracking error a compliant follower would have had.

The paper's cue is the tracking error of a *soft* follower. A position-servoed arm (xArm in
servo mode, UR servoJ) barely deviates: it pushes as hard as its motors allow. What it does
report are its joint torques, so

    J(q)ᵀ·W_env = τ_model(q, q̇, q̈) − τ_measured

where τ_model is the arm's inverse dynamics in free space (MuJoCo's `mj_inverse` on acef's model
of the arm and its gripper) and W_env the wrench the environment exerts on the tool (solved by
damped least squares at the TCP). Its force part F, past a dead band that swallows the model's
error, becomes a virtual deflection: the follower reports its TCP at x + F/k_cue, where a
spring of stiffness k_cue pushed by F would be. The loop's Δee then is −F/k_cue in contact, and
the same virtual-spring renderer turns it into the felt force. So on this robot the cue means
"the arm is pushing on something with F", scaled by 1/k_cue — not "the arm lags its target".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acef.errors import InputError

SETTLE_REPORTS = 3  # after a stall, the derivative filters need this many regular reports
MAX_BLIND_REPORTS = 6  # never distrust more reports in a row than this (60 ms at 100 Hz)


@dataclass(frozen=True)
class CueConfig:
    """`stiffness`: N/m, the contact force that reads as 1 m of lag (1000: 10 N ≈ 1 cm, where
    the default factor reaches 1). `deadband`: N of estimate treated as no contact."""

    stiffness: float = 1000.0
    deadband: float = 2.0
    damping: float = 1e-3

    def __post_init__(self) -> None:
        if not (math.isfinite(self.stiffness) and self.stiffness > 0):
            raise InputError(f"cue stiffness must be a positive number (N/m), got {self.stiffness}")
        if not (math.isfinite(self.deadband) and self.deadband >= 0):
            raise InputError(f"cue deadband must be >= 0 (N), got {self.deadband}")


class ContactEstimate:
    """W_env from measured joint torques, at the TCP; `update` gives its linear part, the
    contact force on the robot (N, base frame).

    The raw estimate is a median over the last `window` reports before the bias and the dead
    band: a jerk of the arm between two reports puts an inertial torque in one report that
    positions sampled at 100 Hz cannot explain, a one-frame spike that contact never is.
    """

    def __init__(self, config: CueConfig | None = None, window: int = 5):
        self.config = config or CueConfig()
        self.window = window
        self.bias = np.zeros(3)
        self._recent: list[np.ndarray] = []
        self._last = np.zeros(3)

    def raw(self, tau_measured: np.ndarray, tau_model: np.ndarray,
            jacobian: np.ndarray) -> np.ndarray:
        """One report's force: solve Jᵀ·W = τ_model − τ_measured (damped least squares)."""
        residual = tau_model - np.asarray(tau_measured, dtype=float)
        jjt = jacobian @ jacobian.T
        jjt[np.diag_indices(6)] += self.config.damping
        return np.linalg.solve(jjt, jacobian @ residual)[:3]

    def update(self, raw: np.ndarray, trusted: bool = True) -> np.ndarray:
        """The newest report's raw force in; the contact force out (median, bias, dead band
        — a soft one, so the cue does not step where the estimate crosses it). An untrusted
        report (its derivatives came out of a stall) is skipped: the force holds."""
        if not trusted:
            return self._last
        self._recent.append(raw)
        del self._recent[: -self.window]
        f = np.median(self._recent, axis=0) - self.bias
        norm = float(np.sqrt(f @ f))
        self._last = (np.zeros(3) if norm <= self.config.deadband
                      else f * ((norm - self.config.deadband) / norm))
        return self._last

    def deflection(self, force: np.ndarray) -> np.ndarray:
        """Where a spring of stiffness k_cue pushed by `force` would put the TCP (m)."""
        return force / self.config.stiffness


class ReportDerivatives:
    """q̇ and q̈ from positions a robot reports at a fixed `period` (s) without timestamps,
    low-passed with time constant `tau` (s).

    Each report is placed on the robot's frame clock: the frame after the previous one, or
    later when reports were dropped, by its arrival time against a clock that follows the
    arrivals slowly. The host's scheduling jitter (a late report, then an early one) is not
    the robot's motion, and must not become a spike in q̈. After a stall (a dropped report,
    or one a period or more off the clock) `settling` counts the reports whose q̈ is not to
    be trusted — never more than `MAX_BLIND_REPORTS` in a row.
    """

    def __init__(self, q0: np.ndarray, period: float, tau: float = 0.01,
                 clock_gain: float = 0.02):
        self.period = period
        self.tau = tau
        self.clock_gain = clock_gain
        self.q = np.array(q0, dtype=float)
        self.qd = np.zeros_like(self.q)
        self.qdd = np.zeros_like(self.q)
        self.frame = 0
        self.origin: float | None = None  # arrival time of frame 0 on the followed clock
        self.settling = 0  # reports left until the derivatives are past the last stall
        self.blind = 0  # reports in a row not trusted

    def update(self, q: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        q = np.asarray(q, dtype=float)
        if self.origin is None:
            self.q[:] = q
            self.origin = t
            return self.qd, self.qdd
        frame = max(self.frame + 1, round((t - self.origin) / self.period))
        offset = t - (self.origin + frame * self.period)
        self.origin += self.clock_gain * offset
        if (frame != self.frame + 1 or abs(offset) > self.period) and not self.blind:
            self.settling = SETTLE_REPORTS  # a stall: dropped or delayed, we cannot tell
            self.blind += 1
        elif self.settling:
            self.settling -= 1
            self.blind += 1
        else:
            self.blind = 0
        if self.blind > MAX_BLIND_REPORTS:  # a host that stalls all the time: trust anyway
            self.settling = 0
            self.blind = 0
        dt = (frame - self.frame) * self.period
        self.frame = frame
        alpha = dt / (dt + self.tau)
        qd = self.qd + alpha * ((q - self.q) / dt - self.qd)
        self.qdd = self.qdd + alpha * ((qd - self.qd) / dt - self.qdd)
        self.qd = qd
        self.q[:] = q
        return self.qd, self.qdd
