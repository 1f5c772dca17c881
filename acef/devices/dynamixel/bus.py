"""The leader arm's motor bus: XM430 motors in current control over dynamixel-sdk.

One sync read (present current, velocity, position: 10 bytes from 126) and one sync write
(goal current, 102) per tick.

Besides the current-controlled leader motors (``ids``) the bus can carry *position servos*
(``servos``: e.g. the gripper trigger in current-based position mode 5, springing back to its
open position). They share the per-tick sync read (their positions: :meth:`servo_position`)
but are left out of the per-tick goal-current sync write: in mode 5 Goal Current is the
spring's current cap, written once by :meth:`configure` as a constant.

A tripped bus watchdog (the host was silent longer than ``watchdog_ms``: the motors go limp and
silently ignore goal writes) is detected by reading Bus Watchdog (98) of every motor on the
first tick after a host gap of at least half the watchdog period, and every
``watchdog_check_every`` ticks in any case; it raises :class:`BusFault` (never re-arms).

Safety is the driver's job, not the caller's: torque goes off on
every exit path (context manager, ``close``, atexit, SIGINT/SIGTERM) and on communication loss,
after which the bus stays disarmed until an explicit :meth:`DynamixelBus.rearm`.
"""

from __future__ import annotations

import atexit
import contextlib
import glob
import os
import select
import signal
import struct
import threading
import time
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from types import FrameType, TracebackType
from typing import Literal

import numpy as np
import serial
from dynamixel_sdk import (
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    GroupSyncRead,
    GroupSyncWrite,
    PortHandler,
)
from dynamixel_sdk.protocol2_packet_handler import Protocol2PacketHandler
from numpy.typing import ArrayLike

from acef.errors import DeviceError

from . import control_table as ct
from .control_table import XM430, OperatingMode, Register
from .protocol import (
    BROADCAST_ID,
    HARDWARE_ALERT,
    Instruction,
    Packet,
    PacketParser,
    build_packet,
    crc16,
    stuff,
)

_STATE = struct.Struct("<hii")  # present current, velocity, position (126..135)
_TORQUE_OFF_PACKET = build_packet(BROADCAST_ID, Instruction.WRITE, bytes((64, 0, 0)))
_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_SETUP_TRIES = 3  # set-up transactions retry a lost reply; the tick never retries


class BusError(DeviceError):
    """The bus cannot be used as asked (port, baud rate, latency timer, motor model)."""


class PortNotFoundError(BusError):
    """The serial device does not exist."""


class BusFault(BusError):  # noqa: N818 (the name the rest of acef uses)
    """Communication was lost or a motor reported a hardware error; torque was sent off."""

    def __init__(self, message: str, motors: Sequence[int] = ()) -> None:
        super().__init__(message)
        self.motors = tuple(motors)


@dataclass(frozen=True)
class PositionServo:
    """A motor the bus holds in a position mode rather than current control.

    Default: current-based position mode (5) with ``goal_position_rad`` (taken modulo one turn:
    the goal is put on the turn nearest the motor's position at configure time) and
    ``goal_current_a`` as the current cap, i.e. a spring of stiffness ``position_p_gain``.
    """

    goal_position_rad: float
    goal_current_a: float
    position_p_gain: int = 800
    mode: int = OperatingMode.CURRENT_BASED_POSITION


@dataclass
class LatencyInfo:
    """What the start-up check found about the adapter's USB latency timer."""

    latency_ms: int | None  # None: not a USB serial device
    ok: bool
    message: str


@dataclass
class BusStats:
    reads: int = 0
    read_failures: int = 0
    consecutive_failures: int = 0
    writes: int = 0
    faults: int = 0
    watchdog_checks: int = 0


USB_SERIAL_SYSFS_ENV = "ACEF_USB_SERIAL_SYSFS"
"""Environment variable naming the sysfs root of USB serial devices (default
``/sys/bus/usb-serial/devices``): tests point it at a tree of their own to play a slow adapter."""


