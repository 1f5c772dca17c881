"""Protocol-level IMU emulators on pseudo-terminals, so readers run unchanged without hardware.

Each emulator opens a pty pair, streams (or answers) byte-exact frames on the master side and
exposes the slave path as ``port``; a reader opens that path with pyserial like a USB adapter.
The orientation comes from a pluggable source ``t -> (w, x, y, z)`` (t in seconds since start);
gyro and accelerometer values are derived from it (finite-difference body rate, gravity in the
sensor frame), so the data are mutually consistent.

Faults are drawn per frame with a seeded RNG, at most one per frame and followed by at least two
clean frames (one to resync on, one whose header confirms it), so each injected fault shows up
separately in a reader's reject counts (compare with ``injected``).

A slow start (``start_delay_s``) holds the first orientation back until that long after the
host first opened the port, as a board that the adapter's DTR line resets on open would, or a
fusion that has not converged yet: what a teleop session must wait for before it arms motors.
"""

from __future__ import annotations

import fcntl
import math
import os
import random
import select
import struct
import termios
import threading
import time
import tty
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from typing import ClassVar, Self

from acef.devices.imu import bno055, bno08x_rvc, quat, wt901
from acef.devices.imu.framing import saturate_int16

OrientationSource = Callable[[float], Sequence[float]]
GRAVITY = 9.80665
_NAN_Q: quat.Quat = (math.nan, math.nan, math.nan, math.nan)
_TILT = quat.from_axis_angle((1.0, 0.0, 0.0), 0.3)


def slow_rotation(t: float) -> quat.Quat:
    """Default source: a fixed 0.3 rad tilt, then 0.4 rad/s about a slanted axis."""
    return quat.mul(_TILT, quat.from_axis_angle((0.2, 0.3, 1.0), 0.4 * t))


def constant(q: Sequence[float]) -> OrientationSource:
    """Source that always returns ``q``."""
    fixed = quat.normalize((q[0], q[1], q[2], q[3]))
    return lambda _t: fixed


