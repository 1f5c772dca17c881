"""The robot PC's end of the link: one robot backend, one leader at a time, one step a period.

Each control period the server reads every message that has arrived, keeps the leader's
newest command (older, repeated and superseded ones are counted and dropped), lets
`Engagement` decide the target (follow, or hold when commands stopped for the dead time, then
align and ramp), steps the backend, and sends the state back to the leader. It never waits
for the network: a silent leader costs it nothing, a flood costs it one bounded read.

A leader opens a session with `hello` and gets the robot's spec, limits, home and current
joints in `welcome`, and where the backend's contact estimate comes from (`contact_source`,
where the backend names one; the estimate itself travels in every `state`); a version,
robot or busy mismatch is refused with the reason. Anything
that does not decode is refused and counted (`rejected`), and the server keeps serving. A
second leader is refused while the first one's commands are fresh; once they have stopped
(the robot holds) a new leader may take over, and must align like any other.
"""

from __future__ import annotations

import logging
import secrets
import time

import numpy as np
import zmq

from acef.link.backend import RobotBackend
from acef.link.engage import FOLLOWING, EngageConfig, Engagement
from acef.link.messages import REASONS, Message, MessageError, decode, encode
from acef.link.telemetry import Arrivals
from acef.link.transport import drain, robot_socket, send, wait_readable
from acef.teleop.clock import RateClock

log = logging.getLogger("acef.link")

REFUSE_EVERY_S = 0.1  # one refusal per peer and reason this often: junk is not answered in bulk


