"""A spring-loaded trigger made of one Dynamixel: position → gripper command, spring as data.

The trigger motor runs in current-based position mode with its goal position at the open
position: the position loop pulls the trigger back like a spring, and the goal current caps the
force the finger has to overcome. This module only computes values; the bus module writes them
(operating mode 11, goal current 102, position P gain 84, goal position 116 on an XM430).

Positions are compared modulo one turn, so a calibration survives the single-turn wrap that a
power cycle can introduce.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

from acef.devices.hand.command import HandCommand
from acef.errors import InputError

CURRENT_BASED_POSITION = 5  # Dynamixel operating mode
MIN_SPAN_RAD = 0.05


def wrap_pi(a: float) -> float:
    """Angle in [-π, π)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def circular_mean(angles: Sequence[float]) -> float:
    """Mean direction, immune to samples straddling ±π."""
    if not angles:
        raise ValueError("no samples")
    s = sum(math.sin(a) for a in angles)
    c = sum(math.cos(a) for a in angles)
    return math.atan2(s, c)


@dataclass(frozen=True)
class TriggerCalibration:
    """Trigger positions (rad) when released (open) and fully pulled (closed)."""

    open_rad: float
    closed_rad: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.open_rad) and math.isfinite(self.closed_rad)):
            raise InputError("trigger calibration positions must be finite")
        if abs(self.span_rad) < MIN_SPAN_RAD:
            raise InputError(
                f"open and closed trigger positions are {abs(self.span_rad):.3f} rad apart; "
                f"need at least {MIN_SPAN_RAD} rad: was the trigger pulled during calibration?"
            )

    @property
    def span_rad(self) -> float:
        """Signed travel from open to closed, the short way round."""
        return wrap_pi(self.closed_rad - self.open_rad)

    @classmethod
    def from_samples(
        cls, open_samples: Sequence[float], closed_samples: Sequence[float]
    ) -> TriggerCalibration:
        """Calibrate from positions recorded while released and while fully pulled."""
        return cls(circular_mean(open_samples), circular_mean(closed_samples))

    def to_dict(self) -> dict[str, float]:
        """JSON-ready form."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TriggerCalibration:
        """Inverse of ``to_dict``."""
        return cls(float(d["open_rad"]), float(d["closed_rad"]))


@dataclass(frozen=True)
class TriggerSpring:
    """Feel of the trigger: the current cap sets the force, the P gain the stiffness.

    0.15 A is about 6 % of the XM430's stall current, well inside the ~20 % ROBOTIS suggests
    for continuous load; the P gain is below the factory 800 for a softer spring.
    """

    goal_current_a: float = 0.15
    position_p_gain: int = 400

    def __post_init__(self) -> None:
        if not 0.0 < self.goal_current_a <= 1.0:
            raise InputError("trigger goal current must be in (0, 1] A")
        if not 0 < self.position_p_gain <= 16383:
            raise InputError("position P gain must be in 1..16383")


@dataclass(frozen=True)
class TriggerServoCommand:
    """What the bus module writes to the trigger motor once at start-up."""

    operating_mode: int
    goal_position_rad: float
    goal_current_a: float
    position_p_gain: int


class TriggerInput:
    """Maps the trigger's position to a gripper command in [0, 1].

    ``deadband`` (fraction of travel) at both ends makes a released trigger read exactly 0 and a
    fully pulled one exactly 1 despite spring play and noise.
    """

    def __init__(
        self,
        calibration: TriggerCalibration,
        spring: TriggerSpring | None = None,
        deadband: float = 0.03,
    ) -> None:
        if not 0.0 <= deadband < 0.5:
            raise InputError("deadband must be in [0, 0.5)")
        self.calibration = calibration
        self.spring = spring or TriggerSpring()
        self.deadband = deadband

    def gripper(self, position_rad: float) -> float:
        """Closure in [0, 1] for a trigger position (rad)."""
        if not math.isfinite(position_rad):
            raise ValueError(f"trigger position {position_rad!r} is not finite")
        c = self.calibration
        x = wrap_pi(position_rad - c.open_rad) / c.span_rad
        x = (x - self.deadband) / (1.0 - 2.0 * self.deadband)
        return min(1.0, max(0.0, x))

    def command(self, position_rad: float, t: float) -> HandCommand:
        """HandCommand for a position read at monotonic time ``t``."""
        return HandCommand(self.gripper(position_rad), t)

    def servo_command(self) -> TriggerServoCommand:
        """Spring set-up: current-based position mode, goal = open position, capped current."""
        return TriggerServoCommand(
            CURRENT_BASED_POSITION,
            self.calibration.open_rad,
            self.spring.goal_current_a,
            self.spring.position_p_gain,
        )
