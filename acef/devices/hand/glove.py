"""Data gloves as streams of finger joint angles, and the closure metric that drives a gripper.

A glove is modelled as timestamped finger joint angles (rad, flexion positive), one array per
finger in ``FINGERS`` order; any vendor bridge that produces ``GloveSample``s fits
``GloveSource``. ``UdpJsonGlove`` reads a Rokoko-style JSON stream on loopback::

    {"t": 12.345, "fingers": {"thumb": [..], "index": [..], "middle": [..],
                              "ring": [..], "pinky": [..]}}

``t`` is the sender's clock in seconds. Packets that are not such JSON, have missing or extra
fingers, joint counts that change, non-finite or implausible angles, or a timestamp that goes
backwards are rejected and counted; a jump back of more than ``restart_after_s`` is taken as a
sender restart and accepted. A changed joint count is also logged once, naming the finger:
it means another glove (or a reconfigured bridge) is sending, which no calibration fits.

``GloveInput`` turns samples into a ``HandCommand``: the gripper value is the mean calibrated
flexion of the chosen fingers, and the full angle vector rides along for dexterous retargeting.
"""

from __future__ import annotations

import json
import logging
import math
import socket
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, Protocol, Self

import numpy as np

from acef.devices.hand.command import HandCommand
from acef.devices.stream import BackgroundReader
from acef.errors import DeviceError, InputError
from acef.robots.spec import FINGERS

LOG = logging.getLogger(__name__)
LOOPBACK = "127.0.0.1"
ROKOKO_PORT = 14043
MAX_PACKET = 65507


class GloveReject(StrEnum):
    """Why a packet was dropped."""

    MALFORMED = "malformed"
    SCHEMA = "schema"
    JOINT_COUNT = "joint_count"
    NONFINITE = "nonfinite"
    RANGE = "range"
    OUT_OF_ORDER = "out_of_order"


class GloveStaleError(DeviceError):
    """No valid glove packet within the allowed age."""


@dataclass(frozen=True, slots=True)
class GloveSample:
    """One validated reading: sender time, local ``time.monotonic()`` receive time, angles."""

    t_device: float
    t: float
    fingers: Mapping[str, np.ndarray]

    def vector(self) -> np.ndarray:
        """All joint angles concatenated in ``FINGERS`` order."""
        return np.concatenate([self.fingers[f] for f in FINGERS])


class GloveSource(Protocol):
    """What ``GloveInput`` needs from a glove driver."""

    def latest(self) -> GloveSample | None:
        """Newest valid sample, or None."""
        ...

    def is_stale(self, max_age_s: float | None = None) -> bool:
        """Whether the newest sample is older than ``max_age_s``."""
        ...


def encode_packet(t: float, fingers: Mapping[str, Sequence[float]]) -> bytes:
    """JSON packet in the format ``UdpJsonGlove`` reads (for senders, bridges, tests)."""
    body = {"t": t, "fingers": {k: [float(a) for a in v] for k, v in fingers.items()}}
    return json.dumps(body).encode()


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def parse_packet(
    payload: bytes,
    joints: Mapping[str, int] | None = None,
    max_abs_rad: float = math.pi,
) -> tuple[float, dict[str, np.ndarray]] | GloveReject:
    """Validate one packet: (t, angles per finger), or the reason it is rejected.

    ``joints`` fixes the joint count per finger; None accepts any non-empty count.
    """
    try:
        msg = json.loads(payload)
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        return GloveReject.MALFORMED
    if not isinstance(msg, dict):
        return GloveReject.MALFORMED
    t, fingers = msg.get("t"), msg.get("fingers")
    if not _is_number(t) or not isinstance(fingers, dict) or set(fingers) != set(FINGERS):
        return GloveReject.SCHEMA
    out: dict[str, np.ndarray] = {}
    for name in FINGERS:
        vals = fingers[name]
        if not isinstance(vals, list) or not vals or not all(_is_number(v) for v in vals):
            return GloveReject.SCHEMA
        if joints is not None and len(vals) != joints[name]:
            return GloveReject.JOINT_COUNT
        out[name] = np.array(vals, dtype=float)
    if not math.isfinite(t) or not all(np.all(np.isfinite(a)) for a in out.values()):
        return GloveReject.NONFINITE
    if any(np.any(np.abs(a) > max_abs_rad) for a in out.values()):
        return GloveReject.RANGE
    return float(t), out