def latency_timer_path(port: str) -> str:
    """The latency timer file of the adapter behind ``port``: ``<root>/<tty>/latency_timer``,
    where the root is ``$ACEF_USB_SERIAL_SYSFS`` (read now) or ``/sys/bus/usb-serial/devices``."""
    root = os.environ.get(USB_SERIAL_SYSFS_ENV) or "/sys/bus/usb-serial/devices"
    return os.path.join(root, os.path.basename(os.path.realpath(port)), "latency_timer")


def check_latency_timer(port: str) -> LatencyInfo:
    """Read the adapter's latency timer (`latency_timer_path`) for the device behind ``port``.

    The FTDI default of 16 ms holds every reply back and caps the loop near 60 Hz. The message
    is one line that names the fix.
    """
    path = latency_timer_path(port)
    try:
        with open(path) as f:
            value = int(f.read().strip())
    except (OSError, ValueError):
        return LatencyInfo(None, True, f"{port}: not a USB serial device (no {path})")
    if value <= 1:
        return LatencyInfo(value, True, f"{port}: USB latency timer {value} ms")
    return LatencyInfo(
        value,
        False,
        f"{port}: USB latency timer is {value} ms, which caps the loop near "
        f"{1000.0 / (2 * value):.0f}-{1000.0 / value:.0f} Hz; fix it with "
        f"`echo 1 | sudo tee {path}`",
    )


def _port_not_found(port: str) -> PortNotFoundError:
    present = sorted(glob.glob("/dev/ttyUSB*") + glob.glob("/dev/ttyACM*"))
    listing = ", ".join(present) if present else "none"
    return PortNotFoundError(
        f"serial port {port} does not exist; USB serial devices present: {listing}"
    )


class _Port(PortHandler):
    """PortHandler that waits in ``select`` instead of spinning, with timeouts sized for the
    actual latency timer rather than the SDK's fixed 16 ms (a lost reply then costs ~4 ms, not 34).
    """

    def __init__(self, port_name: str, latency_ms: float) -> None:
        super().__init__(port_name)
        self.latency_ms = latency_ms
        self.fd = -1

    def setupPort(self, cflag_baud: int) -> bool:  # noqa: N802 (SDK override)
        ok = super().setupPort(cflag_baud)
        self.fd = self.ser.fd
        os.set_blocking(self.fd, False)
        return ok

    def setPacketTimeout(self, packet_length: int) -> None:  # noqa: N802 (SDK override)
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * self.latency_ms + 2.0

    def readPort(self, length: int) -> bytes:  # noqa: N802 (SDK override)
        # With pyserial's VMIN = 0 an empty read returns b"" at once; spinning on it would keep
        # the GIL from any thread that produces the reply (the emulator) for a switch interval.
        data = self._read(length)
        if data:
            return data
        left_s = (self.packet_timeout - self.getTimeSinceStart()) * 1e-3
        if left_s > 0:
            select.select([self.fd], [], [], left_s)
        return self._read(length)

    def writePort(self, packet: list[int] | bytes) -> int:  # noqa: N802 (SDK override)
        data = bytes(packet)
        try:
            n = os.write(self.fd, data)
        except BlockingIOError:
            n = 0
        if n < len(data):  # a full kernel buffer: let pyserial block for the rest
            n += self.ser.write(data[n:])
        return n

    def _read(self, length: int) -> bytes:
        try:
            return os.read(self.fd, length)
        except BlockingIOError:
            return b""


class _PacketHandler(Protocol2PacketHandler):
    """The SDK's Protocol 2.0 handler with its per-byte Python hot spots replaced by our codec.

    Stuffing is also a fix: the SDK's ``addStuffing`` builds the stuffed packet in a new list
    that ``txPacket`` discards, so a parameter containing FF FF FD went out unescaped.
    """

    def updateCRC(self, crc_accum: int, data_blk_ptr: list[int],  # noqa: N802 (SDK override)
                  data_blk_size: int) -> int:
        return crc16(bytes(data_blk_ptr[:data_blk_size]), crc_accum)

    def addStuffing(self, packet: list[int]) -> list[int]:  # noqa: N802 (SDK override)
        length = packet[5] | (packet[6] << 8)
        body = bytes(packet[7 : 7 + length - 2])
        if body.find(b"\xff\xff\xfd") >= 0:
            body = stuff(body)
            length = len(body) + 2
            packet[5], packet[6] = length & 0xFF, length >> 8
            packet[7:] = [*body, 0, 0]  # in place: txPacket keeps using this list
        return packet


