"""IMU readers: a background thread per serial port, the newest good sample, stale detection.

Every reader has the same small surface (``open``/``close``/context manager, ``latest()``,
``is_stale()``, ``fresh()``, ``wait_for_sample()``, ``stats``) so the teleop loop does not care
which sensor sits on the wrist. Samples carry only validated data; whatever a decoder rejects is
counted by reason in ``stats``, and a silent or misconfigured sensor surfaces as ``ImuStaleError``
with a report saying what did arrive.

Quaternions map sensor-frame vectors into the IMU's own world frame (gravity up, heading as the
sensor defines it); ``acef.devices.imu.alignment`` turns them into hand orientations.
"""

from __future__ import annotations

import glob
import math
import os
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Self

import numpy as np
import serial

from acef.devices.imu import bno055, bno08x_rvc, quat, wt901
from acef.devices.imu.framing import DecodeStats, Reject
from acef.devices.stream import BackgroundReader
from acef.errors import DeviceError, InputError

GRAVITY = 9.80665


class ImuError(DeviceError):
    """An IMU could not be opened, configured or read."""


class PortNotFoundError(ImuError, FileNotFoundError):
    """The serial port path does not exist."""


class ImuStaleError(ImuError):
    """No valid sample within the allowed age; the message says what arrived instead."""


def serial_ports() -> list[str]:
    """USB serial adapters present (/dev/ttyUSB*, /dev/ttyACM*)."""
    return sorted(glob.glob("/dev/ttyUSB*") + glob.glob("/dev/ttyACM*"))


def check_port(port: str) -> None:
    """Raise PortNotFoundError naming ``port`` and listing the ports that do exist."""
    if not os.path.exists(port):
        present = ", ".join(serial_ports()) or "none"
        raise PortNotFoundError(
            f"IMU serial port {port!r} does not exist; /dev/ttyUSB* and /dev/ttyACM* present: "
            f"{present}"
        )


@dataclass(frozen=True, slots=True)
class ImuSample:
    """One validated reading.

    t: ``time.monotonic()`` at decode; quat: (4,) unit w, x, y, z, sensor → IMU world;
    gyro: (3,) rad/s and accel: (3,) m/s² (specific force, gravity included), both in the sensor
    frame, None when the sensor did not send them with this orientation; seq: 1, 2, … per reader.
    """

    t: float
    quat: np.ndarray
    gyro: np.ndarray | None
    accel: np.ndarray | None
    seq: int