class UdpJsonGlove(BackgroundReader):
    """Background UDP listener on 127.0.0.1 only: a glove bridge must run on this machine.

    ``port=0`` picks a free port (see ``address``). The joint count per finger is taken from
    the first valid packet unless given, then enforced.
    """

    def __init__(
        self,
        port: int = ROKOKO_PORT,
        *,
        joints: Mapping[str, int] | None = None,
        stale_after_s: float = 0.1,
        max_abs_rad: float = math.pi,
        restart_after_s: float = 1.0,
    ) -> None:
        self.port = port
        self.joints = dict(joints) if joints is not None else None
        self.stale_after_s = stale_after_s
        self.max_abs_rad = max_abs_rad
        self.restart_after_s = restart_after_s
        self.packets_ok = 0
        self.rejected = dict.fromkeys(GloveReject, 0)
        self.problem = ""  # the first joint-count change, in words (empty: none seen)
        super().__init__()
        self._sock: socket.socket | None = None

    @property
    def address(self) -> tuple[str, int]:
        """(host, port) actually bound."""
        if self._sock is None:
            raise RuntimeError("glove listener not open")
        return self._sock.getsockname()

    def open(self) -> Self:
        """Bind and start listening; no-op when already open."""
        if self._sock is not None:
            return self
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind((LOOPBACK, self.port))
        except OSError as exc:
            sock.close()
            raise OSError(
                f"cannot listen for glove packets on {LOOPBACK}:{self.port}: {exc}"
            ) from exc
        sock.settimeout(0.02)
        self._sock = sock
        self._start(self._run, "glove-udp")
        return self

    def _release(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def fresh(self, max_age_s: float | None = None) -> GloveSample:
        """Newest sample if fresh, else raise GloveStaleError saying what arrived instead."""
        limit = self._limit(max_age_s)
        s = self._latest
        if s is None or time.monotonic() - s.t > limit:
            bad = {str(k): v for k, v in self.rejected.items() if v}
            raise GloveStaleError(
                f"glove on {LOOPBACK}:{self.port}: no valid packet within {limit * 1e3:.0f} ms; "
                f"ok={self.packets_ok} rejected={bad or '{}'}"
            )
        return s

    def handle(self, payload: bytes, t_recv: float) -> GloveSample | None:
        """Validate and, if good, publish one packet (the receive thread calls this)."""
        parsed = parse_packet(payload, self.joints, self.max_abs_rad)
        if isinstance(parsed, GloveReject):
            self.rejected[parsed] += 1
            if parsed is GloveReject.JOINT_COUNT and not self.problem:
                self.problem = self._joint_count_change(payload)
                LOG.warning(self.problem)
            return None
        t_dev, fingers = parsed
        last = self._latest
        if last is not None and t_dev <= last.t_device < t_dev + self.restart_after_s:
            self.rejected[GloveReject.OUT_OF_ORDER] += 1
            return None
        if self.joints is None:
            self.joints = {f: len(a) for f, a in fingers.items()}
        sample = GloveSample(t_dev, t_recv, fingers)
        self._latest = sample
        self.packets_ok += 1
        return sample

    def _joint_count_change(self, payload: bytes) -> str:
        assert self.joints is not None
        fingers = json.loads(payload)["fingers"]
        changed = next(f for f in FINGERS if len(fingers[f]) != self.joints[f])
        return (f"glove on {LOOPBACK}:{self.port}: finger '{changed}' now sends "
                f"{len(fingers[changed])} joint angles instead of {self.joints[changed]}; "
                "such packets are dropped: another glove or bridge setting is sending (restart "
                "acef with that glove, and calibrate it)")

    def _run(self) -> None:
        assert self._sock is not None
        while not self._stop.is_set():
            try:
                payload = self._sock.recv(MAX_PACKET)
            except TimeoutError:
                continue
            except OSError:
                return
            self.handle(payload, time.monotonic())


@dataclass(frozen=True)
class GloveCalibration:
    """Per-joint angles with the hand open (flat) and closed (fist), in rad."""

    open: Mapping[str, Sequence[float]]
    closed: Mapping[str, Sequence[float]]

    def __post_init__(self) -> None:
        for f in FINGERS:
            if f not in self.open or f not in self.closed:
                raise InputError(f"glove calibration lacks finger {f!r}")
            if len(self.open[f]) != len(self.closed[f]):
                raise InputError(f"finger {f!r}: open and closed have different joint counts")

    @classmethod
    def from_samples(
        cls, open_samples: Sequence[GloveSample], closed_samples: Sequence[GloveSample]
    ) -> GloveCalibration:
        """Average samples recorded with the hand held open, then closed."""
        if not open_samples or not closed_samples:
            raise InputError("need samples of both the open and the closed hand")

        def mean(samples: Sequence[GloveSample]) -> dict[str, list[float]]:
            return {f: np.mean([s.fingers[f] for s in samples], axis=0).tolist() for f in FINGERS}

        return cls(mean(open_samples), mean(closed_samples))


class GloveInput:
    """Glove → HandCommand: gripper = mean normalised flexion over ``fingers``.

    Each joint's flexion is ``(θ - open) / (closed - open)`` clipped to [0, 1]; joints that
    barely move between open and closed (less than ``min_span_rad``) are left out because they
    would only amplify noise.
    """

    def __init__(
        self,
        source: GloveSource,
        calibration: GloveCalibration,
        fingers: Sequence[str] = FINGERS,
        min_span_rad: float = 0.1,
    ) -> None:
        unknown = set(fingers) - set(FINGERS)
        if unknown or not fingers:
            raise InputError(f"fingers must be a non-empty subset of {FINGERS}, got {fingers}")
        self.source = source
        self.fingers = tuple(fingers)
        o = np.concatenate([np.asarray(calibration.open[f], float) for f in self.fingers])
        c = np.concatenate([np.asarray(calibration.closed[f], float) for f in self.fingers])
        use = np.abs(c - o) >= min_span_rad
        if not use.any():
            raise InputError("no joint moves enough between open and closed calibration poses")
        self._use = use
        self._open = o[use]
        self._span = (c - o)[use]

    def closure(self, sample: GloveSample) -> float:
        """Gripper value in [0, 1] for one sample."""
        theta = np.concatenate([sample.fingers[f] for f in self.fingers])[self._use]
        return float(np.mean(np.clip((theta - self._open) / self._span, 0.0, 1.0)))

    def read(self, max_age_s: float | None = None) -> HandCommand | None:
        """Command from the newest sample, or None when the glove is stale."""
        s = self.source.latest()
        if s is None or self.source.is_stale(max_age_s):
            return None
        return HandCommand(self.closure(s), s.t, s.vector())