class RobotServer:
    def __init__(self, backend: RobotBackend, bind: str, config: EngageConfig | None = None):
        self.backend = backend
        self.config = config or EngageConfig()
        self.spec = backend.spec
        self.dof = self.spec.dof
        self.address = bind
        self.context = zmq.Context()
        try:
            self.socket = robot_socket(self.context, bind)
        except BaseException:
            self.context.term()
            raise
        self.boot = secrets.token_hex(4)  # a restarted server is another boot
        self.lower, self.upper = backend.joint_limits()
        source = getattr(backend, "contact_source", None)  # optional on a backend
        self._source = {} if source is None else {"contact_source": str(source)}
        self.engagement = Engagement(backend.q, self.lower, self.upper, self.config)
        self.session: bytes | None = None  # the leader's routing id
        self.client = ""
        self.sessions = 0
        self.arrivals = Arrivals()
        self.rejected = dict.fromkeys((*REASONS, "no_session", "busy", "robot"), 0)
        self.steps = 0
        self._seq = {"state": 0, "welcome": 0, "refuse": 0}
        self._newest: tuple[Message, float] | None = None  # this read's newest command
        self._acked = (-1, 0.0, 0.0)  # newest applied command: seq, its stamp, its arrival
        self._grip = 0.0
        self._refused_at: dict[tuple[bytes, str], float] = {}
        self._empty = np.zeros(0)

    # ---------------------------------------------------------------------- one period
    def step(self) -> None:
        self._take_in()
        now = time.perf_counter()
        if self._newest is not None:
            msg, arrived = self._newest
            self._newest = None
            self.engagement.command(msg.vector("q", self.dof), msg.vector("qd", self.dof),
                                    msg.vector("qdd", self.dof), arrived)
            self._grip = min(max(msg["grip"], 0.0), 1.0)
            self._acked = (msg.seq, msg.t, arrived)
        target, qd, qdd = self.engagement.update(now, self.backend.dt)
        if self.engagement.mode in FOLLOWING:
            self.backend.set_gripper(self._grip)
            self.backend.step(target, qd, qdd)
        else:
            self.backend.hold()
        self.steps += 1
        if self.session is not None:
            self._publish()

    def serve(self, seconds: float | None = None) -> dict:
        """Step in real time until `seconds` (None: until Ctrl-C / SIGTERM as
        KeyboardInterrupt); returns the summary."""
        clock = RateClock(1.0 / self.backend.dt, realtime=True, sleep=self._listen)
        clock.start()
        start = time.perf_counter()
        stopped_by = "time"
        try:
            while seconds is None or time.perf_counter() - start < seconds:
                t0 = time.perf_counter()
                self.step()
                clock.wait(time.perf_counter() - t0)
        except KeyboardInterrupt:
            stopped_by = "interrupt"
        return {**self.summary(), "seconds": time.perf_counter() - start,
                "stopped_by": stopped_by, "loop": clock.summary()}

    def summary(self) -> dict:
        e = self.engagement
        return {
            "robot": self.spec.name, "address": self.address, "boot": self.boot,
            "steps": self.steps, "mode": e.mode, "sessions": self.sessions,
            "commands": self.arrivals.summary(), "rejected": dict(self.rejected),
            "holds": e.holds, "engagements": e.engagements,
            "worst_hold_after_ms": e.worst_hold_after_s * 1e3,
            "worst_steps_following_stale": e.worst_steps_following_stale,
            "worst_target_step_rad": e.worst_target_step,
            "worst_align_wait_rad": e.worst_align_wait,
            "dead_time_ms": self.config.dead_time_s * 1e3,
            "align_bound_rad": self.config.align_bound_rad, "ramp_ms": self.config.ramp_s * 1e3,
            "max_joint_speed": self.config.max_joint_speed, "dt": self.backend.dt,
            "contact_source": self._source.get("contact_source"),
        }

    def close(self) -> None:
        """Close the socket; safe to call twice."""
        if not self.socket.closed:
            self.socket.close(linger=0)
            self.context.term()

    # ------------------------------------------------------------------------ messages
    def _listen(self, seconds: float) -> None:
        """The clock's sleep: take in what arrives while waiting for the next period, so that a
        command's arrival (its dead time, its round trip) is not rounded up to a period."""
        deadline = time.perf_counter() + seconds
        while wait_readable(self.socket, deadline - time.perf_counter()):
            self._take_in()

    def _take_in(self) -> None:
        now = time.perf_counter()
        for frames in drain(self.socket):
            self._receive(frames, now)

    def _receive(self, frames: list[bytes], now: float) -> None:
        peer = frames[0]
        try:
            if len(frames) != 2:
                raise MessageError("malformed", f"{len(frames) - 1} frames, expected 1")
            msg = decode(frames[1])
            if msg.kind == "hello":
                self._hello(peer, msg, now)
            elif msg.kind == "cmd":
                self._command(peer, msg, now)
            else:
                raise MessageError("malformed", f"a robot server takes no {msg.kind!r}")
        except MessageError as exc:
            self.rejected[exc.reason] += 1
            log.debug("refused from the network: %s", exc)
            if exc.reason == "version":
                self._refuse(peer, "version", str(exc), now)

    def _hello(self, peer: bytes, msg: Message, now: float) -> None:
        if msg["robot"] != self.spec.name:
            self.rejected["robot"] += 1
            self._refuse(peer, "robot", f"this robot server drives {self.spec.name!r}, the "
                         f"leader is set up for {msg['robot']!r}: run the leader with "
                         f"--robot {self.spec.name}", now)
            return
        others = self.session is not None and (peer, msg["client"]) != (self.session,
                                                                       self.client)
        if others and now - self.engagement.command_time <= self.config.dead_time_s:
            self.rejected["busy"] += 1
            self._refuse(peer, "busy", "another leader is driving this robot; stop it first",
                         now)
            return
        self.session, self.client = peer, msg["client"]
        self.sessions += 1
        self.arrivals.restart()
        self.engagement.restart()
        self._newest = None
        self._acked = (-1, 0.0, 0.0)
        log.warning("link: leader %s connected (session %d)", self.client, self.sessions)
        b = self.backend
        self._send(peer, "welcome", robot=self.spec.name, joints=list(self.spec.arm_joints),
                   home=np.asarray(self.spec.home, float), q=b.q, lower=self.lower,
                   upper=self.upper, dt=float(b.dt), dead_time_s=self.config.dead_time_s,
                   align_bound_rad=self.config.align_bound_rad, ramp_s=self.config.ramp_s,
                   max_joint_speed=self.config.max_joint_speed,
                   table_top=None if b.table_top_in_base is None else float(b.table_top_in_base),
                   boot=self.boot, ack_t=msg.t, dwell=time.perf_counter() - now,
                   rejected=dict(self.rejected), **self._source)

    def _command(self, peer: bytes, msg: Message, now: float) -> None:
        if peer != self.session:
            self.rejected["no_session"] += 1
            self._refuse(peer, "no_session", "no session: say hello first", now)
            return
        for key in ("q", "qd", "qdd"):
            msg.vector(key, self.dof)
        if self.arrivals.offer(msg.seq):
            if self._newest is not None:
                self.arrivals.superseded += 1
            self._newest = (msg, now)

    def _refuse(self, peer: bytes, code: str, reason: str, now: float) -> None:
        if now - self._refused_at.get((peer, code), -REFUSE_EVERY_S) >= REFUSE_EVERY_S:
            if len(self._refused_at) > 1000:  # peers come and go: forget old ones
                self._refused_at.clear()
            self._refused_at[peer, code] = now
            self._send(peer, "refuse", code=code, reason=reason)

    def _publish(self) -> None:
        b, e = self.backend, self.engagement
        seq, stamp, arrived = self._acked
        now = time.perf_counter()
        contact = b.contact_force()
        self._send(self.session, "state", q=b.q, qd=b.qd, tcp=b.tcp_position(),
                   tcp_vel=b.tcp_velocity(), contact=contact if contact.size else self._empty,
                   mode=e.mode, align=e.align_error if e.mode == "align" else 0.0,
                   ack_seq=seq, ack_t=stamp, dwell=now - arrived if seq >= 0 else 0.0,
                   boot=self.boot)

    def _send(self, peer: bytes, kind: str, **fields: object) -> None:
        seq = self._seq[kind]
        self._seq[kind] = seq + 1
        send(self.socket, peer, encode(kind, seq, time.perf_counter(), **fields))
