"""A UR e-Series controller on acef's MuJoCo model of the UR5e: its RTDE output stream for the
real `ur_rtde.RTDEReceiveInterface`, and its servoJ control behind an API-level stand-in.

RTDE (UR's Real-Time Data Exchange, TCP 30004; read from UR's protocol description and the
client's requests): packets are `size (u16) | type (u8) | payload`, big-endian. The client asks
for the protocol version ('V' → accepted), the controller version ('v' → major, minor, bugfix,
build), sets up an output recipe ('O': frequency as a double, then comma-separated names →
recipe id and comma-separated types), starts ('S') and then receives data packages ('U': recipe
id, then the values in recipe order). ur_rtde ends its name list with a comma: the empty name
after it gets no type (answering NOT_FOUND for it crashes the client).

The control side of ur_rtde uploads a URScript and talks to it through RTDE input registers;
that script is not emulated. `RTDEControlStandIn` has the methods of `RTDEControlInterface`
that acef uses, with its semantics: `servoJ(q, speed, acceleration, time, lookahead, gain)`
moves the arm to q over `time` (a step faster than the joint speed limit is a protective stop,
as is a contact force over the safety limit), `initPeriod`/`waitPeriod` pace a loop, and
`setWatchdog(f)` stops the control script when no command or kick came for 1/f s.
`actual_TCP_force` is the contact force acting on the tool (base axes, low-passed as the
flange sensor's filter does, plus seeded noise), the sign UR documents (`acef.followers.ur`).

ur_rtde's calls hold the GIL while they wait for their server: the emulator must run in
another process (`acef.emulators.process.EmulatorProcess`), and the stand-in calls it
there.
"""

from __future__ import annotations

import contextlib
import datetime
import math
import socket
import struct
import threading
import time
from types import TracebackType

import numpy as np

from acef.emulators.arm_plant import ArmPlant, StiffServo
from acef.emulators.process import EmulatorProcess, read_exactly
from acef.robots.registry import get_spec
from acef.robots.scene import TableLayout
from acef.robots.spec import RobotSpec
from acef.sim.contact import ContactForce

RTDE_PORT = 30004
CONTROLLER_VERSION = (5, 15, 0, 0)  # e-Series (major > 3): ur_rtde streams at 500 Hz
RUNNING = 7  # robot_mode
NORMAL, PROTECTIVE_STOP, ROBOT_EMERGENCY_STOP = 1, 3, 7  # safety_mode
STOPPED, PLAYING = 1, 2  # runtime_state
STATUS_BITS = {NORMAL: 1 << 0, PROTECTIVE_STOP: 1 << 2, ROBOT_EMERGENCY_STOP: 1 << 6}
FORMATS = {"DOUBLE": ">d", "VECTOR6D": ">6d", "INT32": ">i", "UINT32": ">I"}
FORCE_FILTER_S = 0.01


