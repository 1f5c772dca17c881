"""A glove bridge emulator on loopback: the JSON-over-UDP stream `UdpJsonGlove` reads.

Like the IMU emulators it speaks the wire format byte for byte, so the reader runs unchanged
without a glove. It either streams on its own thread at `rate_hz` (wall clock, pose from a
source ``t -> {finger: angles}``) or sends one packet per `send` call, stamped with the
caller's clock: a simulation sends on its own time, so its runs stay reproducible.

Faults are drawn per packet with a seeded RNG: garbage bytes, a NaN angle, a finger with one
joint fewer (a changed joint count), a timestamp from the past. `pause()` makes the stream
stale.
"""

from __future__ import annotations

import math
import random
import socket
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Self

from acef.devices.hand.glove import LOOPBACK, encode_packet

PoseSource = Callable[[float], Mapping[str, Sequence[float]]]


@dataclass(frozen=True)
class GloveFaults:
    """Per-packet fault probabilities (their sum must stay ≤ 1)."""

    garbage: float = 0.0
    nan: float = 0.0
    joint_count: float = 0.0
    out_of_order: float = 0.0
    seed: int = 0

    def rates(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "seed"}


class GloveEmulator:
    """Sends glove packets to 127.0.0.1:`port` (a `UdpJsonGlove`'s `address[1]`)."""

    def __init__(self, port: int, source: PoseSource | None = None, rate_hz: float = 100.0,
                 faults: GloveFaults | None = None):
        rates = (faults or GloveFaults()).rates()
        if sum(rates.values()) > 1.0:
            raise ValueError("glove fault probabilities sum above 1")
        self.port = port
        self.source = source
        self.rate_hz = rate_hz
        self._rates = [(k, p) for k, p in rates.items() if p]
        self._rng = random.Random((faults or GloveFaults()).seed)
        self.injected = dict.fromkeys(rates, 0)
        self.sent = 0
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._stop = threading.Event()
        self._paused = threading.Event()
        self._thread: threading.Thread | None = None

    def send(self, t: float, fingers: Mapping[str, Sequence[float]]) -> None:
        """One packet stamped `t` (s, the sender's clock), with a fault if one is drawn."""
        payload = encode_packet(t, fingers)
        fault = self._pick()
        if fault == "garbage":
            payload = self._rng.randbytes(self._rng.randint(1, 40))
        elif fault == "nan":
            bad = {k: list(v) for k, v in fingers.items()}
            bad["index"][0] = math.nan
            payload = encode_packet(t, bad)
        elif fault == "joint_count":
            bad = {k: list(v) for k, v in fingers.items()}
            bad["middle"] = bad["middle"][:-1] or [0.0, 0.0]
            payload = encode_packet(t, bad)
        elif fault == "out_of_order":
            payload = encode_packet(t - 0.5, fingers)
        self._sock.sendto(payload, (LOOPBACK, self.port))
        self.sent += 1

    def _pick(self) -> str | None:
        r, acc = self._rng.random(), 0.0
        for name, p in self._rates:
            acc += p
            if r < acc:
                self.injected[name] += 1
                return name
        return None

    def pause(self) -> None:
        """Stop sending (the stream goes stale) until `resume`."""
        self._paused.set()

    def resume(self) -> None:
        self._paused.clear()

    def open(self) -> Self:
        """Stream from `source` at `rate_hz` on a thread (t = seconds since open)."""
        if self.source is None:
            raise ValueError("a streaming glove emulator needs a pose source")
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="glove-emulator", daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        assert self.source is not None
        start = time.monotonic()
        period = 1.0 / self.rate_hz
        next_send = start
        while not self._stop.is_set():
            now = time.monotonic()
            if not self._paused.is_set():
                self.send(now - start, self.source(now - start))
            next_send += period
            self._stop.wait(max(0.0, next_send - time.monotonic()))

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self._sock.close()

    def __enter__(self) -> Self:
        return self.open() if self.source is not None else self

    def __exit__(self, *exc: object) -> None:
        self.close()
