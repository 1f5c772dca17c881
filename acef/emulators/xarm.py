"""An xArm controller emulated on acef's MuJoCo model of the arm, for the unmodified
`xarm-python-sdk` to talk to over real sockets.

The wire format, read from the SDK's source (xarm/core/wrapper/uxbus_cmd_tcp.py,
xarm/core/comm/base.py, xarm/x3/base.py):

- Commands on TCP (502 on a controller): a request is a 7-byte header — transaction id (u16),
  protocol id (u16: 2, or 3 once the SDK keeps a heartbeat), length (u16, register + payload)
  and register (u8) — then the payload; the reply repeats the header with length + 1 and puts
  a status byte before its data (0x40 an error is active, 0x20 a warning, 0x10 not ready to
  move, 0x08 invalid command). Header fields are big-endian, payload floats little-endian.
- The real-time report on TCP 30003: 87-byte frames — size (u32), state | mode << 4 (u8), command
  count (u16), 7 joint angles (rad), TCP pose (mm, rad), 7 estimated joint torques (N·m).

Behind the protocol, the controller's semantics as its manual and SDK describe them: motors
off at power-up (state 4); `motion_enable`, `set_mode`, then `set_state(0)` to move, the mode
taking effect at `set_state(0)`; in servo mode (1) only the latest `set_servo_angle_j` target
counts, followed by a stiff joint servo; errors stop the arm (state 4) and latch until
`clean_error`: joint limit (23), speed over the limit (24, a target step faster than
`max_joint_speed`), feedback speed (30) and collision (31, external joint torque over
`collision_torque` sustained over ~50 ms). `raise_error(code)` injects any code,
`drop_link()` cuts every connection, `push(force)` is a hand pushing the TCP with a known
force (for the contact estimate's checks: not contact, so collision detection ignores it).
The estimated joint torques are the torques the servo applied, low-passed as a drive's
estimate is, plus seeded noise.

The control port is configurable (502 needs root; see `acef.followers.xarm.sdk_control_port`),
the report port keeps 30003, which the SDK's report parser recognises; bind a loopback address
of your own (127.0.0.x) to run several emulators side by side.
"""

from __future__ import annotations

import contextlib
import math
import socket
import struct
import threading
import time
from types import TracebackType

import numpy as np

from acef.emulators.arm_plant import ArmPlant, StiffServo
from acef.emulators.process import read_exactly
from acef.robots.registry import get_spec
from acef.robots.scene import TableLayout
from acef.robots.spec import RobotSpec
from acef.sim.contact import ContactForce

REPORT_PORT = 30003
REPORT_SIZE = 87
ARM_TYPE = {6: 6, 7: 7}  # XCONF.Robot.Type.XARM6_X4 / XARM7_X4: the joint ranges of acef's models
FIRMWARE = "v2.5.0"

# Registers (XCONF.UxbusReg) the emulator answers.
GET_VERSION, GET_ROBOT_SN = 1, 2
MOTION_EN, SET_STATE, GET_STATE, GET_CMDNUM, GET_ERROR = 11, 12, 13, 14, 15
CLEAN_ERR, CLEAN_WAR, SET_MODE = 16, 17, 19
MOVE_SERVOJ, GET_TCP_POSE, GET_JOINT_POS, GET_JOINT_TAU = 29, 41, 42, 55

ERR_STATUS, WARN_STATUS, NOT_READY, INVALID = 0x40, 0x20, 0x10, 0x08

# Controller codes (the SDK's ControllerErrorCodeMap / ControllerWarnCodeMap).
JOINT_LIMIT, OVER_SPEED, FEEDBACK_SPEED, COLLISION = 23, 24, 30, 31
PARAMETER_WARNING = 12

MOVING, READY, PAUSED, STOPPED = 1, 2, 3, 4
SERVO_MODE = 1
MAX_SERVO_HZ = 250.0
MAX_INTERPOLATION_S = 0.05  # a late command is reached within this, not spread over the gap
TORQUE_FILTER_S = 0.01  # the drives' torque estimate is low-passed (current sensing, filter)
COLLISION_FILTER_S = 0.05  # collision detection looks at a sustained excess, not an impact