class _StateRead(GroupSyncRead):
    """GroupSyncRead whose receive side parses all replies with our codec.

    The SDK parses each status packet with per-byte Python loops (~25 µs a motor) and, when a
    motor is missing, consumes the next motor's reply while looking for it; here replies are
    matched by ID, so ``missing`` names exactly the motors that did not answer, and each
    reply's error byte is kept (the SDK drops it).
    """

    def __init__(self, port: _Port, ph: Protocol2PacketHandler, start_address: int,
                 data_length: int) -> None:
        super().__init__(port, ph, start_address, data_length)
        self._parser = PacketParser()
        self.errors: dict[int, int] = {}
        self.missing: list[int] = []

    def rxPacket(self) -> int:  # noqa: N802 (SDK override)
        self.last_result = False
        port, parser, wanted = self.port, self._parser, self.data_dict
        parser.reset()
        size = 1 + self.data_length  # error byte + data
        got: dict[int, Packet] = {}
        while len(got) < len(wanted):
            chunk = port.readPort(1024)
            if chunk:
                for pkt in parser.feed(chunk):
                    if pkt.is_status and pkt.id in wanted and len(pkt.params) == size:
                        got[pkt.id] = pkt
            elif port.isPacketTimeout():
                break
        port.is_using = False
        self.missing = [i for i in wanted if i not in got]
        if self.missing:
            return COMM_RX_TIMEOUT
        for dxl_id, pkt in got.items():
            wanted[dxl_id] = pkt.params[1:]
            self.errors[dxl_id] = pkt.params[0]
        self.last_result = True
        return COMM_SUCCESS


