"""An XM430-W350-R bus emulator on a pseudo-terminal, so the real driver and the real SDK can be
tested (and benchmarked) without motors.

The emulator speaks Protocol 2.0 at the byte level on the master side of a pty; the slave path
(``/dev/pts/N``) is what the driver opens. Behind the control tables is a pluggable
:class:`~acef.emulators.motor_plant.MotorPlant`, advanced by the real time elapsed between
packets, so goal currents move the motors and the present values read back.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import random
import select
import struct
import subprocess
import sys
import termios
import threading
import time
import tty
from dataclasses import dataclass, field
from types import TracebackType

import numpy as np

from acef.devices.dynamixel import control_table as ct
from acef.devices.dynamixel.control_table import XM430, OperatingMode, Register
from acef.devices.dynamixel.protocol import (
    BROADCAST_ID,
    HARDWARE_ALERT,
    ErrorCode,
    Instruction,
    Packet,
    PacketParser,
    build_status,
)
from acef.emulators.motor_plant import FreeMotorPlant, MotorPlant

_TERMIOS_BAUD = {
    getattr(termios, f"B{b}"): b for b in ct.BAUD_RATES.values() if hasattr(termios, f"B{b}")
}
_BAUD_CODE = {baud: code for code, baud in ct.BAUD_RATES.items()}
_OWNER: list[Register | None] = [None] * ct.TABLE_SIZE
for _reg in XM430.values():
    for _a in range(_reg.address, _reg.address + _reg.size):
        _OWNER[_a] = _reg
_GOALS = {XM430[n].address for n in ("goal_pwm", "goal_current", "goal_velocity", "goal_position")}
_VALID_MODES = {int(m) for m in OperatingMode}
_I16, _U16, _I32 = struct.Struct("<h"), struct.Struct("<H"), struct.Struct("<i")
# Realtime Tick (120) .. Present Position (135): tick, moving, moving status, pwm, current, ...
_PRESENT = struct.Struct("<HBBhhii")
_READS = {Instruction.PING, Instruction.READ, Instruction.SYNC_READ, Instruction.BULK_READ}
_CLEAR_MULTI_TURN = bytes((0x01, 0x44, 0x58, 0x4C, 0x22))
_STALL_CURRENT_A = 2.3
_STALE_RX_S = 0.005  # a partial packet older than this is abandoned, like a motor's rx timeout


@dataclass
class FaultConfig:
    """Faults applied on the wire; change the fields while the emulator runs."""

    drop_reply_p: float = 0.0  # each status packet is lost with this probability
    corrupt_crc_p: float = 0.0  # each status packet gets a wrong CRC with this probability
    silent: bool = False  # nothing is heard or answered: the adapter's cable is unplugged


@dataclass
class _Motor:
    index: int
    table: bytearray
    connected: bool = True
    last_heard: float = 0.0
    clear_offset: int = 0  # counts removed by the Clear (multi-turn) instruction
    registered: tuple[int, bytes] | None = None
    stats: dict[str, int] = field(default_factory=lambda: {"heard": 0, "replied": 0})

    def get(self, reg: Register) -> int:
        return reg.decode(self.table[reg.address : reg.address + reg.size])

    def put(self, reg: Register, value: int) -> None:
        self.table[reg.address : reg.address + reg.size] = reg.encode(value)

    @property
    def id(self) -> int:
        return self.table[7]

    @property
    def torque(self) -> bool:
        return self.table[64] == 1

    @property
    def watchdog_error(self) -> bool:
        return self.get(XM430["bus_watchdog"]) < 0


class DynamixelEmulator:
    """XM430 motors on one Protocol 2.0 bus, served from a background thread.

    ``wire_model`` delays every reply by the time its bytes (and the instruction's) take at the
    host's baud rate plus each motor's Return Delay Time, and ``latency_ms`` adds the USB
    adapter's latency timer; without them replies are immediate.

    ``lockstep_s`` replaces wall-clock time by a fixed step per goal-current sync write: each
    control tick of the host then advances the plant by exactly that much, so a simulated
    leader behind the bus stays in step with a simulated follower whatever the machine's load.
    """

    def __init__(
        self,
        ids: tuple[int, ...] | list[int] = (1, 2, 3),
        plant: MotorPlant | None = None,
        *,
        baud: int = 4_000_000,
        wire_model: bool = False,
        latency_ms: float = 0.0,
        faults: FaultConfig | None = None,
        seed: int | None = 0,
        max_step_s: float = 0.05,
        lockstep_s: float | None = None,
    ) -> None:
        if baud not in _BAUD_CODE:
            raise ValueError(f"unsupported baud rate {baud}; choose from {sorted(_BAUD_CODE)}")
        self.plant: MotorPlant = plant if plant is not None else FreeMotorPlant(len(ids))
        self.wire_model = wire_model
        self.latency_ms = latency_ms
        self.faults = faults if faults is not None else FaultConfig()
        self.max_step_s = max_step_s
        self.lockstep_s = lockstep_s
        self._rng = random.Random(seed)
        self._motors: list[_Motor] = []
        for i, dxl_id in enumerate(ids):
            table = ct.default_table(dxl_id)
            table[XM430["baud_rate"].address] = _BAUD_CODE[baud]
            self._motors.append(_Motor(i, table))
        self._lock = threading.RLock()
        self._parser = PacketParser()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._master = -1
        self._slave = -1
        self._wake_r = self._wake_w = -1
        self._t0 = time.perf_counter()
        self._last_advance = self._t0
        self._last_rx = self._t0
        self._bus_free = self._t0
        self.port = ""
        self.packets_received = 0

    # ----------------------------------------------------------------------------- lifecycle
    def start(self) -> DynamixelEmulator:
        """Create the pty and start serving; ``self.port`` is the path to open."""
        if self._thread is not None:
            return self
        self._master, self._slave = os.openpty()
        tty.setraw(self._master)
        tty.setraw(self._slave)  # the slave stays open so the master never reads EIO
        self.port = os.ttyname(self._slave)
        self._wake_r, self._wake_w = os.pipe()
        self._stop.clear()
        now = time.perf_counter()
        self._last_advance = self._last_rx = self._bus_free = now
        for m in self._motors:
            m.last_heard = now
        self._thread = threading.Thread(target=self._serve, name="dxl-emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        if self._thread is None:
            return
        self._stop.set()
        os.write(self._wake_w, b"x")
        self._thread.join(timeout=2.0)
        self._thread = None
        for fd in (self._master, self._slave, self._wake_r, self._wake_w):
            with contextlib.suppress(OSError):
                os.close(fd)
        self._master = self._slave = self._wake_r = self._wake_w = -1

    def __enter__(self) -> DynamixelEmulator:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    # ------------------------------------------------------------------- test / sim backdoor
    @property
    def ids(self) -> list[int]:
        return [m.id for m in self._motors]

    def register(self, dxl_id: int, name: str) -> int:
        """Read a control-table item directly (present values refreshed first)."""
        with self._lock:
            self._tick(time.perf_counter())
            m = self._motor(dxl_id)
            return m.get(XM430[name])

    def set_register(self, dxl_id: int, name: str, value: int) -> None:
        """Write a control-table item directly, bypassing access rules (set-up of a test)."""
        with self._lock:
            self._motor(dxl_id).put(XM430[name], value)

    def disconnect(self, dxl_id: int) -> None:
        """The motor's cable is cut: it hears nothing, answers nothing, and keeps its state."""
        with self._lock:
            self._motor(dxl_id).connected = False

    def reconnect(self, dxl_id: int) -> None:
        with self._lock:
            self._motor(dxl_id).connected = True

    def inject_hardware_error(self, dxl_id: int, bits: int = 0x04) -> None:
        """Set Hardware Error Status (0x04 = overheating); shutdown bits turn torque off."""
        with self._lock:
            m = self._motor(dxl_id)
            m.table[70] |= bits
            if bits & m.table[63]:
                m.table[64] = 0
            self._update_drive()

    def _motor(self, dxl_id: int) -> _Motor:
        for m in self._motors:
            if m.id == dxl_id:
                return m
        raise KeyError(f"no emulated motor with id {dxl_id}")

    # ---------------------------------------------------------------------------- serving
    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self._master, self._wake_r], [], [], 0.002)
            except OSError:
                return
            now = time.perf_counter()
            if self._master in ready:
                try:
                    data = os.read(self._master, 4096)
                except OSError:
                    return
                self._last_rx = now
                self._on_bytes(data, now)
            elif self._parser.pending and now - self._last_rx > _STALE_RX_S:
                self._on_packets(self._parser.flush_stale(), now)
            with self._lock:
                self._tick(time.perf_counter())

    def _host_baud(self) -> int | None:
        try:
            return _TERMIOS_BAUD.get(termios.tcgetattr(self._master)[4])
        except termios.error:
            return None

    def _on_bytes(self, data: bytes, now: float) -> None:
        if self.faults.silent:
            return
        self._on_packets(self._parser.feed(data), now)

    def _on_packets(self, packets: list[Packet], now: float) -> None:
        if not packets:
            return
        host_baud = self._host_baud()
        for pkt in packets:
            with self._lock:
                self._tick(now)
                self.packets_received += 1
                if pkt.instruction in _READS:
                    self._refresh(now)
                replies = self._dispatch(pkt, now, host_baud)
                if pkt.instruction not in _READS:
                    self._update_drive()
                if self.lockstep_s is not None and _writes_goal_current(pkt):
                    self.plant.advance(self.lockstep_s)
                delays = [2e-6 * m.table[9] for m, _ in replies]
            self._send(pkt, replies, delays, now, host_baud)

    def _send(
        self,
        pkt: Packet,
        replies: list[tuple[_Motor, bytes]],
        delays: list[float],
        arrived: float,
        host_baud: int | None,
    ) -> None:
        if self.wire_model and host_baud:
            byte_time = 10.0 / host_baud
            t = max(arrived, self._bus_free) + len(pkt.encode()) * byte_time
            for (_, raw), delay in zip(replies, delays, strict=True):
                t += delay + len(raw) * byte_time
            self._bus_free = t
            if replies:
                _sleep_until(t + self.latency_ms * 1e-3)
        elif replies and self.latency_ms:
            _sleep_until(arrived + self.latency_ms * 1e-3)
        out = bytearray()
        for m, raw in replies:
            if self._rng.random() < self.faults.drop_reply_p:
                continue
            if self._rng.random() < self.faults.corrupt_crc_p:
                raw = raw[:-1] + bytes((raw[-1] ^ 0x5A,))
            m.stats["replied"] += 1
            out += raw
        if out and not self.faults.silent:
            with contextlib.suppress(OSError):
                os.write(self._master, bytes(out))

    # ------------------------------------------------------------------------- physics
    def _tick(self, now: float) -> None:
        """Advance the plant to ``now`` and trip the bus watchdogs of silent hosts."""
        dt = min(now - self._last_advance, self.max_step_s)
        if dt > 0 and self.lockstep_s is None:
            self.plant.advance(dt)
            self._last_advance = now
        tripped = False
        for m in self._motors:
            wd = m.table[98]
            if m.table[64] == 1 and 0 < wd < 128 and now - m.last_heard > wd * 0.02:
                m.table[98] = 0xFF  # -1: Bus Watchdog Error
                tripped = True
        if tripped:
            self._update_drive()

    def _refresh(self, now: float) -> None:
        """Copy the plant's state into the present-value registers (done only for reads)."""
        q = self.plant.positions().tolist()
        qd = self.plant.velocities().tolist()
        amps = self.plant.currents().tolist()
        tick = int((now - self._t0) * 1000.0) % 32768
        for m in self._motors:
            k, table = m.index, m.table
            homing = _I32.unpack_from(table, 20)[0]
            pos = round(q[k] / ct.POSITION_UNIT_RAD) + homing - m.clear_offset
            pos = (pos + 2**31) % 2**32 - 2**31  # the register is a wrapping int32
            vel = round(qd[k] / ct.VELOCITY_UNIT_RAD_S)
            cur = max(-32768, min(32767, round(amps[k] / ct.CURRENT_UNIT_A)))
            pwm = max(-885, min(885, round(amps[k] / _STALL_CURRENT_A * 885)))
            _PRESENT.pack_into(table, 120, tick, 0, 0, pwm, cur, vel, pos)
            table[122] = int(abs(vel) > _I32.unpack_from(table, 24)[0])

    def _update_drive(self) -> None:
        """Turn each motor's mode, goals and gains into the current its driver would command."""
        q = self.plant.positions().tolist()
        qd = self.plant.velocities().tolist()
        amps = [0.0] * len(self._motors)
        for m in self._motors:
            t = m.table
            if t[64] != 1 or t[98] == 0xFF or t[70]:
                continue  # torque off, watchdog error or hardware error: the motor is limp
            k = m.index
            limit = _U16.unpack_from(t, 38)[0] * ct.CURRENT_UNIT_A
            mode = t[11]
            if mode == OperatingMode.CURRENT:
                a = _I16.unpack_from(t, 102)[0] * ct.CURRENT_UNIT_A
            elif mode == OperatingMode.PWM:
                a = _I16.unpack_from(t, 100)[0] / 885.0 * _STALL_CURRENT_A
            elif mode == OperatingMode.VELOCITY:
                err = _I32.unpack_from(t, 104)[0] * ct.VELOCITY_UNIT_RAD_S - qd[k]
                a = 0.5 * _U16.unpack_from(t, 78)[0] / 100.0 * err
            else:  # position modes: a PD law standing in for the motor's cascade
                goal = _I32.unpack_from(t, 116)[0] - _I32.unpack_from(t, 20)[0]
                err = goal * ct.POSITION_UNIT_RAD - q[k]
                kp = 2.0 * _U16.unpack_from(t, 84)[0] / 800.0
                kd = 0.05 + 0.01 * _U16.unpack_from(t, 80)[0] / 16.0
                a = kp * err - kd * qd[k]
                if mode == OperatingMode.CURRENT_BASED_POSITION:
                    limit = min(limit, abs(_I16.unpack_from(t, 102)[0]) * ct.CURRENT_UNIT_A)
            amps[k] = max(-limit, min(limit, a))
        self.plant.set_goal_currents(np.asarray(amps))

    # ------------------------------------------------------------------------ protocol
    def _hearing(self, dxl_id: int, host_baud: int | None) -> list[_Motor]:
        out = []
        for m in self._motors:
            if not m.connected or (dxl_id != BROADCAST_ID and m.id != dxl_id):
                continue
            if host_baud is not None and ct.BAUD_RATES.get(m.table[8]) != host_baud:
                continue  # at another baud rate the packet is noise to this motor
            out.append(m)
        return out

    def _dispatch(
        self, pkt: Packet, now: float, host_baud: int | None
    ) -> list[tuple[_Motor, bytes]]:
        """Execute one instruction packet; returns the status packets to send, in order."""
        inst, p = pkt.instruction, pkt.params
        out: list[tuple[_Motor, bytes]] = []
        if inst in (
            Instruction.SYNC_READ,
            Instruction.SYNC_WRITE,
            Instruction.BULK_READ,
            Instruction.BULK_WRITE,
        ):
            if pkt.id == BROADCAST_ID and len(p) >= 4:
                self._group(inst, p, host_baud, now, out)
            return out
        unicast = pkt.id != BROADCAST_ID
        for m in self._hearing(pkt.id, host_baud):
            _heard(m, now)
            if inst == Instruction.PING:
                _reply(out, m, inst, 0, bytes(m.table[0:2]) + bytes(m.table[6:7]))
            elif inst == Instruction.READ:
                if unicast:
                    _reply(out, m, inst, *self._read(m, p), level=1)
            elif inst in (Instruction.WRITE, Instruction.REG_WRITE):
                addr, data = int.from_bytes(p[:2], "little"), p[2:]
                err = self._check_write(m, addr, data) if len(p) >= 3 else ErrorCode.DATA_LENGTH
                if not err and inst == Instruction.WRITE:
                    self._apply_write(m, addr, data, now)
                elif not err:
                    m.registered = (addr, data)
                    m.table[69] = 1
                if unicast:
                    _reply(out, m, inst, err)
            elif inst == Instruction.ACTION:
                if m.registered is not None:
                    addr, data = m.registered
                    m.registered, m.table[69] = None, 0
                    if not self._check_write(m, addr, data):
                        self._apply_write(m, addr, data, now)
                if unicast:
                    _reply(out, m, inst, 0)
            elif inst == Instruction.REBOOT:
                if unicast:
                    _reply(out, m, inst, 0)
                self._reboot(m)
            elif inst == Instruction.FACTORY_RESET:
                option = p[0] if p else 0xFF
                if not unicast and option == 0xFF:
                    continue  # the motors refuse a broadcast reset of their IDs
                if unicast:
                    _reply(out, m, inst, 0)
                self._factory_reset(m, option)
            elif inst == Instruction.CLEAR:
                ok = p == _CLEAR_MULTI_TURN and not m.table[122]
                if ok:
                    pos = m.get(XM430["present_position"])
                    m.clear_offset += pos - pos % 4096
                if unicast:
                    _reply(out, m, inst, 0 if ok else ErrorCode.RESULT_FAIL)
            elif unicast:
                _reply(out, m, inst, ErrorCode.INSTRUCTION)
        return out

    @staticmethod
    def _read(m: _Motor, p: bytes) -> tuple[int, bytes]:
        if len(p) != 4:
            return ErrorCode.DATA_LENGTH, b""
        addr, n = int.from_bytes(p[:2], "little"), int.from_bytes(p[2:], "little")
        if addr + n > ct.TABLE_SIZE:
            return ErrorCode.ACCESS, b""
        return ErrorCode.NONE, bytes(m.table[addr : addr + n])

    def _group(
        self,
        inst: int,
        p: bytes,
        host_baud: int | None,
        now: float,
        out: list[tuple[_Motor, bytes]],
    ) -> None:
        """Sync/bulk read and write; replies follow the order of the ID list."""
        by_id = {m.id: m for m in self._hearing(BROADCAST_ID, host_baud)}
        if inst == Instruction.SYNC_READ:
            for dxl_id in p[4:]:
                if (m := by_id.get(dxl_id)) is not None:
                    _heard(m, now)
                    _reply(out, m, inst, *self._read(m, p[:4]), level=1)
        elif inst == Instruction.SYNC_WRITE:
            addr, n = int.from_bytes(p[:2], "little"), int.from_bytes(p[2:4], "little")
            body, step = p[4:], 1 + n
            for off in range(0, len(body) - step + 1, step):
                if (m := by_id.get(body[off])) is not None:
                    _heard(m, now)
                    data = body[off + 1 : off + step]
                    if not self._check_write(m, addr, data):
                        self._apply_write(m, addr, data, now)
        else:
            off = 0
            while off + 5 <= len(p):
                m = by_id.get(p[off])
                n = int.from_bytes(p[off + 3 : off + 5], "little")
                if inst == Instruction.BULK_READ:
                    if m is not None:
                        _heard(m, now)
                        _reply(out, m, inst, *self._read(m, p[off + 1 : off + 5]), level=1)
                    off += 5
                    continue
                addr = int.from_bytes(p[off + 1 : off + 3], "little")
                data = p[off + 5 : off + 5 + n]
                if m is not None and len(data) == n:
                    _heard(m, now)
                    if not self._check_write(m, addr, data):
                        self._apply_write(m, addr, data, now)
                off += 5 + n

    def _check_write(self, m: _Motor, addr: int, data: bytes) -> int:
        """Validate a write as the motor would; returns an :class:`ErrorCode` (0 = accept)."""
        end = addr + len(data)
        if end > ct.TABLE_SIZE:
            return ErrorCode.ACCESS
        a = addr
        while a < end:
            reg = _OWNER[a]
            if reg is None:
                return ErrorCode.ACCESS
            if reg.address != a or reg.address + reg.size > end:
                return ErrorCode.DATA_LENGTH
            if not reg.writable or (reg.address < ct.EEPROM_END and m.torque):
                return ErrorCode.ACCESS
            value = reg.decode(data[a - addr : a - addr + reg.size])
            if reg.lo is not None and reg.hi is not None and not reg.lo <= value <= reg.hi:
                return ErrorCode.DATA_RANGE
            if reg.address in _GOALS and m.watchdog_error:
                return ErrorCode.DATA_RANGE
            if reg.name == "operating_mode" and value not in _VALID_MODES:
                return ErrorCode.DATA_RANGE
            if reg.name == "goal_current" and abs(value) > m.get(XM430["current_limit"]):
                return ErrorCode.DATA_LIMIT
            if reg.name == "torque_enable" and value and m.table[70]:
                return ErrorCode.RESULT_FAIL
            a += reg.size
        return ErrorCode.NONE

    def _apply_write(self, m: _Motor, addr: int, data: bytes, now: float) -> None:
        torque_was = m.torque
        m.table[addr : addr + len(data)] = data
        if m.torque and not torque_was:
            m.last_heard = now
            if m.table[11] in (
                OperatingMode.POSITION,
                OperatingMode.EXTENDED_POSITION,
                OperatingMode.CURRENT_BASED_POSITION,
            ):
                m.put(XM430["goal_position"], m.get(XM430["present_position"]))
        if addr <= 98 < addr + len(data):
            m.last_heard = now

    def _reboot(self, m: _Motor) -> None:
        fresh = ct.default_table(m.id)
        m.table[ct.EEPROM_END :] = fresh[ct.EEPROM_END :]
        m.registered = None
        m.clear_offset = 0

    def _factory_reset(self, m: _Motor, option: int) -> None:
        keep_id, keep_baud = m.id, m.table[8]
        m.table[:] = ct.default_table(1 if option == 0xFF else keep_id)
        if option == 0x02:
            m.table[8] = keep_baud
        m.registered = None
        m.clear_offset = 0