class XArmEmulator:
    """An xArm 6 or 7 controller on `host`: commands on `control_port` (0: any free port),
    the real-time report on `report_port` at `report_hz`."""

    def __init__(
        self,
        spec: RobotSpec | str,
        host: str = "127.0.0.1",
        control_port: int = 0,
        report_port: int = REPORT_PORT,
        *,
        report_hz: float = 100.0,
        layout: TableLayout | None = None,
        q0: np.ndarray | None = None,
        max_joint_speed: float = math.pi,
        collision_torque: np.ndarray | float | None = None,
        torque_noise: float = 0.02,
        seed: int = 0,
    ):
        self.spec = get_spec(spec) if isinstance(spec, str) else spec
        if self.spec.dof not in ARM_TYPE:
            raise ValueError(f"an xArm has 6 or 7 joints; {self.spec.name} has {self.spec.dof}")
        self.plant = ArmPlant(self.spec, layout, q0)
        self.servo = StiffServo(self.plant.q)
        self.plant.law = self.servo
        self.plant.after_step = self._watch
        self._torque = self.plant.gravity()  # the drives hold the arm up from the start
        self._external = np.zeros(self.spec.dof)  # what collision detection sees, as filtered
        self.max_joint_speed = max_joint_speed
        limits = self.plant.index.torque_limits
        self.collision_torque = (0.25 * limits if collision_torque is None
                                 else np.broadcast_to(collision_torque, limits.shape).copy())
        # the constraint torque holds the joints' dry friction too: trip beyond it
        self._collision_trip = self.collision_torque + self.plant.model.dof_frictionloss[
            self.plant.index.dof]
        self.torque_noise = torque_noise
        self.rng = np.random.default_rng(seed)
        self.report_hz = report_hz
        # frames come from the servo loop every `_report_every` physics steps (as a
        # controller's real-time loop produces them), whatever the host's scheduling
        self._report_every = max(1, round(1.0 / (report_hz * self.plant.dt)))
        self._steps = 0
        self._frame: bytes | None = None
        self._frame_seq = 0
        self._frame_ready = threading.Condition()
        self._contact = ContactForce(self.plant.model)
        self._push = np.zeros(3)
        self._tcp_body = int(self.plant.model.site_bodyid[self.plant.index.tcp_site])
        self._recording: list[tuple[float, ...]] | None = None
        self.host = host
        # controller state, guarded by plant.lock
        self.enabled = False
        self.state = STOPPED
        self.mode = 0
        self.pending_mode = 0
        self.error_code = 0
        self.warn_code = 0
        self.cmd_num = 0
        self.servo_commands = 0
        self.rejected_commands = 0
        self.nonfinite_commands = 0
        self._last_target_time: float | None = None
        self._clients: set[socket.socket] = set()
        self._clients_lock = threading.Lock()
        self._servers = [self._listen(host, control_port), self._listen(host, report_port)]
        self.control_port = self._servers[0].getsockname()[1]
        self.report_port = self._servers[1].getsockname()[1]
        self._running = False
        self._link_up = threading.Event()
        self._link_up.set()
        self._threads: list[threading.Thread] = []

    # ------------------------------------------------------------------- lifecycle
    @staticmethod
    def _listen(host: str, port: int) -> socket.socket:
        server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        server.bind((host, port))
        server.listen(4)
        server.settimeout(0.1)
        return server

    def start(self) -> XArmEmulator:
        self._running = True
        self.plant.start()
        for server, handler in zip(self._servers, (self._serve_commands, self._serve_reports),
                                   strict=True):
            thread = threading.Thread(target=self._accept, args=(server, handler), daemon=True,
                                      name=f"xarm-emulator-{server.getsockname()[1]}")
            thread.start()
            self._threads.append(thread)
        return self

    def address(self) -> dict:
        return {"host": self.host, "control_port": self.control_port,
                "report_port": self.report_port}

    def close(self) -> None:
        self._running = False
        self._disconnect_all()
        for thread in self._threads:
            thread.join(timeout=2.0)
        for server in self._servers:
            server.close()
        self.plant.close()

    def __enter__(self) -> XArmEmulator:
        return self.start()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    # ---------------------------------------------------------------- ground truth
    def record(self) -> None:
        """From now on, log the true contact force on the robot at every physics step."""
        with self.plant.lock:
            self._recording = []

    def recorded(self) -> np.ndarray:
        """(N, 4): wall-clock time (`time.perf_counter`, shared by processes) and the true
        contact force on the robot (N, base frame) since `record`."""
        with self.plant.lock:
            rows = list(self._recording or [])
        return np.array(rows, dtype=float).reshape(-1, 4)

    def push(self, force: list[float]) -> None:
        """From the next physics step on, `force` (N, base axes; zeros: let go) acts on the
        robot at its TCP, as a hand pressing on the tool would."""
        with self.plant.lock:
            self._push = np.asarray(force, dtype=float).reshape(3)

    def status(self) -> dict:
        """The controller's state and counters, for tests and benchmarks."""
        with self.plant.lock:
            return {"q": self.plant.q, "state": self.state, "mode": self.mode,
                    "enabled": self.enabled, "error_code": self.error_code,
                    "warn_code": self.warn_code, "servo_commands": self.servo_commands,
                    "rejected_commands": self.rejected_commands,
                    "nonfinite_commands": self.nonfinite_commands,
                    "skipped_s": self.plant.skipped_s, "sim_time": self.plant.time,
                    "external_torque": self.plant.external_torque(),
                    "contact_force": self._contact.on_robot(self.plant.data)}

    # -------------------------------------------------------------------- faults
    def raise_error(self, code: int) -> None:
        """A controller error, as if the controller had detected it: the arm stops."""
        with self.plant.lock:
            self._fault(code)

    def raise_warning(self, code: int) -> None:
        with self.plant.lock:
            self.warn_code = code

    def drop_link(self, seconds: float | None = None) -> None:
        """Cut every connection and refuse new ones (for `seconds`, None: until
        `restore_link`). The servo holds its last target: mode 1 has nothing newer."""
        self._link_up.clear()
        self._disconnect_all()
        if seconds is not None:
            threading.Timer(seconds, self._link_up.set).start()

    def restore_link(self) -> None:
        self._link_up.set()

    def _disconnect_all(self) -> None:
        with self._clients_lock:
            for client in self._clients:
                with contextlib.suppress(OSError):
                    client.shutdown(socket.SHUT_RDWR)
                client.close()
            self._clients.clear()

    # ------------------------------------------------------------- controller state
    def _fault(self, code: int) -> None:
        if self.error_code == 0:
            self.error_code = code
        self.state = STOPPED
        self.servo.hold(self.plant.q)

    def _watch(self, plant: ArmPlant) -> None:
        """After each physics step: the torque estimate, and what the controller's monitors
        would trip on."""
        self._torque += (plant.dt / (plant.dt + TORQUE_FILTER_S)) * (plant.tau - self._torque)
        self._external += (plant.dt / (plant.dt + COLLISION_FILTER_S)) * (
            plant.external_torque() - self._external)
        lever = plant.data.site_xpos[plant.index.tcp_site] - plant.data.xipos[self._tcp_body]
        plant.data.xfrc_applied[self._tcp_body] = [*self._push, *np.cross(lever, self._push)]
        self._steps += 1
        if self._steps % self._report_every == 0:
            self._publish(self.report_frame())
        if self._recording is not None:
            self._recording.append((time.perf_counter(), *self._contact.on_robot(plant.data)))
        if self.state == STOPPED or not self.enabled:
            return
        if np.any(np.abs(self._external) > self._collision_trip):
            self._fault(COLLISION)
        elif np.any(np.abs(plant.data.qvel[plant.index.dof]) > 1.2 * self.max_joint_speed):
            self._fault(FEEDBACK_SPEED)

    def _status(self) -> int:
        status = 0
        if self.error_code:
            status |= ERR_STATUS
        if self.warn_code:
            status |= WARN_STATUS
        if not self.enabled or self.state >= STOPPED:
            status |= NOT_READY
        return status

    def _reported_state(self) -> int:
        if self.state != READY:
            return self.state
        moving = np.any(np.abs(self.plant.qd) > 1e-3) or np.any(
            np.abs(self.servo.target - self.plant.q) > 1e-3)
        return MOVING if moving else READY

    def _servo_j(self, values: tuple[float, ...]) -> None:
        dof = self.spec.dof
        target = np.asarray(values[:dof], dtype=float)
        if not np.all(np.isfinite(target)):
            self.nonfinite_commands += 1
            self.warn_code = PARAMETER_WARNING
            return
        if self.error_code or self.state != READY or self.mode != SERVO_MODE:
            self.rejected_commands += 1
            return
        tolerance = math.radians(0.1)
        if np.any(target < self.plant.lower - tolerance) or np.any(
                target > self.plant.upper + tolerance):
            self._fault(JOINT_LIMIT)
            return
        now = time.perf_counter()
        since = max(now - self._last_target_time, 1.0 / MAX_SERVO_HZ) if (
            self._last_target_time is not None) else 1.0 / MAX_SERVO_HZ
        if np.any(np.abs(target - self.servo.target) > self.max_joint_speed * since):
            self._fault(OVER_SPEED)
            return
        self.servo.command(target, min(since, MAX_INTERPOLATION_S))
        self._last_target_time = now
        self.servo_commands += 1
        self.cmd_num = 0  # servo targets replace each other: nothing queues

    def _set_state(self, value: int) -> None:
        if value == 0:
            if self.error_code or not self.enabled:
                return
            self.mode = self.pending_mode
            self.state = READY
            self.servo.hold(self.plant.q)
            self._last_target_time = None
        elif value in (PAUSED, STOPPED):
            self.state = value
            self.servo.hold(self.plant.q)

    def _execute(self, register: int, payload: bytes) -> tuple[bytes, bool]:
        """One command under the plant's lock: (reply data, valid)."""
        dof = self.spec.dof
        if register == GET_VERSION:
            version = f"{dof},{ARM_TYPE[dof]},XI1300ACEF,XC1300ACEF,{FIRMWARE}"
            return version.encode().ljust(40, b"\0"), True
        if register == GET_ROBOT_SN:
            return b"XI1300ACEF".ljust(20, b"\0") + b"XC1300ACEF".ljust(20, b"\0"), True
        if register == MOTION_EN:
            enable = bool(payload[1]) if len(payload) > 1 else True
            self.enabled = enable
            if not enable:
                self.state = STOPPED
            self.servo.hold(self.plant.q)
            return b"", True
        if register == SET_STATE:
            self._set_state(payload[0])
            return b"", True
        if register == GET_STATE:
            return bytes([self._reported_state()]), True
        if register == GET_CMDNUM:
            return struct.pack(">H", self.cmd_num), True
        if register == GET_ERROR:
            return bytes([self.error_code, self.warn_code]), True
        if register == CLEAN_ERR:
            self.error_code = 0
            return b"", True
        if register == CLEAN_WAR:
            self.warn_code = 0
            return b"", True
        if register == SET_MODE:
            self.pending_mode = payload[0]
            return b"", True
        if register == MOVE_SERVOJ:
            self._servo_j(struct.unpack("<10f", payload[:40]))
            return b"", True
        if register == GET_JOINT_POS:
            count = (payload[0] & 0x0F) if payload else 1
            columns = [self.plant.q, self.plant.qd, self._torques()][:max(count, 1)]
            return b"".join(_floats7(c) for c in columns), True
        if register == GET_TCP_POSE:
            return struct.pack("<6f", *self._pose()), True
        if register == GET_JOINT_TAU:
            return _floats7(self._torques()), True
        return b"", False

    def _torques(self) -> np.ndarray:
        return self._torque + self.rng.normal(0.0, self.torque_noise, self.spec.dof)

    def _pose(self) -> list[float]:
        x, y, z = self.plant.tcp_position() * 1000.0
        r = self.plant.tcp_rotation()
        roll = math.atan2(r[2, 1], r[2, 2])
        pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
        yaw = math.atan2(r[1, 0], r[0, 0])
        return [x, y, z, roll, pitch, yaw]

    def report_frame(self) -> bytes:
        """One 30003 real-time report frame of the current state."""
        with self.plant.lock:
            head = struct.pack(">IBH", REPORT_SIZE,
                               (self._reported_state() & 0x0F) | (self.mode << 4), self.cmd_num)
            return (head + _floats7(self.plant.q) + struct.pack("<6f", *self._pose())
                    + _floats7(self._torques()))

    # ----------------------------------------------------------------- networking
    def _accept(self, server: socket.socket, handler) -> None:
        while self._running:
            try:
                client, _ = server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            if not self._link_up.is_set():
                client.close()
                continue
            client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            with self._clients_lock:
                self._clients.add(client)
            threading.Thread(target=self._handle, args=(client, handler), daemon=True).start()

    def _handle(self, client: socket.socket, handler) -> None:
        with contextlib.suppress(OSError):
            handler(client)
        with self._clients_lock:
            self._clients.discard(client)
        with contextlib.suppress(OSError):
            client.close()

    def _serve_commands(self, client: socket.socket) -> None:
        client.settimeout(None)
        while self._running:
            header = read_exactly(client, 6)
            if header is None:
                return
            transaction, protocol, length = struct.unpack(">HHH", header)
            body = read_exactly(client, length)
            if body is None:
                return
            if protocol not in (2, 3) or length < 1:
                continue  # the SDK's heartbeat (protocol 1) and anything else: no reply
            register, payload = body[0], body[1:]
            with self.plant.lock:
                data, valid = self._execute(register, payload)
                status = self._status() | (0 if valid else INVALID)
            reply = struct.pack(">HHHBB", transaction, protocol, len(data) + 2, register, status)
            client.sendall(reply + data)

    def _publish(self, frame: bytes) -> None:
        with self._frame_ready:
            self._frame = frame
            self._frame_seq += 1
            self._frame_ready.notify_all()

    def _serve_reports(self, client: socket.socket) -> None:
        sent = self._frame_seq
        while self._running:
            with self._frame_ready:
                self._frame_ready.wait(timeout=0.5)  # notified once per frame
                if self._frame_seq == sent:
                    continue
                frame, sent = self._frame, self._frame_seq
            if frame is not None and self._running:
                client.sendall(frame)


def _floats7(values: np.ndarray) -> bytes:
    padded = np.zeros(7)
    padded[: len(values)] = values
    return struct.pack("<7f", *padded)