class DynamixelBus:
    """XM430-W350 leader-arm motors in current control.

    ``latency_ms`` sizes reply timeouts; by default the USB latency timer read at connect time
    (1 ms where there is none, e.g. a pty). With ``latency_policy="refuse"`` a timer above 1 ms
    is an error that names the command to fix it; ``"warn"`` only warns.
    """

    def __init__(
        self,
        port: str,
        ids: Sequence[int] = (1, 2, 3),
        *,
        baud: int = 4_000_000,
        current_limit_a: float = 1.0,
        watchdog_ms: int = 100,
        max_failures: int = 3,
        fault_budget_s: float = 0.05,
        latency_ms: float | None = None,
        latency_policy: Literal["refuse", "warn"] = "refuse",
        install_signal_handlers: bool = True,
        servos: Mapping[int, PositionServo] | None = None,
        watchdog_check_every: int = 250,
    ) -> None:
        if baud not in ct.BAUD_RATES.values():
            raise BusError(f"{baud} baud is not a DYNAMIXEL rate: {sorted(ct.BAUD_RATES.values())}")
        if not 0 <= watchdog_ms <= 127 * 20:
            raise ValueError("watchdog_ms must be 0 (off) .. 2540")
        self.port_name = port
        self.ids = tuple(ids)
        self.servos: dict[int, PositionServo] = dict(servos or {})
        self.servo_ids = tuple(self.servos)
        both = sorted(set(self.ids) & set(self.servo_ids))
        if both:
            raise BusError(f"motor(s) {both} cannot be both a leader joint and a position servo")
        for dxl_id, servo in self.servos.items():
            if servo.mode not in (OperatingMode.POSITION, OperatingMode.EXTENDED_POSITION,
                                  OperatingMode.CURRENT_BASED_POSITION):
                raise ValueError(f"servo {dxl_id}: mode {servo.mode} is not a position mode")
        self.all_ids = self.ids + self.servo_ids
        self.watchdog_check_every = watchdog_check_every
        self.baud = baud
        self.current_limit_raw = int(ct.amps_to_raw(current_limit_a))
        self.watchdog_units = int(np.ceil(watchdog_ms / 20.0))
        self.max_failures = max_failures
        self.fault_budget_s = fault_budget_s
        self.latency_policy = latency_policy
        self._latency_ms = latency_ms
        self._install_signals = install_signal_handlers
        self.latency: LatencyInfo | None = None
        self.stats = BusStats()
        self._port: _Port | None = None
        self._ph = _PacketHandler()
        self._reader: _StateRead | None = None
        self._writer: GroupSyncWrite | None = None
        self._armed = False
        self._last_ok = 0.0
        self._wd_reader: _StateRead | None = None
        self._last_tx = 0.0  # last instruction sent on the tick path (feeds the watchdogs)
        self._max_gap = 0.0  # longest host silence since the last watchdog check
        self._wd_pending = False
        self._wd_failures = 0
        self._servo_pos: dict[int, float] = dict.fromkeys(self.servo_ids, 0.0)
        n = len(self.ids)
        self._pos, self._vel, self._cur = np.zeros(n), np.zeros(n), np.zeros(n)
        self._prev_handlers: dict[int, Callable[..., object] | int | None] = {}

    # --------------------------------------------------------------------------- lifecycle
    @property
    def watchdog_s(self) -> float:
        """The bus watchdog period the motors are armed with (0: off)."""
        return self.watchdog_units * 0.02

    @property
    def armed(self) -> bool:
        """True between a successful configure()/rearm() and the next fault or torque_off()."""
        return self._armed

    def connect(self) -> DynamixelBus:
        """Open the port after the start-up checks (device exists, latency timer)."""
        if not os.path.exists(self.port_name):
            raise _port_not_found(self.port_name)
        self.latency = check_latency_timer(self.port_name)
        if not self.latency.ok:
            if self.latency_policy == "refuse":
                raise BusError(self.latency.message)
            warnings.warn(self.latency.message, RuntimeWarning, stacklevel=2)
        latency = self._latency_ms
        if latency is None:
            latency = float(self.latency.latency_ms) if self.latency.latency_ms else 1.0
        port = _Port(self.port_name, latency)
        port.baudrate = self.baud
        try:
            if not port.openPort():
                raise BusError(f"{self.port_name}: the SDK refused {self.baud} baud")
        except serial.SerialException as exc:
            raise BusError(
                f"cannot open {self.port_name}: {exc} (is your user in the 'dialout' group?)"
            ) from exc
        self._port = port
        self._reader = _StateRead(port, self._ph, ct.STATE_ADDRESS, ct.STATE_LENGTH)
        self._writer = GroupSyncWrite(port, self._ph, ct.GOAL_CURRENT.address, 2)
        self._wd_reader = _StateRead(port, self._ph, XM430["bus_watchdog"].address, 1)
        for dxl_id in self.all_ids:
            self._reader.addParam(dxl_id)
            self._wd_reader.addParam(dxl_id)
        for dxl_id in self.ids:  # position servos keep their constant goal current
            self._writer.addParam(dxl_id, [0, 0])
        atexit.register(self.close)
        if self._install_signals and threading.current_thread() is threading.main_thread():
            for sig in _SIGNALS:
                self._prev_handlers[sig] = signal.signal(sig, self._on_signal)
        return self

    def close(self) -> None:
        """Torque off, restore signal handlers, close the port. Safe to call twice."""
        if self._port is None:
            return
        self.torque_off()
        for sig, prev in self._prev_handlers.items():
            if signal.getsignal(sig) == self._on_signal:
                signal.signal(sig, prev if prev is not None else signal.SIG_DFL)
        self._prev_handlers.clear()
        atexit.unregister(self.close)
        with contextlib.suppress(OSError, serial.SerialException):
            self._port.closePort()
        self._port = None

    def __enter__(self) -> DynamixelBus:
        return self if self._port is not None else self.connect()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        self.torque_off()
        prev = self._prev_handlers.get(signum)
        if callable(prev):
            prev(signum, frame)
        elif prev == signal.SIG_DFL or prev is None:
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)

    # ----------------------------------------------------------------------------- set-up
    def ping(self, dxl_id: int, tries: int = 1) -> int | None:
        """Model number of ``dxl_id``, or None if it does not answer in ``tries`` attempts."""
        port = self._need_port()
        for _ in range(tries):
            model, result, _ = self._ph.ping(port, dxl_id)
            if result == COMM_SUCCESS:
                return model
        return None

    def scan(self, ids: Iterable[int] = range(253)) -> dict[int, int]:
        """Ping each ID; returns {id: model number} of those that answer."""
        found = {}
        for dxl_id in ids:
            model = self.ping(dxl_id)
            if model is not None:
                found[dxl_id] = model
        return found

    def configure(self) -> None:
        """Put every leader motor in current control and every servo in its position mode,
        with this bus's limits, then torque on."""
        port = self._need_port()
        for dxl_id in self.all_ids:
            model = self.ping(dxl_id, tries=_SETUP_TRIES)
            if model is None:
                raise BusError(
                    f"motor {dxl_id} does not answer on {self.port_name} at {self.baud} baud "
                    "(the factory default is 57600; check the ID, the baud rate and power)"
                )
            if model != ct.MODEL_NUMBER:
                raise BusError(f"motor {dxl_id} is model {model}, expected XM430-W350 (1020)")
        port.writePort(_TORQUE_OFF_PACKET)
        for dxl_id in self.all_ids:
            if self.read(dxl_id, XM430["hardware_error_status"]):
                raise BusError(f"motor {dxl_id} reports a hardware error: reboot or power-cycle it")
            servo = self.servos.get(dxl_id)
            self.write(dxl_id, XM430["torque_enable"], 0)
            self.write(dxl_id, XM430["operating_mode"],
                       OperatingMode.CURRENT if servo is None else servo.mode)
            self.write(dxl_id, XM430["return_delay_time"], 0)
            self.write(dxl_id, XM430["current_limit"], self.current_limit_raw)
            self.write(dxl_id, XM430["bus_watchdog"], 0)  # also clears a watchdog error
            if servo is None:
                self.write(dxl_id, XM430["goal_current"], 0)
            else:
                cap = min(int(ct.amps_to_raw(servo.goal_current_a)), self.current_limit_raw)
                self.write(dxl_id, XM430["goal_current"], cap)
                self.write(dxl_id, XM430["position_p_gain"], servo.position_p_gain)
        for dxl_id in self.all_ids:
            self.write(dxl_id, XM430["torque_enable"], 1)
            servo = self.servos.get(dxl_id)
            if servo is not None:  # after torque on, which resets the goal to the present
                self.write(dxl_id, XM430["goal_position"], self._servo_goal_raw(dxl_id, servo))
            self.write(dxl_id, XM430["bus_watchdog"], self.watchdog_units)
        self.stats.consecutive_failures = 0
        self._last_ok = self._last_tx = time.perf_counter()
        self._max_gap, self._wd_pending, self._wd_failures = 0.0, False, 0
        self._armed = True

    def _servo_goal_raw(self, dxl_id: int, servo: PositionServo) -> int:
        """The goal in counts on the turn nearest where the servo is now (wrap safe)."""
        present = self.read(dxl_id, XM430["present_position"])
        goal = round(servo.goal_position_rad / ct.POSITION_UNIT_RAD) % 4096
        return goal + 4096 * round((present - goal) / 4096)

    def rearm(self) -> None:
        """Re-enable after a fault or torque_off(): every motor must answer again."""
        missing = [i for i in self.all_ids if self.ping(i, tries=_SETUP_TRIES) is None]
        if missing:
            raise BusFault(f"cannot re-arm: motor(s) {missing} still not responding", missing)
        self.configure()

    def read(self, dxl_id: int, reg: Register) -> int:
        """Read one control-table item (set-up and diagnostics, not the tick)."""
        port = self._need_port()
        fn = {1: self._ph.read1ByteTxRx, 2: self._ph.read2ByteTxRx, 4: self._ph.read4ByteTxRx}
        for _ in range(_SETUP_TRIES):
            value, result, error = fn[reg.size](port, dxl_id, reg.address)
            if result == COMM_SUCCESS:
                break
        self._check(dxl_id, reg, result, error, "read")
        return reg.decode(int(value).to_bytes(reg.size, "little"))

    def write(self, dxl_id: int, reg: Register, value: int) -> None:
        """Write one control-table item and insist on a clean status packet."""
        port = self._need_port()
        fn = {1: self._ph.write1ByteTxRx, 2: self._ph.write2ByteTxRx, 4: self._ph.write4ByteTxRx}
        raw = int.from_bytes(reg.encode(value), "little")
        for _ in range(_SETUP_TRIES):  # writing a value twice is harmless; a lost reply is not
            result, error = fn[reg.size](port, dxl_id, reg.address, raw)
            if result == COMM_SUCCESS:
                break
        self._check(dxl_id, reg, result, error, "write")

    def _check(self, dxl_id: int, reg: Register, result: int, error: int, what: str) -> None:
        if result != COMM_SUCCESS:
            raise BusError(f"{what} {reg.name} of motor {dxl_id}: {self._ph.getTxRxResult(result)}")
        if error & ~HARDWARE_ALERT:
            raise BusError(
                f"{what} {reg.name} of motor {dxl_id} refused: {self._ph.getRxPacketError(error)}"
            )

    # ------------------------------------------------------------------------------ tick
    def read_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One sync read → (position rad multi-turn, velocity rad/s, current A), in ID order.

        A failed read returns the previous values; ``max_failures`` in a row, or no good read
        for ``fault_budget_s``, sends torque off and raises :class:`BusFault`. The same read
        updates the position servos (:meth:`servo_position`). A tripped bus watchdog raises
        :class:`BusFault` (see the module docstring for when it is checked).
        """
        reader = self._reader
        if reader is None:
            raise BusError("bus is not connected; call connect()")
        self.stats.reads += 1
        now = time.perf_counter()
        self._note_transmission(now)
        if reader.txRxPacket() != COMM_SUCCESS:
            self.stats.read_failures += 1
            self.stats.consecutive_failures += 1
            if (
                self.stats.consecutive_failures >= self.max_failures
                or now - self._last_ok > self.fault_budget_s
            ):
                self._fault("no reply to the state sync read")
            return self._pos.copy(), self._vel.copy(), self._cur.copy()
        alerts = [i for i, e in reader.errors.items() if e & HARDWARE_ALERT]
        for k, dxl_id in enumerate(self.ids):
            cur, vel, pos = _STATE.unpack(bytes(reader.data_dict[dxl_id]))
            self._cur[k] = cur * ct.CURRENT_UNIT_A
            self._vel[k] = vel * ct.VELOCITY_UNIT_RAD_S
            self._pos[k] = pos * ct.POSITION_UNIT_RAD
        for dxl_id in self.servo_ids:
            self._servo_pos[dxl_id] = (
                _STATE.unpack(bytes(reader.data_dict[dxl_id]))[2] * ct.POSITION_UNIT_RAD
            )
        self.stats.consecutive_failures = 0
        self._last_ok = now
        if alerts and self._armed:
            self._fault("hardware error reported (overload, overheating, voltage?)", alerts)
        if self._armed and self.watchdog_units and (
            self._wd_pending
            or (self.watchdog_check_every > 0
                and self.stats.reads % self.watchdog_check_every == 0)
        ):
            self.check_watchdog()
        return self._pos.copy(), self._vel.copy(), self._cur.copy()

    def servo_position(self, dxl_id: int) -> float:
        """Present position (rad, multi-turn) of a position servo from the last good sync read."""
        return self._servo_pos[dxl_id]

    def check_watchdog(self) -> None:
        """Read Bus Watchdog (98) of every motor; raise :class:`BusFault` if any tripped.

        Called by :meth:`read_state` when due. A lost reply leaves the check pending for the
        next tick; ``max_failures`` lost in a row fault like a lost state read.
        """
        reader = self._wd_reader
        if reader is None:
            raise BusError("bus is not connected; call connect()")
        self.stats.watchdog_checks += 1
        self._last_tx = time.perf_counter()
        if reader.txRxPacket() != COMM_SUCCESS:
            self._wd_pending = True
            self._wd_failures += 1
            if self._wd_failures >= self.max_failures:
                self._fault("no reply to the bus watchdog check")
            return
        tripped = [i for i in self.all_ids if reader.data_dict[i][0] >= 0x80]  # -1: tripped
        gap_ms = self._max_gap * 1e3
        self._wd_pending, self._wd_failures, self._max_gap = False, 0, 0.0
        if tripped:
            self.torque_off()
            self.stats.faults += 1
            raise BusFault(
                f"bus watchdog tripped on motors {tripped}: the host was silent for "
                f"{gap_ms:.0f} ms (watchdog {self.watchdog_s * 1e3:.0f} ms) on "
                f"{self.port_name}; torque is off; rearm deliberately (rearm())",
                tripped,
            )

    def _note_transmission(self, now: float) -> None:
        """Track host silence on the tick path; a long one makes the next read check 98."""
        gap = now - self._last_tx
        self._last_tx = now
        if gap > self._max_gap:
            self._max_gap = gap
        if self.watchdog_units and gap >= 0.5 * self.watchdog_s:
            self._wd_pending = True

    def write_currents(self, amps: ArrayLike) -> None:
        """One sync write of Goal Current, clipped to this bus's current limit."""
        if not self._armed:
            raise BusFault(
                "bus is not armed (never configured, torque off, or after a fault); "
                "call configure() or rearm()",
                (),
            )
        writer = self._writer
        assert writer is not None
        limit, unit = self.current_limit_raw, ct.CURRENT_UNIT_A
        values = np.asarray(amps, dtype=float).tolist()
        if len(values) != len(self.ids):
            raise ValueError(f"expected {len(self.ids)} currents, got {len(values)}")
        for dxl_id, a in zip(self.ids, values, strict=True):
            r = max(-limit, min(limit, round(a / unit))) if a == a else 0  # NaN → 0
            writer.changeParam(dxl_id, [r & 0xFF, (r >> 8) & 0xFF])
        self._note_transmission(time.perf_counter())
        if writer.txPacket() != COMM_SUCCESS:
            self._fault("the goal-current sync write could not be sent")
        self.stats.writes += 1

    def torque_off(self) -> None:
        """Broadcast Torque Enable = 0 and disarm.

        Written straight to the file descriptor (one packet, no reply) so it works from a signal
        handler even while the SDK is mid-transaction; sent twice in case the first collides with
        a late reply on the half-duplex bus.
        """
        self._armed = False
        port = self._port
        if port is None or port.fd < 0:
            return
        with contextlib.suppress(OSError):
            os.write(port.fd, _TORQUE_OFF_PACKET)
            time.sleep(2 * len(_TORQUE_OFF_PACKET) * 10.0 / self.baud)
            os.write(port.fd, _TORQUE_OFF_PACKET)

    def _fault(self, reason: str, motors: Sequence[int] = ()) -> None:
        self.torque_off()
        self.stats.faults += 1
        self._need_port().is_using = False
        if not motors:
            motors = (self._reader.missing if self._reader else []) or list(self.all_ids)
        raise BusFault(
            f"{reason} on {self.port_name}: motor(s) {list(motors)}; torque off was sent. "
            "Fix the cause, then call rearm().",
            motors,
        )

    def _need_port(self) -> _Port:
        if self._port is None:
            raise BusError("bus is not connected; call connect()")
        return self._port