class ImuReader(BackgroundReader, ABC):
    """Base of all readers: port handling, the worker thread, freshness.

    ``stale_after_s`` is the default age limit of ``is_stale``/``fresh``. ``on_sample`` is
    called from the reader thread with every valid sample (recording, event-driven consumers);
    keep it short, it delays the next read.
    """

    kind: ClassVar[str]
    default_baudrate: ClassVar[int] = 115200
    read_timeout_s: ClassVar[float] = 0.02  # bounds how long close() waits for the thread

    def __init__(
        self,
        port: str,
        *,
        baudrate: int | None = None,
        stale_after_s: float = 0.1,
        on_sample: Callable[[ImuSample], None] | None = None,
    ) -> None:
        if stale_after_s <= 0:
            raise ValueError("stale_after_s must be positive")
        self.port = port
        self.baudrate = baudrate or self.default_baudrate
        self.stale_after_s = stale_after_s
        self.on_sample = on_sample
        self._stats = DecodeStats()
        super().__init__()
        self._serial: serial.Serial | None = None
        self._seq = 0
        self._opened_at = 0.0
        self._error: BaseException | None = None
        self.bytes_received = 0

    # -- lifecycle -------------------------------------------------------------------------
    def open(self) -> Self:
        """Open the port, drop stale buffered bytes, configure the sensor, start reading.

        A no-op when already open, so ``with open_imu(...) as imu:`` works.
        """
        if self._serial is not None:
            return self
        check_port(self.port)
        try:
            ser = serial.Serial(self.port, self.baudrate, timeout=self.read_timeout_s)
        except (serial.SerialException, OSError) as exc:
            raise ImuError(f"cannot open IMU port {self.port!r}: {exc}") from exc
        ser.reset_input_buffer()
        self._serial = ser
        try:
            self._setup(ser)
        except BaseException:
            ser.close()
            self._serial = None
            raise
        self._error = None
        self._opened_at = time.monotonic()
        self._start(self._run, f"imu-{self.kind}")
        return self

    def _release(self) -> None:
        if self._serial is not None:
            self._serial.close()
            self._serial = None

    # -- consumer side ---------------------------------------------------------------------
    def fresh(self, max_age_s: float | None = None) -> ImuSample:
        """Newest sample if it is fresh; otherwise raise ImuStaleError with a report."""
        s = self._latest
        limit = self._limit(max_age_s)
        if s is None or time.monotonic() - s.t > limit:
            raise ImuStaleError(self.stale_report(limit))
        return s

    def wait_for_sample(self, timeout_s: float = 1.0) -> ImuSample:
        """Block until a first valid sample arrives (start-up), or raise ImuStaleError."""
        deadline = time.monotonic() + timeout_s
        while self._latest is None:
            if time.monotonic() > deadline or self._error is not None:
                raise ImuStaleError(self.stale_report(timeout_s))
            time.sleep(0.002)
        return self._latest

    @property
    def stats(self) -> DecodeStats:
        """Snapshot of the decode counters."""
        return self._stats.snapshot()

    def stale_report(self, limit_s: float) -> str:
        """What a user needs to fix a silent IMU: age, counters, bytes, the thread's error."""
        s = self._latest
        if s is None:
            since = time.monotonic() - self._opened_at if self._opened_at else 0.0
            age = f"no valid sample in {since * 1e3:.0f} ms since open"
        else:
            age = f"last valid sample {(time.monotonic() - s.t) * 1e3:.0f} ms ago"
        parts = [
            f"{self.kind} IMU on {self.port}: {age} (limit {limit_s * 1e3:.0f} ms)",
            self._stats.summary(),
            f"bytes_received={self.bytes_received}",
        ]
        if self._error is not None:
            parts.append(f"reader stopped: {self._error!r}")
        elif self.bytes_received == 0:
            parts.append(f"nothing received: check wiring, power and baud rate ({self.baudrate})")
        elif self._stats.frames_ok == 0 and self._stats.bytes_skipped:
            parts.append(
                f"bytes arrive but never form a {self.kind} frame: wrong baud rate "
                f"({self.baudrate}) or another kind of sensor?"
            )
        if hint := self._diagnose():
            parts.append(hint)
        return "; ".join(parts)

    # -- producer side ---------------------------------------------------------------------
    def _publish(
        self, q: tuple[float, float, float, float], gyro: Any = None, accel: Any = None
    ) -> None:
        n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        self._seq += 1
        sample = ImuSample(
            time.monotonic(),
            np.array((q[0] / n, q[1] / n, q[2] / n, q[3] / n)),
            gyro,
            accel,
            self._seq,
        )
        self._latest = sample
        if self.on_sample is not None:
            self.on_sample(sample)

    def _run(self) -> None:
        assert self._serial is not None
        try:
            self._loop(self._serial)
        except (serial.SerialException, OSError) as exc:
            self._error = exc

    def _setup(self, ser: serial.Serial) -> None:
        """Configure the sensor before streaming starts (default: nothing)."""

    def _diagnose(self) -> str:
        """Sensor-specific hint for the stale report."""
        return ""

    @abstractmethod
    def _loop(self, ser: serial.Serial) -> None:
        """Read until ``self._stop`` is set, calling ``_publish`` per valid orientation."""


class _StreamReader(ImuReader):
    """Readers of sensors that transmit on their own."""

    def _loop(self, ser: serial.Serial) -> None:
        while not self._stop.is_set():
            data = ser.read(max(1, ser.in_waiting))
            if data:
                self.bytes_received += len(data)
                self._handle(data)

    @abstractmethod
    def _handle(self, data: bytes) -> None:
        """Decode a chunk."""


