"""The leader's trigger as the episode button: a double squeeze starts or saves an episode.

The trigger is the gripper's input, so a plain press cannot be a button: two full squeezes
(closure above `SQUEEZED`, released below `RELEASED` in between) within `WINDOW_S` are
"toggle" (start an episode, or save the open one as a success). The gripper follows the
squeezes as always; do it with nothing in the gripper. Failure and discard stay on the keyboard.
"""

from __future__ import annotations

import time

from acef.inputs.events import EpisodeEvents
from acef.teleop.interfaces import GripperInput

SQUEEZED = 0.85
RELEASED = 0.3
WINDOW_S = 0.8


class DoubleSqueeze:
    """Passes `trigger`'s closure through to the loop and watches it for double squeezes."""

    def __init__(self, trigger: GripperInput, clock=time.monotonic):
        self.trigger = trigger
        self.events = EpisodeEvents()
        self._clock = clock
        self._down = False
        self._first: float | None = None

    def closure(self) -> float:
        value = self.trigger.closure()
        if not self._down and value > SQUEEZED:
            self._down = True
            now = self._clock()
            if self._first is not None and now - self._first <= WINDOW_S:
                self.events.push("toggle")
                self._first = None
            else:
                self._first = now
        elif self._down and value < RELEASED:
            self._down = False
        return value

    def pop(self) -> list[str]:
        return self.events.pop()
