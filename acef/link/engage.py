"""The robot's side of the link: which joint target the robot servos to, step by step.

The robot follows the leader only while commands are fresh. No fresh command within
`dead_time_s` → **hold**: the target freezes where it is (a real robot engages its own stop).
When commands come back, or a new leader connects, the robot does not move towards them:
**align** waits until the commanded joints agree with the held target within
`align_bound_rad` (the operator brings the leader back to where the robot is), then **ramp**
blends from the held target to the live command over `ramp_s`, then **follow**. Every step
the target moves at most `max_joint_speed`·dt per joint, so no gap in the stream, however
long, becomes a jump, and it stays inside the joint limits.

    idle ──cmd──► align ──agree──► ramp ──ramp_s──► follow
                    ▲                 │                │
                    └──── cmd ◄── hold ◄── no cmd for dead_time_s
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from acef.errors import InputError

log = logging.getLogger("acef.link")

MODES = ("idle", "align", "ramp", "follow", "hold")
FOLLOWING = ("ramp", "follow")  # the robot moves with the leader


@dataclass(frozen=True)
class EngageConfig:
    """The robot side's safety parameters (times in s, angles in rad)."""

    dead_time_s: float = 0.1
    align_bound_rad: float = 0.1
    ramp_s: float = 0.5
    max_joint_speed: float = 2.5  # rad/s; the IK's own limit, so it bites only after a gap

    def __post_init__(self) -> None:
        for name in ("dead_time_s", "align_bound_rad", "ramp_s", "max_joint_speed"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"robot server {name} must be a positive number, got {value}")


class Engagement:
    """The target the robot servos to, from the newest command and how old it is."""

    def __init__(self, q: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 config: EngageConfig | None = None):
        self.config = config or EngageConfig()
        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)
        self.target = np.clip(np.asarray(q, float), self.lower, self.upper)
        self.mode = "idle"
        self.align_error = 0.0  # max |command − held target| while aligning (rad)
        self._cmd: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.command_time = -math.inf  # when the newest command arrived (robot clock)
        self._ramp_from = self.target.copy()
        self._ramp_start = 0.0
        self._zero = np.zeros_like(self.target)
        self.holds = 0
        self.engagements = 0
        self.worst_hold_after_s = 0.0  # the oldest command age at which a hold began (wall)
        self.steps_following_since_cmd = 0  # steps under the current command while following
        self.worst_steps_following_stale = 0  # most steps followed without a fresh command
        self.worst_target_step = 0.0  # largest change of the target in one step (rad)
        self.worst_align_wait = 0.0  # the largest misalignment the robot held still for (rad)

    def command(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, now: float) -> None:
        """A fresh command (the newest of the session) arrived at `now`."""
        self._cmd = (q, qd, qdd)
        self.command_time = now
        self.steps_following_since_cmd = 0

    def restart(self) -> None:
        """A new leader session: it must align before the robot moves."""
        self._cmd, self.command_time = None, -math.inf
        self.mode = "idle"

    def update(self, now: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The target, velocity and acceleration feed-forward for the step starting `now`."""
        c = self.config
        age = now - self.command_time
        if self._cmd is None or age > c.dead_time_s:
            if self.mode in (*FOLLOWING, "align"):
                self.mode = "hold"
                self.holds += 1
                self.worst_hold_after_s = max(self.worst_hold_after_s, age)
                log.warning("link: no command for %.0f ms; the robot holds", age * 1e3)
            return self.target, self._zero, self._zero
        q, qd, qdd = self._cmd
        if self.mode in ("idle", "hold"):
            self.mode = "align"
            log.warning("link: commands again; the robot waits until the leader agrees within"
                        " %.2f rad", c.align_bound_rad)
        if self.mode == "align":
            self.align_error = float(np.max(np.abs(q - self.target)))
            if self.align_error > c.align_bound_rad:
                self.worst_align_wait = max(self.worst_align_wait, self.align_error)
                return self.target, self._zero, self._zero
            self.mode = "ramp"
            self.engagements += 1
            self._ramp_from = self.target.copy()
            self._ramp_start = now
            log.warning("link: leader and robot agree (%.3f rad); ramping in over %.1f s",
                        self.align_error, c.ramp_s)
        share = 1.0
        if self.mode == "ramp":
            share = min(1.0, (now - self._ramp_start) / c.ramp_s)
            if share >= 1.0:
                self.mode = "follow"
        desired = self._ramp_from + share * (q - self._ramp_from) if share < 1.0 else q
        limit = c.max_joint_speed * dt
        step = np.clip(np.clip(desired, self.lower, self.upper) - self.target, -limit, limit)
        self.target = self.target + step
        self.worst_target_step = max(self.worst_target_step, float(np.max(np.abs(step))))
        self.steps_following_since_cmd += 1
        self.worst_steps_following_stale = max(self.worst_steps_following_stale,
                                               self.steps_following_since_cmd - 1)
        return self.target, share * qd, share * qdd
