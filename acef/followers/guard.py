"""What every real follower checks before a joint target reaches its robot.

A stream of IK solutions is not a safe command for a robot that executes what it is sent: the
first one may be far from where the robot stands, a jump in the leader becomes a jump in the
arm, and a NaN is a NaN. `MotionGuard` turns the stream into commands the robot can take:

- it refuses to start when the first target and the robot's joints disagree beyond a bound
  (`StartMismatch`, before anything moves);
- it ramps from the robot's joints to the stream over `ramp_s`;
- each command moves at most `max_speed·dt` from the last and changes speed by at most
  `max_accel·dt`, braking in time to meet the target (a moving one at its speed, a still one
  without overshoot);
- targets are clamped inside the joint limits and low-passed over `smoothing_s` (the IK's
  jitter — IMU noise — would otherwise shake a stiff servo);
- a non-finite target stops it (`NonFiniteTarget`): nothing non-finite is ever sent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acef.errors import DeviceError, InputError, SafetyStop


class StartMismatch(SafetyStop):
    """The first target is too far from the robot's joints to start towards it."""


class NonFiniteTarget(SafetyStop):
    """A NaN or an infinity in a joint target: the robot was stopped, nothing was sent."""


class ControllerFault(SafetyStop):
    """The robot's controller reported an error and stopped the arm."""


class LinkLost(DeviceError):  # noqa: N818 (a state of the link, like SafetyStop)
    """The connection to the robot's controller was lost; the arm was stopped where possible."""


@dataclass(frozen=True)
class MotionLimits:
    """Bounds on what the guard sends (rad, rad/s, rad/s², s)."""

    start_bound: float = 0.3
    max_speed: float = 1.0
    max_accel: float = 10.0
    ramp_s: float = 1.0
    limit_margin: float = 0.02
    smoothing_s: float = 0.03

    def __post_init__(self) -> None:
        for name in ("start_bound", "max_speed", "max_accel"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"motion limit {name} must be a positive number, got {value}")
        for name in ("ramp_s", "smoothing_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"motion limit {name} must be >= 0, got {value}")


GOAL_SPEED_FILTER_S = 0.03  # the goal's speed is a derivative of a noisy stream: low-passed
MAX_LATE = 3.0  # a late period counts up to this many periods: no leap after a stall


class MotionGuard:
    """Bounded commands at a fixed period `dt` from the robot's joints `q_robot`."""

    def __init__(self, q_robot: np.ndarray, lower: np.ndarray, upper: np.ndarray, dt: float,
                 limits: MotionLimits | None = None):
        self.limits = limits or MotionLimits()
        q_robot = np.asarray(q_robot, dtype=float)
        if not np.all(np.isfinite(q_robot)):
            raise NonFiniteTarget(f"the robot reports non-finite joints {q_robot.tolist()}; "
                                  "not starting")
        self.dt = dt
        margin = self.limits.limit_margin
        self.lower = np.asarray(lower, dtype=float) + margin
        self.upper = np.asarray(upper, dtype=float) - margin
        self.start = q_robot.copy()
        self.command = q_robot.copy()
        self.smoothed = q_robot.copy()
        self.goal = q_robot.copy()
        self.goal_speed = np.zeros_like(q_robot)
        self.velocity = np.zeros_like(q_robot)
        self.elapsed = 0.0
        self.started = False
        self.worst_step = 0.0

    def check_start(self, q_target: np.ndarray, q_robot: np.ndarray) -> None:
        """Refuse to start when any joint of the first target is beyond the bound."""
        if not np.all(np.isfinite(q_target)):
            raise NonFiniteTarget(f"non-finite first target {np.asarray(q_target).tolist()}")
        gap = np.abs(np.asarray(q_target, dtype=float) - q_robot)
        worst = int(np.argmax(gap))
        if gap[worst] > self.limits.start_bound:
            raise StartMismatch(
                f"refusing to start: the first target differs from the robot's joints by "
                f"{gap[worst]:.3f} rad at joint {worst + 1} (bound {self.limits.start_bound} "
                "rad); bring the robot to the start pose (its home, or where the leader's "
                "workspace is anchored) and start again"
            )
        self.start = np.asarray(q_robot, dtype=float).copy()
        self.command = self.start.copy()
        self.smoothed = self.start.copy()
        self.goal = self.start.copy()
        self.goal_speed = np.zeros_like(self.start)
        self.velocity[:] = 0.0
        self.elapsed = 0.0
        self.started = True

    def next(self, q_target: np.ndarray, elapsed: float | None = None) -> np.ndarray:
        """The command for this period: towards `q_target`, within every bound.

        `elapsed`: the time since the last command if the sender knows it (a thread that woke
        late), counted up to `MAX_LATE` periods, so the motion stays smooth in time."""
        if not np.all(np.isfinite(q_target)):
            raise NonFiniteTarget(
                f"non-finite joint target {np.round(np.asarray(q_target, float), 6).tolist()}; "
                "the robot was stopped and nothing was sent")
        lim = self.limits
        dt = self.dt if elapsed is None else min(max(elapsed, self.dt), MAX_LATE * self.dt)
        goal = np.clip(q_target, self.lower, self.upper)
        if lim.smoothing_s > 0:
            self.smoothed += (dt / (dt + lim.smoothing_s)) * (goal - self.smoothed)
            goal = self.smoothed
        if self.elapsed < lim.ramp_s:
            s = self.elapsed / lim.ramp_s
            goal = self.start + (3 * s * s - 2 * s * s * s) * (goal - self.start)
        self.elapsed += dt
        # the goal's own speed, where it moves like a motion (a jump is not a speed)
        moved = goal - self.goal
        self.goal = goal.copy()
        speed = np.where(np.abs(moved) <= lim.max_speed * dt, moved / dt, 0.0)
        self.goal_speed += (dt / (dt + GOAL_SPEED_FILTER_S)) * (speed - self.goal_speed)
        goal_speed = self.goal_speed
        error = goal - self.command
        # relative to the moving goal: the fastest approach from which whole steps of
        # max_accel·dt still meet it (n steps of braking cover a·dt²·n(n+1)/2)
        unit = lim.max_accel * dt * dt
        brake = lim.max_accel * dt * 0.5 * (np.sqrt(1.0 + 8.0 * np.abs(error) / unit) - 1.0)
        approach = np.clip(error / dt - goal_speed, -brake, brake)
        wanted = np.clip(goal_speed + approach, -lim.max_speed, lim.max_speed)
        change = np.clip(wanted - self.velocity, -lim.max_accel * dt, lim.max_accel * dt)
        velocity = self.velocity + change
        exact = error / dt  # land on the goal where that is within the acceleration bound
        land = ((velocity * error > 0) & (np.abs(velocity * dt) > np.abs(error))
                & (np.abs(exact - self.velocity) <= lim.max_accel * dt))
        velocity[land] = exact[land]
        self.velocity = velocity
        step = velocity * dt
        self.command = np.clip(self.command + step, self.lower, self.upper)
        self.worst_step = max(self.worst_step, float(np.max(np.abs(step))))
        return self.command.copy()

    def stopping_point(self) -> np.ndarray:
        """Where the command comes to rest braking at `max_accel`: the target that holds."""
        a_dt = self.limits.max_accel * self.dt
        reach = self.velocity * (np.abs(self.velocity) + a_dt) / (2.0 * self.limits.max_accel)
        return np.clip(self.command + reach, self.lower, self.upper)