class Wt901Reader(_StreamReader):
    """WitMotion WT901: orientation from 0x59 quaternion frames (or 0x53 angles, unchecked).

    Gyro and accel frames received since the previous orientation ride along in the sample.
    """

    kind = "wt901"

    def __init__(self, port: str, *, orientation: str = "quaternion", **kw: Any) -> None:
        super().__init__(port, **kw)
        if orientation not in ("quaternion", "angles"):
            raise ValueError("orientation must be 'quaternion' or 'angles'")
        self.orientation = orientation
        self._orientation_kind = wt901.QUAT if orientation == "quaternion" else wt901.ANGLE
        self._decoder = wt901.Wt901Decoder(self._stats)
        self._gyro: np.ndarray | None = None
        self._accel: np.ndarray | None = None
        self.kinds_seen: set[int] = set()

    def _handle(self, data: bytes) -> None:
        for f in self._decoder.feed(data):
            self.kinds_seen.add(f.kind)
            if f.kind == self._orientation_kind:
                if f.kind == wt901.QUAT:
                    q = f.values
                else:
                    roll, pitch, yaw = (math.radians(a) for a in f.values)
                    q = quat.from_euler_zyx(yaw, pitch, roll)
                self._publish(q, self._gyro, self._accel)  # type: ignore[arg-type]
                self._gyro = self._accel = None
            elif f.kind == wt901.GYRO:
                self._gyro = np.radians(f.values)
            elif f.kind == wt901.ACCEL:
                self._accel = np.multiply(f.values, GRAVITY)

    def _diagnose(self) -> str:
        if self.kinds_seen and self._orientation_kind not in self.kinds_seen:
            seen = ", ".join(f"0x{k:02X}" for k in sorted(self.kinds_seen))
            return (
                f"frames of types {seen} arrive but none of 0x{self._orientation_kind:02X}: "
                "enable that output in WitMotion's configuration tool"
                + (" or pass orientation='angles'" if self.orientation == "quaternion" else "")
            )
        return ""


class Bno08xRvcReader(_StreamReader):
    """BNO08x in UART-RVC mode: yaw-pitch-roll and acceleration at 100 Hz, no gyro."""

    kind = "bno08x-rvc"

    def __init__(self, port: str, **kw: Any) -> None:
        super().__init__(port, **kw)
        self._decoder = bno08x_rvc.RvcDecoder(self._stats)

    def _handle(self, data: bytes) -> None:
        for f in self._decoder.feed(data):
            q = quat.from_euler_zyx(
                math.radians(f.yaw_deg), math.radians(f.pitch_deg), math.radians(f.roll_deg)
            )
            self._publish(q, None, np.multiply(f.accel_mg, GRAVITY / 1000.0))