class UREmulator:
    """A UR5e controller: the RTDE output stream on `host`:30004, servoJ through `call`."""

    def __init__(self, spec: RobotSpec | str = "ur5e", host: str = "127.0.0.1",
                 port: int = RTDE_PORT, *, layout: TableLayout | None = None,
                 max_joint_speed: float = math.pi, force_limit: float = 150.0,
                 force_noise: float = 0.2, seed: int = 0):
        self.spec = get_spec(spec) if isinstance(spec, str) else spec
        self.plant = ArmPlant(self.spec, layout)
        self.servo = StiffServo(self.plant.q)
        self.plant.law = self.servo
        self.plant.after_step = self._watch
        self.contact = ContactForce(self.plant.model)
        self.max_joint_speed = max_joint_speed
        self.force_limit = force_limit
        self.force_noise = force_noise
        self.rng = np.random.default_rng(seed)
        self.force = np.zeros(3)
        self.safety_mode = NORMAL
        self.program_running = True
        self.watchdog_s: float | None = None
        self.last_input = time.perf_counter()
        self.servo_commands = 0
        self.nonfinite_commands = 0
        self.stop_reason = ""
        self._recording: list[tuple[float, ...]] | None = None
        self.host = host
        self._server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._server.bind((host, port))
        self._server.listen(4)
        self._server.settimeout(0.1)
        self.port = self._server.getsockname()[1]
        self._clients: set[socket.socket] = set()
        self._running = False
        self._link_up = True
        self._step = 0
        self._streams: list[tuple[socket.socket, list[str], int]] = []
        self._lock = threading.Lock()

    # ------------------------------------------------------------------- lifecycle
    def address(self) -> dict:
        return {"host": self.host, "port": self.port}

    def start(self) -> UREmulator:
        self._running = True
        self.plant.start()
        threading.Thread(target=self._accept, daemon=True, name="rtde-accept").start()
        return self

    def close(self) -> None:
        self._running = False
        self.drop_link()
        self._server.close()
        self.plant.close()

    def __enter__(self) -> UREmulator:
        return self.start()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    # ------------------------------------------------------------- the control side
    def servo_j(self, q: list[float], duration: float) -> bool:
        """servoJ: reach q over `duration` (s); False when the robot does not take it."""
        with self.plant.lock:
            self.last_input = time.perf_counter()
            target = np.asarray(q, dtype=float)
            if not self._link_up:  # the control side rides RTDE too
                return False
            if not np.all(np.isfinite(target)):
                self.nonfinite_commands += 1
                return False
            if not self.program_running or self.safety_mode != NORMAL:
                return False
            if np.any(np.abs(target - self.servo.target) > self.max_joint_speed * duration):
                self._stop(PROTECTIVE_STOP, "a servoJ step faster than the joint speed limit")
                return False
            self.servo.command(target, duration)
            self.servo_commands += 1
            return True

    def servo_stop(self) -> bool:
        with self.plant.lock:
            self.servo.hold(self.plant.q)
            return True

    def set_watchdog(self, min_frequency: float) -> bool:
        with self.plant.lock:
            self.watchdog_s = 1.0 / min_frequency
            self.last_input = time.perf_counter()
            return True

    def kick_watchdog(self) -> bool:
        with self.plant.lock:
            if self._link_up:
                self.last_input = time.perf_counter()
            return self._link_up

    def stop_script(self) -> None:
        with self.plant.lock:
            self.program_running = False
            self.stop_reason = self.stop_reason or "stopScript"
            self.servo.hold(self.plant.q)

    def is_program_running(self) -> bool:
        return self.program_running

    def link_up(self) -> bool:
        return self._link_up

    def protective_stop(self) -> None:
        """A protective stop, as the safety system would trigger it (fault injection)."""
        with self.plant.lock:
            self._stop(PROTECTIVE_STOP, "injected")

    def emergency_stop(self) -> None:
        with self.plant.lock:
            self._stop(ROBOT_EMERGENCY_STOP, "injected")

    def _stop(self, mode: int, why: str) -> None:
        self.safety_mode = mode
        self.program_running = False
        self.stop_reason = why
        self.servo.hold(self.plant.q)

    # ---------------------------------------------------------------- the robot
    def _watch(self, plant: ArmPlant) -> None:
        true = self.contact.on_robot(plant.data)
        self.force += (plant.dt / (plant.dt + FORCE_FILTER_S)) * (true - self.force)
        if self._recording is not None:
            self._recording.append((time.perf_counter(), *true))
        if self.safety_mode == NORMAL and float(np.sqrt(self.force @ self.force)) > \
                self.force_limit:
            self._stop(PROTECTIVE_STOP, "the TCP force exceeded the safety limit")
        if (self.program_running and self.watchdog_s is not None
                and time.perf_counter() - self.last_input > self.watchdog_s):
            self.program_running = False
            self.stop_reason = "watchdog: no command for 1/min_frequency s"
            self.servo.hold(plant.q)
        self._step += 1
        for stream in list(self._streams):
            client, names, every = stream
            if self._step % every == 0:
                try:
                    client.sendall(self._package(names))
                except OSError:
                    self._streams.remove(stream)

    def _values(self) -> dict[str, object]:
        p = self.plant
        wrench = np.concatenate([self.force + self.rng.normal(0, self.force_noise, 3),
                                 np.zeros(3)])
        return {
            "timestamp": p.time, "actual_q": p.q, "actual_qd": p.qd, "target_q": self.servo.target,
            "actual_TCP_force": wrench, "robot_mode": RUNNING, "safety_mode": self.safety_mode,
            "runtime_state": PLAYING if self.program_running else STOPPED,
            "safety_status_bits": STATUS_BITS.get(self.safety_mode, 0),
            "robot_status_bits": 0b11 if self.program_running else 0b01,
        }

    def _package(self, names: list[str]) -> bytes:
        values = self._values()
        payload = b"\x01" + b"".join(struct.pack(FORMATS[TYPES[n]], *np.atleast_1d(values[n]))
                                     for n in names)
        return struct.pack(">HB", len(payload) + 3, ord("U")) + payload

    # ------------------------------------------------------------------ ground truth
    def record(self) -> None:
        with self.plant.lock:
            self._recording = []

    def recorded(self) -> np.ndarray:
        """(N, 4): wall-clock time and the true contact force on the robot (N, base frame)."""
        with self.plant.lock:
            return np.array(self._recording or [], dtype=float).reshape(-1, 4)

    def status(self) -> dict:
        with self.plant.lock:
            return {"q": self.plant.q, "safety_mode": self.safety_mode,
                    "program_running": self.program_running,
                    "servo_commands": self.servo_commands,
                    "nonfinite_commands": self.nonfinite_commands,
                    "stop_reason": self.stop_reason, "skipped_s": self.plant.skipped_s}

    def drop_link(self) -> None:
        """Close every RTDE connection and refuse new ones."""
        self._link_up = False
        with self.plant.lock:
            self._streams.clear()
        for client in list(self._clients):
            with contextlib.suppress(OSError):
                client.shutdown(socket.SHUT_RDWR)
            client.close()
        self._clients.clear()

    # -------------------------------------------------------------------- RTDE
    def _accept(self) -> None:
        while self._running:
            try:
                client, _ = self._server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            if not self._link_up:
                client.close()
                continue
            client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._clients.add(client)
            threading.Thread(target=self._serve, args=(client,), daemon=True).start()

    def _serve(self, client: socket.socket) -> None:
        names: list[str] = []
        every = 1
        with contextlib.suppress(OSError):
            while self._running:
                header = read_exactly(client, 3)
                if header is None:
                    break
                size, kind = struct.unpack(">HB", header)
                body = read_exactly(client, size - 3) or b""
                reply = b""
                if kind == ord("V"):
                    reply = b"\x01"
                elif kind == ord("v"):
                    reply = struct.pack(">IIII", *CONTROLLER_VERSION)
                elif kind == ord("O"):
                    frequency = struct.unpack(">d", body[:8])[0]
                    names = [n for n in body[8:].decode().split(",") if n]
                    every = max(1, round(1.0 / (frequency * self.plant.dt)))
                    reply = b"\x01" + ",".join(TYPES.get(n, "NOT_FOUND") for n in names).encode()
                elif kind == ord("S"):
                    reply = b"\x01"
                    with self.plant.lock:
                        self._streams.append((client, [n for n in names if n in TYPES], every))
                elif kind == ord("P"):
                    reply = b"\x01"
                    with self.plant.lock:
                        self._streams[:] = [s for s in self._streams if s[0] is not client]
                else:
                    continue
                with self.plant.lock:
                    client.sendall(struct.pack(">HB", len(reply) + 3, kind) + reply)
        with self.plant.lock:
            self._streams[:] = [s for s in self._streams if s[0] is not client]
        self._clients.discard(client)
        client.close()


