"""A glove on a dexterous hand: the hand's joint targets from the newest glove sample.

The retargeting runs only when a new sample has arrived (a glove streams at ~100 Hz, the loop
ticks at 1 kHz); in between, the last targets are returned unchanged. A glove that falls
silent for longer than `stale_after_s` leaves the hand holding its last command — never
opening it and dropping what it holds — and the gap is counted and logged once per gap.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

import numpy as np

from acef.devices.hand.glove import GloveSample, GloveSource
from acef.retarget.hand import JointRetargeter

LOG = logging.getLogger(__name__)
STALE_AFTER_S = 0.1


class GloveHand:
    """A `HandInput` (hand joint targets) and a `GripperInput` (mean finger flexion).

    `clock` is the time base of the samples' `t_device` (a simulation passes its own clock,
    so staleness is judged in simulated time); without it the receive time `t` is compared with
    `time.monotonic()`.
    """

    def __init__(self, source: GloveSource, retargeter: JointRetargeter,
                 stale_after_s: float = STALE_AFTER_S, clock: Callable[[], float] | None = None):
        self.source = source
        self.retargeter = retargeter
        self.stale_after_s = stale_after_s
        self.clock = clock
        self.command = retargeter.map.open_pose  # what the hand holds before the first sample
        self.flexion = 0.0
        self.stale = True
        self.stale_ticks = 0
        self.stale_gaps = 0
        self.samples = 0
        self._sample: GloveSample | None = None
        self._checked = False

    def age(self, sample: GloveSample) -> float:
        """How old `sample` is now (s), in the clock's time base."""
        if self.clock is not None:
            return self.clock() - sample.t_device
        return time.monotonic() - sample.t

    def targets(self) -> np.ndarray:
        """The hand's joint targets (rad, `HandSpec.joints` order) for this tick."""
        sample = self.source.latest()
        if sample is None or self.age(sample) > self.stale_after_s:
            self._hold(sample)
            return self.command
        self.stale = False
        if sample is not self._sample:
            if not self._checked:
                joints = {f: len(a) for f, a in sample.fingers.items()}
                self.retargeter.calibration.check_glove(joints, "glove stream")
                self._checked = True
            self._sample = sample
            self.samples += 1
            self.command, self.flexion = self.retargeter.retarget(sample.fingers)
        return self.command

    def _hold(self, sample: GloveSample | None) -> None:
        self.stale_ticks += 1
        if self.stale:
            return
        self.stale = True
        self.stale_gaps += 1
        age = "no sample" if sample is None else f"the last is {self.age(sample) * 1e3:.0f} ms old"
        LOG.warning("glove stream stale (%s, limit %.0f ms): the hand holds its last command",
                    age, self.stale_after_s * 1e3)

    def closure(self) -> float:
        """Mean calibrated finger flexion of the current command (0 open, 1 fist)."""
        return self.flexion

    def telemetry(self) -> dict:
        return {"hand_samples": self.samples, "hand_stale_ticks": self.stale_ticks,
                "hand_stale_gaps": self.stale_gaps, "hand_stale_now": self.stale}