class Bno055Reader(ImuReader):
    """Bosch BNO055 over UART: configures NDOF fusion, then polls one 32-byte data block.

    ``poll_hz`` sets the request rate (the fusion runs at 100 Hz); every ``calib_every_s`` the
    calibration status is refreshed into ``calibration``. ``mode_delay_s`` is the datasheet's
    mode-switch time (7 ms to CONFIG, 19 ms from it).
    """

    kind = "bno055"
    retries = 3

    def __init__(
        self,
        port: str,
        *,
        poll_hz: float = 100.0,
        reply_timeout_s: float = 0.05,
        mode: bno055.Mode = bno055.Mode.NDOF,
        mode_delay_s: float = 0.025,
        calib_every_s: float = 1.0,
        **kw: Any,
    ) -> None:
        super().__init__(port, **kw)
        self.poll_hz = poll_hz
        self.reply_timeout_s = reply_timeout_s
        self.mode = mode
        self.mode_delay_s = mode_delay_s
        self.calib_every_s = calib_every_s
        self.calibration: bno055.CalibStatus | None = None
        self._parser = bno055.ReplyParser(stats=self._stats)

    # -- register access: set-up (caller's thread), then polling (worker thread) -------------
    def _transact(self, ser: serial.Serial, request: bytes, expected_len: int | None) -> Any:
        """One request; the reply, or None (counted) after a timeout."""
        ser.reset_input_buffer()
        self._parser.reset(expected_len)
        ser.write(request)
        deadline = time.monotonic() + self.reply_timeout_s
        while time.monotonic() < deadline:
            data = ser.read(max(1, ser.in_waiting))
            if data:
                self.bytes_received += len(data)
                replies = self._parser.feed(data)
                if replies:
                    return replies[0]
        self._stats.reject(Reject.TRUNCATED if self._parser.pending else Reject.TIMEOUT)
        return None

    def _read_register(self, ser: serial.Serial, reg: int, length: int) -> bytes:
        """Read ``length`` bytes, retrying bus over-runs and lost replies."""
        last: object = None
        for _ in range(self.retries):
            reply = self._transact(ser, bno055.encode_read(reg, length), length)
            if isinstance(reply, bno055.ReadReply):
                return reply.data
            if isinstance(reply, bno055.StatusReply):
                self._stats.reject(Reject.DEVICE_ERROR)
                last = reply.name
        raise ImuError(f"BNO055 on {self.port}: reading 0x{reg:02X} failed ({last or 'no reply'})")

    def _write_register(self, ser: serial.Serial, reg: int, value: int) -> None:
        """Write one byte and require the ``EE 01`` acknowledgement."""
        last: object = None
        for _ in range(self.retries):
            reply = self._transact(ser, bno055.encode_write(reg, bytes([value])), None)
            if isinstance(reply, bno055.StatusReply):
                if reply.code == bno055.Status.WRITE_SUCCESS:
                    return
                self._stats.reject(Reject.DEVICE_ERROR)
                last = reply.name
        raise ImuError(f"BNO055 on {self.port}: writing 0x{reg:02X} failed ({last or 'no ack'})")

    def _setup(self, ser: serial.Serial) -> None:
        chip = self._read_register(ser, bno055.Reg.CHIP_ID, 1)[0]
        if chip != bno055.CHIP_ID_VALUE:
            raise ImuError(
                f"device on {self.port} reports chip id 0x{chip:02X}, a BNO055 reports 0xA0"
            )
        self._write_register(ser, bno055.Reg.OPR_MODE, bno055.Mode.CONFIG)
        time.sleep(self.mode_delay_s)
        self._write_register(ser, bno055.Reg.PAGE_ID, 0)
        self._write_register(ser, bno055.Reg.UNIT_SEL, 0x00)  # m/s², °/s, °, °C, Windows axes
        self._write_register(ser, bno055.Reg.OPR_MODE, self.mode)
        time.sleep(self.mode_delay_s)

    def _loop(self, ser: serial.Serial) -> None:
        period = 1.0 / self.poll_hz
        next_poll = next_calib = time.monotonic()
        request = bno055.encode_read(bno055.BLOCK_START, bno055.BLOCK_LEN)
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_calib:
                next_calib = now + self.calib_every_s
                reply = self._transact(ser, bno055.encode_read(bno055.Reg.CALIB_STAT, 1), 1)
                self._count_reply(reply)
                if isinstance(reply, bno055.ReadReply):
                    self.calibration = bno055.CalibStatus.from_byte(reply.data[0])
            reply = self._transact(ser, request, bno055.BLOCK_LEN)
            if self._count_reply(reply):
                data = bno055.decode_block(reply.data)
                if data is None:
                    self._stats.reject(Reject.RANGE)
                else:
                    self._stats.frames_ok += 1
                    self._publish(
                        data.quat,
                        np.radians(data.gyro_dps),
                        np.array(data.accel_mps2),
                    )
            next_poll += period
            delay = next_poll - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            else:
                next_poll = time.monotonic()

    def _count_reply(self, reply: object) -> bool:
        """True for a data reply; counts a status reply as a device error."""
        if isinstance(reply, bno055.StatusReply):
            self._stats.reject(Reject.DEVICE_ERROR)
        return isinstance(reply, bno055.ReadReply)

    def _diagnose(self) -> str:
        if self._stats.rejected[Reject.TIMEOUT] and not self._stats.frames_ok:
            return (
                "no replies to register reads: is the PS1 pin high (UART mode) and TX/RX crossed?"
            )
        return ""


READERS: dict[str, type[ImuReader]] = {
    r.kind: r for r in (Wt901Reader, Bno055Reader, Bno08xRvcReader)
}


def open_imu(kind: str, port: str, **kw: Any) -> ImuReader:
    """Create and open the reader for ``kind`` ("wt901", "bno055", "bno08x-rvc") on ``port``."""
    try:
        cls = READERS[kind]
    except KeyError:
        raise InputError(
            f"unknown IMU kind {kind!r}; valid kinds: {', '.join(sorted(READERS))}"
        ) from None
    return cls(port, **kw).open()