TYPES = {"timestamp": "DOUBLE", "actual_q": "VECTOR6D", "actual_qd": "VECTOR6D",
         "target_q": "VECTOR6D", "actual_TCP_force": "VECTOR6D", "robot_mode": "INT32",
         "safety_mode": "INT32", "runtime_state": "UINT32", "safety_status_bits": "UINT32",
         "robot_status_bits": "UINT32"}


class RTDEControlStandIn:
    """The part of `rtde_control.RTDEControlInterface` acef uses, on a `UREmulator` in its
    process: same names, arguments and return values (checked against the real class in the
    tests), the emulator's robot behind them."""

    def __init__(self, emulator: EmulatorProcess, frequency: float = 500.0):
        self.emulator = emulator
        self.period = 1.0 / frequency
        self._connected = True

    def isConnected(self) -> bool:  # noqa: N802
        return self._connected and self.emulator.process.is_alive() and bool(
            self.emulator.call("link_up"))

    def servoJ(self, q: list[float], speed: float, acceleration: float, time: float,  # noqa: N802
               lookahead_time: float, gain: float) -> bool:
        return bool(self.emulator.call("servo_j", list(q), time))

    def servoStop(self, a: float = 10.0) -> bool:  # noqa: N802
        return bool(self.emulator.call("servo_stop"))

    def setWatchdog(self, min_frequency: float = 10.0) -> bool:  # noqa: N802
        return bool(self.emulator.call("set_watchdog", min_frequency))

    def kickWatchdog(self) -> bool:  # noqa: N802
        return bool(self.emulator.call("kick_watchdog"))

    def initPeriod(self) -> datetime.timedelta:  # noqa: N802
        return datetime.timedelta(seconds=time.perf_counter())

    def waitPeriod(self, t_cycle_start: datetime.timedelta) -> None:  # noqa: N802
        end = t_cycle_start.total_seconds() + self.period
        time.sleep(max(0.0, end - time.perf_counter()))

    def isProgramRunning(self) -> bool:  # noqa: N802
        return bool(self.emulator.call("is_program_running"))

    def stopScript(self) -> None:  # noqa: N802
        self.emulator.call("stop_script")

    def disconnect(self) -> None:
        self._connected = False
