"""The glove profile in simulation: the simulated person's fingers, streamed over loopback UDP.

The operator's grip (a scripted or decided hand closure) moves `SimulatedFingers`; every
1/`rate_hz` s of simulated time one packet goes out through the `GloveEmulator` to a real
`UdpJsonGlove` reader, exactly the path a glove bridge takes. The sender waits until the
reader has taken the packet (lockstep), and packets carry simulated time, so a seeded run is
reproducible and staleness is judged in simulated time. Before the run the person is
calibrated through the same stream: open hand, fist, thumb opposition.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from acef.devices.hand.glove import UdpJsonGlove
from acef.devices.hand.glove_hand import GloveHand
from acef.emulators.glove import GloveEmulator, GloveFaults
from acef.errors import DeviceError
from acef.operator.fingers import SimulatedFingers, draw_poses
from acef.retarget.hand import HandCalibration, make_retargeter
from acef.robots.model import compile_hand
from acef.robots.spec import RobotSpec

GLOVE_RATE_HZ = 100.0
CALIBRATION_SAMPLES = 20  # packets per calibration pose (0.2 s at 100 Hz)
LOCKSTEP_TIMEOUT_S = 1.0


class SimGloveStream:
    """Advanced by the loop as a simulated part; `grip` is the operator's intended closure."""

    def __init__(self, grip: Callable[[], float], fingers: SimulatedFingers,
                 faults: GloveFaults | None = None, rate_hz: float = GLOVE_RATE_HZ):
        self.grip = grip
        self.fingers = fingers
        self.reader = UdpJsonGlove(port=0).open()
        self.emulator = GloveEmulator(self.reader.address[1], faults=faults)
        self.period = 1.0 / rate_hz
        self.time = 0.0
        self._next = 0.0
        self.paused = False

    def _send(self, t: float, angles: dict[str, list[float]]) -> None:
        """One packet, then wait until the reader has taken it (accepted or rejected)."""
        seen = self.reader.packets_ok + sum(self.reader.rejected.values())
        self.emulator.send(t, angles)
        deadline = time.monotonic() + LOCKSTEP_TIMEOUT_S
        while self.reader.packets_ok + sum(self.reader.rejected.values()) == seen:
            if time.monotonic() > deadline:
                raise DeviceError(f"the glove reader on port {self.reader.port} took no packet "
                                  f"in {LOCKSTEP_TIMEOUT_S} s")
            time.sleep(0)

    def advance(self, dt: float) -> None:
        self.time += dt
        self.fingers.advance(dt, self.grip())
        if self.time + 1e-9 >= self._next and not self.paused:
            self._next += self.period
            self._send(self.time, self.fingers.angles())

    def calibrate(self) -> HandCalibration:
        """The person holds open hand, fist and thumb opposition in turn; the calibration is
        made from what the reader received (stamped before the run's time 0)."""
        poses = {"open": (0.0, False), "fist": (1.0, False), "opposition": (0.0, True)}
        samples: dict[str, list] = {}
        t = -len(poses) * CALIBRATION_SAMPLES * self.period
        for name, (closure, opposition) in poses.items():
            samples[name] = []
            for _ in range(CALIBRATION_SAMPLES):
                self._send(t, self.fingers.pose_angles(closure, opposition))
                t += self.period
                sample = self.reader.latest()
                if sample is not None:
                    samples[name].append(sample.fingers)
        return HandCalibration.from_samples(samples["open"], samples["fist"],
                                            samples["opposition"])

    def close(self) -> None:
        self.emulator.close()
        self.reader.close()


def sim_glove_hand(spec: RobotSpec, grip: Callable[[], float], clock: Callable[[], float],
                   rng: np.random.Generator, faults: GloveFaults | None = None
                   ) -> tuple[GloveHand, SimGloveStream]:
    """The glove path for `spec`'s hand: a person drawn from `rng`, calibrated through the
    stream; the `GloveHand` judges staleness on `clock` (the simulation's time)."""
    stream = SimGloveStream(grip, SimulatedFingers(draw_poses(rng), rng), faults)
    try:
        calibration = stream.calibrate()
        retargeter = make_retargeter(spec.hand, compile_hand(spec), calibration)
    except BaseException:
        stream.close()
        raise
    return GloveHand(stream.reader, retargeter, clock=clock), stream
