"""An operator that follows a fixed script on the handle: the demo's and the ablation's person.

Every simulated operator offers the same face to the leader rig: `force` (one physics step of
the hand on the handle), `grip` (trigger travel), `orientation` (the wrist, read by the IMU),
`label` (what it is doing) and `done`.
"""

from __future__ import annotations

import numpy as np

from acef.operator.hand import Hand
from acef.operator.script import HandScript, ReactivePause

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


class ScriptedOperator:
    """A hand that follows a script on the handle, optionally holding against resistance.

    Each `force` call advances the script by one physics step (unless the hand holds) and
    returns the force on the handle; it serves a simulated leader directly and one behind the
    Dynamixel emulator alike. The wrist keeps the calibration orientation.
    """

    def __init__(self, hand: Hand, script: HandScript, pause: ReactivePause | None = None):
        self.hand = hand
        self.script = script
        self.pause = pause
        self.time = 0.0
        self.label = ""
        self.position = script.start.copy()

    @property
    def duration(self) -> float:
        """Script time (s) the operator needs, not counting holds."""
        return self.script.duration

    @property
    def done(self) -> bool:
        return self.time >= self.script.duration

    def force(self, tip: np.ndarray, tip_velocity: np.ndarray, dt: float) -> np.ndarray:
        holding = self.pause is not None and self.pause.holds(self.hand.felt_force)
        if not holding:
            self.time += dt
        self.position, velocity, self.label = self.script.sample(self.time)
        if holding:
            velocity = np.zeros(3)
        return self.hand.force_on_handle(self.position, velocity, tip, tip_velocity)

    def grip(self) -> float:
        return self.script.grip_at(self.time)

    def orientation(self) -> np.ndarray:
        return IDENTITY