@dataclass(frozen=True)
class Faults:
    """Per-frame fault probabilities (their sum must stay ≤ 1).

    garbage: 1-16 random bytes before the frame; bad_checksum: last byte altered; truncate: frame
    cut after its header; nan: orientation replaced by NaN, which the firmware-like encoder
    saturates (valid checksum, impossible values); error_reply: BNO055 ``EE 07`` bus over-run
    instead of data. Stale streams are made with ``pause()``.
    """

    garbage: float = 0.0
    bad_checksum: float = 0.0
    truncate: float = 0.0
    nan: float = 0.0
    error_reply: float = 0.0
    seed: int = 0

    def rates(self) -> dict[str, float]:
        """Non-seed fields by name."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "seed"}


class _FaultPicker:
    def __init__(self, faults: Faults, supported: frozenset[str]) -> None:
        rates = faults.rates()
        bad = sorted(k for k, p in rates.items() if p and k not in supported)
        if bad:
            raise ValueError(f"faults {bad} do not apply here; supported: {sorted(supported)}")
        if sum(rates.values()) > 1.0:
            raise ValueError("fault probabilities sum above 1")
        self._rates = [(k, p) for k, p in rates.items() if p]
        self._rng = random.Random(faults.seed)
        self._clean_left = 0
        self.injected = dict.fromkeys(supported, 0)

    def disable(self) -> None:
        self._rates = []

    def pick(self, nan_ok: bool) -> str | None:
        if self._clean_left or not self._rates:
            self._clean_left = max(0, self._clean_left - 1)
            return None
        r, acc = self._rng.random(), 0.0
        for name, p in self._rates:
            if name == "nan" and not nan_ok:
                continue
            acc += p
            if r < acc:
                self._clean_left = 2
                self.injected[name] += 1
                return name
        return None

    def garbage(self, avoid: bytes = b"") -> bytes:
        junk = self._rng.randbytes(self._rng.randint(1, 16))
        return bytes(b for b in junk if b not in avoid) or b"\x00"

    def truncate(self, frame: bytes, keep_min: int) -> bytes:
        return frame[: self._rng.randint(keep_min, len(frame) - 1)]

    def corrupt_last(self, frame: bytes) -> bytes:
        return frame[:-1] + bytes([frame[-1] ^ self._rng.randint(1, 255)])


def gravity_in_body(q: quat.Quat) -> tuple[float, float, float]:
    """Specific force at rest (+1 g up) in the sensor frame, in g."""
    _, x, y, z = quat.mul(quat.mul(quat.conj(q), (0.0, 0.0, 0.0, 1.0)), q)
    return (x, y, z)


def body_rate(source: OrientationSource, t: float, h: float = 1e-3) -> tuple[float, float, float]:
    """Angular velocity (rad/s) in the sensor frame by finite difference of the source."""
    q0 = tuple(source(t))
    q1 = tuple(source(t + h))
    dw, dx, dy, dz = quat.mul(quat.conj(q0), q1)  # type: ignore[arg-type]
    s = 2.0 / h if dw >= 0.0 else -2.0 / h
    return (dx * s, dy * s, dz * s)


class PtyEmulator:
    """Base: a pty pair, a worker thread, fault bookkeeping, pause/resume, a slow start.

    ``start_delay_s``: no orientation until this long after ``opened_at``, when the host was
    first seen opening the port (0: from the start, whether or not a host is there).
    """

    supported_faults: ClassVar[frozenset[str]] = frozenset()

    def __init__(
        self,
        source: OrientationSource = slow_rotation,
        rate_hz: float = 100.0,
        faults: Faults | None = None,
        start_delay_s: float = 0.0,
    ) -> None:
        if rate_hz <= 0:
            raise ValueError("rate_hz must be positive")
        if start_delay_s < 0:
            raise ValueError("start_delay_s must be ≥ 0")
        self.source = source
        self.rate_hz = rate_hz
        self.start_delay_s = start_delay_s
        self.opened_at: float | None = None  # time.monotonic() when the host opened the port
        self._faults = _FaultPicker(faults or Faults(), self.supported_faults)
        self._master = self._slave = -1
        self._port = ""
        self._stop = threading.Event()
        self._paused = threading.Event()
        self._thread: threading.Thread | None = None
        self._t0 = 0.0
        self.frames_sent = 0
        self.bytes_dropped = 0
        self.last_orientation: quat.Quat | None = None

    @property
    def port(self) -> str:
        """Path of the pty slave to open as a serial port."""
        if not self._port:
            raise RuntimeError("emulator not started")
        return self._port

    @property
    def injected(self) -> dict[str, int]:
        """Faults injected so far, by kind."""
        return dict(self._faults.injected)

    def start(self, paused: bool = False) -> Self:
        """Create the pty and start serving; ``paused`` starts silent (see ``resume``), so
        nothing is sent, and no fault injected, before a reader has opened and flushed the port.
        A no-op when already started, so ``with Emulator().start(paused=True) as emu:`` works.
        """
        if self._thread is not None:
            return self
        if paused:
            self._paused.set()
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self._port = os.ttyname(self._slave)
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._run, name=type(self).__name__, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the thread and close the pty (a reader then sees the port vanish)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        for fd in (self._master, self._slave):
            if fd >= 0:
                os.close(fd)
        self._master = self._slave = -1

    def clear_faults(self) -> None:
        """Stop injecting faults (``injected`` keeps its counts), e.g. to let a reader settle."""
        self._faults.disable()

    def pause(self) -> None:
        """Go silent, as a sensor that stopped streaming or answering."""
        self._paused.set()

    def resume(self) -> None:
        """Resume streaming."""
        self._paused.clear()

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def now(self) -> float:
        """Source time: seconds since start."""
        return time.monotonic() - self._t0

    def _host_opened(self) -> None:
        if self.opened_at is None:
            self.opened_at = time.monotonic()

    def _starting(self) -> bool:
        """True during the slow start: before the host opened the port, or too soon after."""
        if not self.start_delay_s:
            return False
        return self.opened_at is None or time.monotonic() - self.opened_at < self.start_delay_s

    def _orientation(self, t: float, fault: str | None) -> quat.Quat:
        if fault == "nan":
            return _NAN_Q
        q = tuple(float(c) for c in self.source(t))
        self.last_orientation = q  # type: ignore[assignment]
        return q  # type: ignore[return-value]

    def _write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            try:
                n = os.write(self._master, view)
            except BlockingIOError:
                self.bytes_dropped += len(view)  # nobody reads: drop, like a full UART FIFO
                return
            view = view[n:]

    garbage_avoids: ClassVar[bytes] = b""

    def _apply(self, frame: bytes, fault: str | None, keep_min: int) -> bytes:
        if fault == "garbage":
            return self._faults.garbage(self.garbage_avoids) + frame
        if fault == "bad_checksum":
            return self._faults.corrupt_last(frame)
        if fault == "truncate":
            return self._faults.truncate(frame, keep_min)
        return frame

    def _run(self) -> None:
        raise NotImplementedError


class _Streamer(PtyEmulator):
    """Emulators that transmit on their own at ``rate_hz``.

    With a slow start the master is in pty packet mode, where the input flush that every serial
    open does (pyserial's, then the reader's) reads as a TIOCPKT_FLUSHREAD status byte: that is
    the host opening the port.
    """

    keep_min: ClassVar[int]

    def start(self, paused: bool = False) -> Self:
        if self._thread is None and self.start_delay_s:
            super().start(paused=True)  # silent until packet mode is on
            fcntl.ioctl(self._master, termios.TIOCPKT, struct.pack("i", 1))
            if not paused:
                self.resume()
            return self
        return super().start(paused)

    def _watch_host(self) -> None:
        """Drain what the host sent (packet mode: a status byte first) and note its open."""
        while True:
            try:
                packet = os.read(self._master, 4096)
            except (BlockingIOError, OSError):
                return
            if not packet:
                return
            if packet[0] & termios.TIOCPKT_FLUSHREAD:
                self._host_opened()

    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        next_t = time.monotonic()
        while not self._stop.is_set():
            if self.start_delay_s:
                self._watch_host()
            if not self._paused.is_set() and not self._starting():
                self._write(self._tick(self.now()))
            next_t += period
            delay = next_t - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            else:
                next_t = time.monotonic()

    def _tick(self, t: float) -> bytes:
        raise NotImplementedError


class Wt901Emulator(_Streamer):
    """WT901 streaming accel, gyro, angle and quaternion frames each tick (configurable)."""

    supported_faults = frozenset({"garbage", "bad_checksum", "truncate", "nan"})
    keep_min = 3

    def __init__(
        self,
        source: OrientationSource = slow_rotation,
        rate_hz: float = 100.0,
        faults: Faults | None = None,
        kinds: Sequence[int] = (wt901.ACCEL, wt901.GYRO, wt901.ANGLE, wt901.QUAT),
        start_delay_s: float = 0.0,
    ) -> None:
        super().__init__(source, rate_hz, faults, start_delay_s)
        self.kinds = tuple(kinds)

    def _tick(self, t: float) -> bytes:
        out = bytearray()
        picks = [self._faults.pick(nan_ok=k == wt901.QUAT) for k in self.kinds]
        q = self._orientation(t, "nan" if "nan" in picks else None)
        for kind, fault in zip(self.kinds, picks, strict=True):
            if kind == wt901.QUAT:
                frame = wt901.encode_quaternion(q)
            elif kind == wt901.ANGLE:
                yaw, pitch, roll = quat.to_euler_zyx(q)
                frame = wt901.encode_vector(kind, [math.degrees(a) for a in (roll, pitch, yaw)])
            elif kind == wt901.ACCEL:
                frame = wt901.encode_vector(kind, gravity_in_body(q), fourth=2500)
            else:
                frame = wt901.encode_vector(
                    kind, [math.degrees(w) for w in body_rate(self.source, t)]
                )
            out += self._apply(frame, fault, self.keep_min)
            self.frames_sent += 1
        return bytes(out)


class Bno08xRvcEmulator(_Streamer):
    """BNO08x in UART-RVC mode: one 19-byte frame per tick with a running index."""

    supported_faults = frozenset({"garbage", "bad_checksum", "truncate", "nan"})
    keep_min = 4

    def __init__(
        self,
        source: OrientationSource = slow_rotation,
        rate_hz: float = 100.0,
        faults: Faults | None = None,
        start_delay_s: float = 0.0,
    ) -> None:
        super().__init__(source, rate_hz, faults, start_delay_s)
        self._index = 0

    def _tick(self, t: float) -> bytes:
        fault = self._faults.pick(nan_ok=True)
        q = self._orientation(t, fault)
        if fault == "nan":
            ypr = (math.nan, math.nan, math.nan)
            acc = (0.0, 0.0, 1000.0)
        else:
            ypr = tuple(math.degrees(a) for a in quat.to_euler_zyx(q))
            acc = tuple(1000.0 * a for a in gravity_in_body(q))
        frame = bno08x_rvc.encode_frame(self._index, ypr, acc)
        self._index = (self._index + 1) & 0xFF
        self.frames_sent += 1
        return self._apply(frame, fault, self.keep_min)


_WRITABLE = frozenset(
    {bno055.Reg.PAGE_ID, bno055.Reg.UNIT_SEL, bno055.Reg.OPR_MODE, bno055.Reg.PWR_MODE,
     bno055.Reg.SYS_TRIGGER, *range(0x40, 0x43), *range(0x55, 0x6B)}
)  # fmt: skip


class Bno055Emulator(PtyEmulator):
    """BNO055 answering UART register reads and writes; fusion data only in a fusion mode.

    Data are encoded in the default units (UNIT_SEL = 0); ``rate_hz`` is the fusion rate at
    which the data registers change. ``calib`` is what CALIB_STAT reads. The host opens the port
    (for ``start_delay_s``) with its first request; until the delay is over the data registers
    read zero, as before the fusion's first output. Injected garbage
    avoids the reply start bytes: in a protocol without checksum, noise holding ``EE 07`` *is* a
    valid reply, and the faults would no longer be attributable one by one.
    """

    supported_faults = frozenset({"garbage", "truncate", "nan", "error_reply"})
    garbage_avoids = bytes([bno055.READ_OK, bno055.STATUS])

    def __init__(
        self,
        source: OrientationSource = slow_rotation,
        rate_hz: float = 100.0,
        faults: Faults | None = None,
        calib: int = 0xFF,
        start_delay_s: float = 0.0,
    ) -> None:
        super().__init__(source, rate_hz, faults, start_delay_s)
        self.regs = bytearray(0x80)
        self.regs[bno055.Reg.CHIP_ID : bno055.Reg.GYR_ID + 1] = bytes([0xA0, 0xFB, 0x32, 0x0F])
        self.regs[bno055.Reg.CALIB_STAT] = calib
        self._rx = bytearray()

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self._master], [], [], 0.01)
            if not ready:
                continue
            try:
                data = os.read(self._master, 4096)
            except (BlockingIOError, OSError):
                continue
            self._host_opened()
            if self._paused.is_set():
                continue  # silent: requests are swallowed unanswered
            self._rx += data
            self._serve()

    def _serve(self) -> None:
        rx = self._rx
        while rx:
            if rx[0] != bno055.START:
                del rx[0]
                self._write(bno055.encode_status(bno055.Status.WRONG_START_BYTE))
                continue
            if len(rx) < 4:
                return
            cmd, reg, length = rx[1], rx[2], rx[3]
            if cmd == bno055.CMD_WRITE:
                if len(rx) < 4 + length:
                    return
                self._write(self._handle_write(reg, bytes(rx[4 : 4 + length])))
                del rx[: 4 + length]
            elif cmd == bno055.CMD_READ:
                self._write(self._handle_read(reg, length))
                del rx[:4]
            else:
                del rx[0]
                self._write(bno055.encode_status(bno055.Status.WRONG_START_BYTE))

    def _handle_write(self, reg: int, data: bytes) -> bytes:
        if length_error := self._check_range(reg, len(data)):
            return length_error
        if any(r not in _WRITABLE for r in range(reg, reg + len(data))):
            return bno055.encode_status(bno055.Status.REGMAP_WRITE_DISABLED)
        self.regs[reg : reg + len(data)] = data
        return bno055.encode_status(bno055.Status.WRITE_SUCCESS)

    def _check_range(self, reg: int, length: int) -> bytes | None:
        if length == 0:
            return bno055.encode_status(bno055.Status.MIN_LENGTH_ERROR)
        if length > bno055.MAX_LEN:
            return bno055.encode_status(bno055.Status.MAX_LENGTH_ERROR)
        if reg + length > len(self.regs):
            return bno055.encode_status(bno055.Status.REGMAP_INVALID_ADDRESS)
        return None

    def _handle_read(self, reg: int, length: int) -> bytes:
        if error := self._check_range(reg, length):
            return error
        covers_quat = reg < bno055.Reg.QUA_DATA + 8 and reg + length > bno055.Reg.QUA_DATA
        fault = self._faults.pick(nan_ok=covers_quat)
        if fault == "error_reply":
            return bno055.encode_status(bno055.Status.BUS_OVER_RUN_ERROR)
        if self.regs[bno055.Reg.OPR_MODE] & 0x0F >= bno055.Mode.IMU and not self._starting():
            self._update_data(fault)
        reply = bno055.encode_read_reply(bytes(self.regs[reg : reg + length]))
        return self._apply(reply, fault, 2)

    def _update_data(self, fault: str | None) -> None:
        t = math.floor(self.now() * self.rate_hz) / self.rate_hz  # data change at fusion rate
        q = self._orientation(t, fault)
        g = gravity_in_body(q) if fault != "nan" else (0.0, 0.0, 1.0)
        w = body_rate(self.source, t)
        yaw, pitch, roll = quat.to_euler_zyx(q) if fault != "nan" else (0.0, 0.0, 0.0)
        heading = math.degrees(yaw) % 360.0
        words = {
            bno055.Reg.ACC_DATA: [a * GRAVITY * bno055.ACCEL_LSB_PER_MPS2 for a in g],
            bno055.Reg.GYR_DATA: [math.degrees(c) * bno055.GYRO_LSB_PER_DPS for c in w],
            bno055.Reg.EUL_DATA: [
                v * bno055.EULER_LSB_PER_DEG
                for v in (heading, math.degrees(roll), math.degrees(pitch))
            ],
            bno055.Reg.QUA_DATA: [c * bno055.QUAT_LSB for c in q],
            bno055.Reg.GRV_DATA: [a * GRAVITY * bno055.ACCEL_LSB_PER_MPS2 for a in g],
        }
        for reg, vals in words.items():
            packed = struct.pack(f"<{len(vals)}h", *(saturate_int16(v) for v in vals))
            self.regs[reg : reg + len(packed)] = packed
        self.regs[bno055.Reg.TEMP] = 25