def _writes_goal_current(pkt: Packet) -> bool:
    """A sync write whose start address is Goal Current: the host's once-per-tick command."""
    params = pkt.params
    return (
        pkt.instruction == Instruction.SYNC_WRITE
        and len(params) >= 2
        and params[0] | (params[1] << 8) == XM430["goal_current"].address
    )


def _heard(m: _Motor, now: float) -> None:
    """An instruction that involves the motor: it feeds the bus watchdog."""
    m.last_heard = now
    m.stats["heard"] += 1


def _reply(
    out: list[tuple[_Motor, bytes]],
    m: _Motor,
    inst: int,
    error: int,
    data: bytes = b"",
    level: int = 2,
) -> None:
    """Queue a status packet unless Status Return Level (68) suppresses it (ping always answers)."""
    if m.table[68] >= level or inst == Instruction.PING:
        alert = HARDWARE_ALERT if m.table[70] else 0
        out.append((m, build_status(m.id, error | alert, data)))


def _sleep_until(t: float) -> None:
    """Sleep to ``t`` (perf_counter): coarse sleep, then a short spin for the last 0.2 ms."""
    while True:
        left = t - time.perf_counter()
        if left <= 0:
            return
        if left > 3e-4:
            time.sleep(left - 2e-4)


class EmulatorProcess:
    """A :class:`DynamixelEmulator` (with its default plant) served from a child process.

    Real motors do not share the host's interpreter; in a thread the emulator's Python work
    and the driver's are serialised by the GIL, which a benchmark would wrongly bill to the
    driver. Use the in-thread emulator where a test needs to reach into the motors.
    """

    def __init__(self, ids: tuple[int, ...] | list[int] = (1, 2, 3), *, baud: int = 4_000_000,
                 wire_model: bool = False, latency_ms: float = 0.0) -> None:
        self._args = [sys.executable, "-m", __name__, "--ids", ",".join(map(str, ids)),
                      "--baud", str(baud), "--latency-ms", str(latency_ms)]
        if wire_model:
            self._args.append("--wire-model")
        self._proc: subprocess.Popen[str] | None = None
        self.port = ""

    def start(self) -> EmulatorProcess:
        self._proc = subprocess.Popen(self._args, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      text=True)
        assert self._proc.stdout is not None
        self.port = self._proc.stdout.readline().strip()
        if not self.port:
            self.stop()
            raise RuntimeError("the emulator process did not start")
        return self

    def stop(self) -> None:
        if self._proc is None:
            return
        with contextlib.suppress(OSError):
            assert self._proc.stdin is not None
            self._proc.stdin.close()  # EOF is the child's signal to stop
        try:
            self._proc.wait(timeout=3.0)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        if self._proc.stdout is not None:
            self._proc.stdout.close()
        self._proc = None

    def __enter__(self) -> EmulatorProcess:
        return self.start()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop()


def main(argv: list[str] | None = None) -> None:
    """Serve an emulated bus until stdin closes; prints the pty path first."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--ids", default="1,2,3")
    parser.add_argument("--baud", type=int, default=4_000_000)
    parser.add_argument("--wire-model", action="store_true")
    parser.add_argument("--latency-ms", type=float, default=0.0)
    args = parser.parse_args(argv)
    ids = tuple(int(i) for i in args.ids.split(","))
    with DynamixelEmulator(ids, baud=args.baud, wire_model=args.wire_model,
                           latency_ms=args.latency_ms) as emu:
        print(emu.port, flush=True)
        sys.stdin.read()


if __name__ == "__main__":
    main()
