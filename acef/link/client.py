"""The leader PC's end of the link: the robot on the robot PC, as the loop's `Follower`.

`step` sends this tick's joint targets and reads whatever states have arrived, keeping the
newest; it never waits. `tcp_position` / `tcp_velocity` are that newest state's, and
`cue_gain` / `lost` say how far the loop may trust it (`acef.link.watchdog`). If the server
restarts or forgets the session, the follower says hello again by itself, without blocking
the loop; the robot then waits for the operator to re-align (`acef.link.engage`).
"""

from __future__ import annotations

import logging
import secrets
import time

import numpy as np
import zmq

from acef.errors import DeviceError, InputError
from acef.link.engage import FOLLOWING
from acef.link.messages import Message, MessageError, decode, encode
from acef.link.telemetry import Arrivals, RoundTrip, Samples
from acef.link.transport import check_address, drain, leader_socket, send, wait_readable
from acef.link.watchdog import RAMP_S, STALE_S, CueWatchdog
from acef.robots.spec import RobotSpec

log = logging.getLogger("acef.link")

CONNECT_TIMEOUT_S = 5.0
HELLO_EVERY_S = 0.1
ALIGN_REPORT_EVERY_S = 1.0


_NO_CONTACT = np.zeros(3)


class LinkFollower:
    def __init__(
        self,
        address: str,
        spec: RobotSpec,
        rate_hz: float,
        *,
        stale_s: float = STALE_S,
        ramp_s: float = RAMP_S,
        connect_timeout_s: float = CONNECT_TIMEOUT_S,
    ):
        self.address = check_address(address, "follower address")
        self.spec = spec
        self.dof = spec.dof
        self.dt = 1.0 / rate_hz
        self.connect_timeout_s = connect_timeout_s
        self.watchdog = CueWatchdog(stale_s, ramp_s, tick_s=self.dt)
        self.context = zmq.Context()
        self.socket = leader_socket(self.context, self.address)
        self.client = secrets.token_hex(4)
        self.states = Arrivals()
        self.round_trip = RoundTrip()
        self.age = Samples()  # one-way age of the state each tick used
        self.welcome: Message | None = None
        self.boot: str | None = None
        self.server_restarts = 0
        self.refused: dict[str, int] = {}
        self.rejected = 0  # messages from the server that did not decode
        self.sent = 0
        self.send_dropped = 0
        self.mode = "idle"  # the robot's, as last reported
        self.align_error = 0.0
        self.q = np.asarray(spec.home, float)
        self.contact = np.zeros(0)  # the robot's contact force, where it knows it
        self.contact_source = "not named by the robot server"  # its welcome's, once welcomed
        self.state_time = -np.inf  # our time of the newest state's stamp
        self._tcp = np.zeros(3)
        self._tcp_vel = np.zeros(3)
        self._good_time: float | None = None
        # The age of the good state the leader's torque was on with, from the state stamps
        # (not the watchdog's judgement): at the ticks that left the torque on, and really,
        # until the next tick's decision however long the leader was silent in between (the
        # watchdog judges only at ticks), with that silence: the leader's own stall.
        self.armed_age_at_tick = 0.0
        self.armed_age = 0.0
        self.armed_gap = 0.0
        self._armed_at: float | None = None
        self._grip = 0.0
        self._seq = {"cmd": 0, "hello": 0}
        self._handshaking = True
        self._hello_at = -np.inf
        self._align_report_at = 0.0

    # -------------------------------------------------------------------- lifecycle
    def connect(self) -> LinkFollower:
        """Say hello and wait (at most `connect_timeout_s`) for the welcome and first state;
        on failure the socket is closed (a ZeroMQ context left open blocks its collection)."""
        deadline = time.perf_counter() + self.connect_timeout_s
        try:
            while self.welcome is None or self.states.newest < 0:
                now = time.perf_counter()
                if now > deadline:
                    raise DeviceError(
                        f"no robot server answered at {self.address} within "
                        f"{self.connect_timeout_s:g} s: start `acef robot-server --robot "
                        f"{self.spec.name} --bind tcp://0.0.0.0:PORT` on the robot PC, and "
                        "check the address, the port and the firewall")
                self._say_hello(now)
                self.socket.poll(10)
                self._read(time.perf_counter(), on_refusal=self._refused_at_connect)
        except BaseException:
            self.close()
            raise
        return self

    def close(self) -> None:
        """Close the socket; safe to call twice."""
        if not self.socket.closed:
            self.socket.close(linger=0)
            self.context.term()

    @property
    def table_top_in_base(self) -> float | None:
        return None if self.welcome is None else self.welcome["table_top"]

    # ---------------------------------------------------------------- Follower API
    def set_gripper(self, closure: float) -> None:
        self._grip = float(closure)

    def set_hand(self, targets: np.ndarray) -> None:
        raise InputError("a dexterous hand does not travel over the link yet: run the glove "
                         "profile with the follower in this process (--follower sim)")

    def step(self, q_target: np.ndarray, qd_target: np.ndarray,
             qdd_target: np.ndarray | None = None) -> None:
        now = time.perf_counter()
        if self._handshaking:
            self._say_hello(now)
        else:
            qdd = qdd_target if qdd_target is not None else np.zeros(self.dof)
            seq = self._seq["cmd"]
            self._seq["cmd"] = seq + 1
            if send(self.socket, encode("cmd", seq, now, q=q_target, qd=qd_target, qdd=qdd,
                                        grip=self._grip)):
                self.sent += 1
            else:
                self.send_dropped += 1
        if self._armed_at is not None and self._good_time is not None \
                and now - self._good_time > self.armed_age:
            self.armed_age, self.armed_gap = now - self._good_time, now - self._armed_at
        self._read(now, on_refusal=self._refused_in_session)
        self.age.add(max(0.0, now - self.state_time))
        self.watchdog.update(now, self._good_time)
        self._armed_at = None if self.watchdog.lost else now
        if self._armed_at is not None and self._good_time is not None:
            self.armed_age_at_tick = max(self.armed_age_at_tick, now - self._good_time)
        if self.mode == "align" and now >= self._align_report_at:
            self._align_report_at = now + ALIGN_REPORT_EVERY_S
            log.warning("link: the robot waits for the leader to re-align (%.2f rad to go)",
                        self.align_error)

    def listen(self, seconds: float) -> None:
        """A sleep for a clock (`RateClock(sleep=link.listen)`) that reads the states arriving
        meanwhile, so their arrival times (the round trip, the clock offset) are not rounded up
        to the next tick (`acef bench link` measures so; the teleop loop's clock sleeps plainly,
        as waking for every state costs a loaded machine deadlines)."""
        deadline = time.perf_counter() + seconds
        while wait_readable(self.socket, deadline - time.perf_counter()):
            self._read(time.perf_counter(), on_refusal=self._refused_in_session)

    def tcp_position(self) -> np.ndarray:
        return self._tcp

    def tcp_velocity(self) -> np.ndarray:
        return self._tcp_vel

    def contact_force(self) -> np.ndarray:
        """The robot's contact-force estimate, as it came with the newest state (zero from a
        robot that sends none)."""
        return self.contact if self.contact.size == 3 else _NO_CONTACT

    def cue_gain(self) -> float:
        return self.watchdog.gain

    def lost(self) -> bool:
        return self.watchdog.lost

    def telemetry(self) -> dict:
        welcome = self.welcome
        return {
            "address": self.address, "robot_mode": self.mode, "boot": self.boot,
            "server_restarts": self.server_restarts,
            "rtt": self.round_trip.rtt.summary_ms(), "state_age": self.age.summary_ms(),
            "clock_offset_ms": self.round_trip.offset * 1e3,
            "states": self.states.summary(), "states_rejected": self.rejected,
            "commands": {"sent": self.sent, "dropped_at_send": self.send_dropped},
            "refused": dict(self.refused), "watchdog": self.watchdog.summary(),
            "armed_state_age": {"at_tick_worst_ms": self.armed_age_at_tick * 1e3,
                                "worst_ms": self.armed_age * 1e3,
                                "leader_gap_ms": self.armed_gap * 1e3},
            "server": None if welcome is None else {
                "dt": welcome["dt"], "dead_time_ms": welcome["dead_time_s"] * 1e3,
                "align_bound_rad": welcome["align_bound_rad"],
                "ramp_ms": welcome["ramp_s"] * 1e3,
                "rejected_at_connect": welcome["rejected"],
                "contact_source": self.contact_source},
        }

    # ------------------------------------------------------------------------ messages
    def _say_hello(self, now: float) -> None:
        if now - self._hello_at < HELLO_EVERY_S:
            return
        self._hello_at = now
        seq = self._seq["hello"]
        self._seq["hello"] = seq + 1
        send(self.socket, encode("hello", seq, now, robot=self.spec.name, client=self.client,
                                 rate_hz=1.0 / self.dt))

    def _read(self, now: float, on_refusal) -> None:
        newest: Message | None = None
        for frames in drain(self.socket):
            try:
                if len(frames) != 1:
                    raise MessageError("malformed", f"{len(frames)} frames, expected 1")
                msg = decode(frames[0])
            except MessageError as exc:
                self.rejected += 1
                log.debug("refused from the robot server: %s", exc)
                continue
            if msg.kind == "state":
                if msg["boot"] != self.boot:
                    continue  # from before a restart's welcome
                if self.states.offer(msg.seq):
                    if newest is not None:
                        self.states.superseded += 1
                    newest = msg
            elif msg.kind == "welcome":
                self._welcomed(msg, now)
                newest = None
            elif msg.kind == "refuse":
                self.refused[msg["code"]] = self.refused.get(msg["code"], 0) + 1
                on_refusal(msg)
        if newest is not None:
            self._use(newest, now)

    def _use(self, state: Message, now: float) -> None:
        try:
            q, tcp = state.vector("q", self.dof), state.vector("tcp", 3)
            tcp_vel = state.vector("tcp_vel", 3)
            state.vector("qd", self.dof)
        except MessageError:
            self.rejected += 1
            return
        if state["ack_seq"] >= 0:
            self.round_trip.add(state["ack_t"], state["dwell"], state.t, now)
        self.q, self._tcp, self._tcp_vel = q, tcp, tcp_vel
        self.contact = state.vector("contact")
        self.mode, self.align_error = state["mode"], state["align"]
        self.state_time = self.round_trip.local(state.t)
        if self.mode in FOLLOWING:
            self._good_time = self.state_time

    def _welcomed(self, msg: Message, now: float) -> None:
        spec = self.spec
        if msg["robot"] != spec.name or tuple(msg["joints"]) != spec.arm_joints:
            raise InputError(f"the robot server at {self.address} drives {msg['robot']!r} "
                             f"(joints {msg['joints']}); this leader is set up for "
                             f"{spec.name!r}: run it with --robot {msg['robot']}")
        if msg.vector("home", self.dof).tolist() != np.asarray(spec.home, float).tolist():
            raise InputError(f"the robot server's {spec.name} spec has another home pose "
                             f"than this machine's: use the same spec file on both")
        if self.boot is not None and msg["boot"] != self.boot:
            self.server_restarts += 1
            log.warning("link: the robot server restarted; session open again")
        self.round_trip.add(msg["ack_t"], msg["dwell"], msg.t, now)
        self.welcome, self.boot = msg, msg["boot"]
        self.contact_source = msg.fields.get("contact_source", self.contact_source)
        self.q = msg.vector("q", self.dof)
        self.states.restart()
        self._handshaking = False

    def _refused_at_connect(self, msg: Message) -> None:
        if msg["code"] != "no_session":
            raise DeviceError(f"the robot server at {self.address} refused: {msg['reason']}")

    def _refused_in_session(self, msg: Message) -> None:
        if msg["code"] == "no_session" and not self._handshaking:
            log.warning("link: the robot server does not know this session (restarted?); "
                        "saying hello again")
            self._handshaking = True
            self._hello_at = -np.inf
        elif msg["code"] != "no_session":
            raise DeviceError(f"the robot server at {self.address} refused: {msg['reason']}")
