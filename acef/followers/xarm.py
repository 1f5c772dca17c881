"""UFactory xArm 6 / 7 as the loop's follower, through `xarm-python-sdk` (UFactory's SDK).

Set-up at `connect`: the SDK connects (commands on 502, the real-time report on 30003), errors
and warnings are cleared (an error that does not clear is refused, in words), the motors are
enabled and servo mode is entered (`set_mode(1)`, `set_state(0)`); the report must then show
mode 1 and a ready state. The joints come from the report.

While running, the loop's `step` only posts its newest target. A command thread
(`CommandStream`) sends `set_servo_angle_j` at ≤ 250 Hz (the controller's ceiling; mode 1 runs
only the latest), each command bounded by `MotionGuard` (start check, ramp, speed and
acceleration per step, joint limits, never a non-finite value). Every report (≈ 100 Hz) updates
the state: joints, their velocities, FK, and the contact force: the reported joint
torques go into the generalized-momentum observer on the spec's model
(`acef.feedback.observer`, see `OBSERVER`), which needs no joint acceleration. For the paper
cue mode the force also offsets the reported TCP by F/k_cue (`acef.followers.wrench`).

Every exit path stops the arm: a controller error or a refused command (it stopped already;
the fault is reported with the SDK's words for the code and acef's fix), a report older than
`stale_s` or a closed link, a non-finite target, `close`, the context manager and interpreter
exit all end in `set_state(4)` where the link still allows it.

The same object is a robot server backend (`acef.link.backend.RobotBackend`: `q`, `qd`,
`joint_limits`, `hold`, `contact_force`, `table_top_in_base`).
"""

from __future__ import annotations

import atexit
import contextlib
import logging
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from acef.errors import DeviceError
from acef.feedback.observer import MomentumObserver, ObserverConfig
from acef.followers.base import RealFollower
from acef.followers.guard import (
    ControllerFault,
    LinkLost,
    MotionGuard,
    MotionLimits,
    NonFiniteTarget,
)
from acef.followers.stream import CommandStream, Pacer
from acef.followers.wrench import CueConfig, ReportDerivatives
from acef.robots.dynamics import FRICTION_SPEED, ArmModel
from acef.robots.spec import RobotSpec

log = logging.getLogger("acef.followers")

CONTROL_PORT = 502  # the controller's command port; `port` overrides it for an emulator
REPORT_PORT = 30003  # the real-time report (fixed: the SDK's parser knows it by its number)
COMMAND_HZ = 250.0
ZERO_FRAMES = 20
MAX_FILLED_FRAMES = 10  # dropped reports the observer is fed interpolated states for
# The observer runs at the report's period (≈ 10 ms), not the simulation's 2 ms: its discrete
# update r_k = r_{k−1} + K·dt·(τ_ext − r_{k−1}) contracts for K·dt < 2 and follows without
# overshoot for K·dt < 1, so K = 25/s (K·dt ≈ 0.25: a 40 ms time constant, the error shrinking
# by 0.75 a report) stays well inside both, with margin for a host that delivers reports late.
# The force's 20 ms low-pass takes out the noise the 100 Hz velocity differences carry; the
# tare is taken over 0.3 s at rest while connecting.
OBSERVER = ObserverConfig(gain=25.0, smoothing_s=0.02, tare_s=0.3)
CONTACT_SOURCE = "momentum observer on the reported joint torques (spec model)"
SERVO_MODE = 1
MOVING, READY, STOPPED = 1, 2, 4
STATES = {0: "starting", 1: "moving", 2: "ready", 3: "paused", 4: "stopped", 5: "stopped"}
MODES = {0: "position", 1: "servo", 2: "joint teaching", 4: "joint velocity",
         5: "cartesian velocity", 7: "cartesian online"}
SDK_CODES = {1: "the controller has an error", 2: "the controller has a warning",
             3: "no reply (timeout)", 8: "send failed: the link is down",
             9: "the arm is not ready to move", 10: "the command was refused as invalid",
             -1: "the arm is not connected", -8: "the target is out of the joint range"}
FIXES = {
    1: "release the emergency stop button on the controller box, then clear the error",
    22: "the arm would hit itself: move it apart in UFactory Studio, then clear the error",
    23: "a target left the joint range: bring the arm back inside in UFactory Studio, then "
        "clear the error",
    24: "a commanded step was faster than the arm allows: clear the error; the leader moved "
        "too fast for the follower (lower the workspace scale or MotionLimits.max_speed)",
    30: "the arm moved faster than allowed: clear the error and check the payload setting",
    31: "the arm hit something (or pushed too hard): free it, clear the error; if the contact "
        "was intended, push more gently or lower the collision sensitivity in UFactory Studio",
    35: "the TCP left the safety boundary: move it back inside, or widen the boundary",
}
DEFAULT_FIX = ("clear it (UFactory Studio, or acef doctor --robot-ip IP shows it), fix the "
               "cause, and start again")


def error_words(code: int) -> str:
    """The controller's error code in words: the SDK's title and acef's fix."""
    from xarm.core.config.x_code import ControllerError

    title = ControllerError(code, status=0).title["en"]
    return f"controller error C{code}: {title}; {FIXES.get(code, DEFAULT_FIX)}"


def warn_words(code: int) -> str:
    from xarm.core.config.x_code import ControllerWarn

    return f"controller warning W{code}: {ControllerWarn(code, status=0).title['en']}"


_PORT_LOCK = threading.Lock()


@contextlib.contextmanager
def sdk_control_port(port: int | None) -> Iterator[None]:
    """The SDK's command port while it connects: 502 on a controller, another one for an
    emulator run without root. The SDK reads it from its configuration class at connect time
    only; the report port stays 30003 (the SDK's report parser recognises that number)."""
    from xarm.core.config.x_config import XCONF

    with _PORT_LOCK:
        saved = XCONF.SocketConf.TCP_CONTROL_PORT
        XCONF.SocketConf.TCP_CONTROL_PORT = CONTROL_PORT if port is None else port
        try:
            yield
        finally:
            XCONF.SocketConf.TCP_CONTROL_PORT = saved


class _Stderr:
    """Whatever `sys.stderr` is when the SDK writes (a stream fixed at import outlives a
    replaced one, e.g. a test's capture)."""

    def write(self, text: str) -> int:
        return sys.stderr.write(text)

    def flush(self) -> None:
        sys.stderr.flush()


def _sdk_logs_to_stderr() -> None:
    """The SDK prints and logs to stdout; stdout is acef's (`--json`): send them to stderr."""
    with contextlib.redirect_stdout(sys.stderr):
        from xarm.core.utils import log
    for handler in (log.Logger.stream_handler, log.stream_handler):
        if not isinstance(handler.stream, _Stderr):
            handler.setStream(_Stderr())


def open_api(ip: str, port: int | None = None) -> Any:
    """A connected `XArmAPI` (radians, the real-time report, TCP only), or a DeviceError."""
    _sdk_logs_to_stderr()
    with contextlib.redirect_stdout(sys.stderr):
        from xarm.wrapper import XArmAPI

    where = f"{ip}:{port}" if port is not None else ip
    with sdk_control_port(port), contextlib.redirect_stdout(sys.stderr):
        try:
            api = XArmAPI(ip, is_radian=True, report_type="real", forbid_uds=True,
                          baud_checkset=False)
        except Exception as exc:  # the SDK raises bare Exceptions
            raise LinkLost(
                f"no xArm controller answers at {where} ({exc}); check the robot's IP (the "
                "controller box's label, default 192.168.1.xxx), the Ethernet cable and that "
                "this PC is on the same subnet; `acef doctor --robot-ip IP` checks it"
            ) from None
    if not api.connected:
        raise LinkLost(f"the xArm controller at {where} closed the connection")
    return api


@dataclass(frozen=True)
class ArmState:
    """What one report said, and what follows from it (base frame, SI units)."""

    t: float
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    tcp: np.ndarray
    tcp_velocity: np.ndarray
    force: np.ndarray
    state: int
    mode: int


class XArmFollower(RealFollower):
    """An xArm on its SDK as a `Follower` with loop period `dt`. Use `XArmFollower.connect`."""

    def __init__(
        self,
        spec: RobotSpec,
        api: Any,
        dt: float,
        *,
        limits: MotionLimits | None = None,
        cue: CueConfig | None = None,
        observer: ObserverConfig = OBSERVER,
        command_hz: float = COMMAND_HZ,
        stale_s: float = 0.1,
        ready_timeout_s: float = 2.0,
    ):
        if command_hz > COMMAND_HZ:
            raise ValueError(f"the xArm takes at most {COMMAND_HZ:g} servo commands per second")
        self.spec = spec
        self.api = api
        self.dt = dt
        self.stale_s = stale_s
        self.arm = ArmModel(spec)
        self.cue = cue or CueConfig()
        self.observer_config = observer
        self.observer: MomentumObserver | None = None  # made once the report period is known
        self._state_lock = threading.Lock()
        self._state: ArmState | None = None
        self._derivatives: ReportDerivatives | None = None
        self._fed: tuple[int, np.ndarray, np.ndarray, np.ndarray] | None = None
        self.report_period = float("nan")  # measured while zeroing (≈ 10 ms on an xArm)
        self.reports = 0
        self.lower, self.upper = self._joint_limits()
        self._closed = False
        self._started = False
        self._zeroing: list[float] | None = None
        self.api.register_report_callback(self._on_report, report_cartesian=False,
                                          report_joints=True, report_state=True,
                                          report_error_code=False, report_warn_code=False,
                                          report_mtable=False, report_mtbrake=False,
                                          report_cmd_num=False)
        self._enable(ready_timeout_s)
        self._zero_estimate(ready_timeout_s)
        state = self.state()
        self.guard = MotionGuard(state.q, self.lower, self.upper, 1.0 / command_hz, limits)
        self.stream = CommandStream(self.guard, self._send, self._stop_arm,
                                    Pacer(1.0 / command_hz), check=self._check,
                                    name="xarm-commands")
        atexit.register(self.close)

    @classmethod
    def connect(cls, spec: RobotSpec, ip: str, port: int | None = None, *, dt: float = 0.002,
                **kwargs: Any) -> XArmFollower:
        """Connect to the controller at `ip` (command port `port`, default 502) and prepare
        servo mode; the arm does not move until the first `step`."""
        api = open_api(ip, port)
        try:
            if api.axis != spec.dof:
                raise DeviceError(
                    f"the controller at {ip} drives an xArm with {api.axis} joints, not "
                    f"{spec.name} ({spec.dof}); run with --robot xarm{api.axis}")
            return cls(spec, api, dt, **kwargs)
        except BaseException:
            with contextlib.suppress(Exception):
                api.disconnect()
            raise

    # ---------------------------------------------------------------- set-up, state
    def _joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        m = self.arm.model
        ids = [m.joint(j).id for j in self.spec.arm_joints]
        return m.jnt_range[ids, 0].copy(), m.jnt_range[ids, 1].copy()

    def _enable(self, timeout_s: float) -> None:
        api = self.api
        code, (error, warning) = api.get_err_warn_code()
        if code == 0 and (error or warning):
            api.clean_error()
            api.clean_warn()
            code, (error, warning) = api.get_err_warn_code()
            if error:
                raise ControllerFault(f"the xArm has an error that does not clear: "
                                      f"{error_words(error)}")
        for call, args in ((api.motion_enable, (True,)), (api.set_mode, (SERVO_MODE,)),
                           (api.set_state, (0,))):
            code = call(*args)
            if code != 0:
                raise DeviceError(f"xArm {call.__name__}{args} failed: "
                                  f"{SDK_CODES.get(code, f'SDK code {code}')}")
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            state = self._state
            if state is not None and state.mode == SERVO_MODE and state.state in (MOVING, READY):
                return
            time.sleep(0.01)
        state = self._state
        if state is None:
            raise LinkLost(f"no real-time report from the xArm within {timeout_s} s (port "
                           "30003): check that nothing blocks the port")
        raise DeviceError(
            f"the xArm did not enter servo mode: mode {state.mode} "
            f"({MODES.get(state.mode, '?')}), state {state.state} "
            f"({STATES.get(state.state, '?')}); check the controller in UFactory Studio")

    def _zero_estimate(self, timeout_s: float) -> None:
        """At rest: the report period over `ZERO_FRAMES` reports (the median interval), then
        the observer's tare at that period, as one zeroes a force sensor (the model's error
        at this pose — payload, cables — reads as no force)."""
        self._zeroing = []
        deadline = time.monotonic() + timeout_s + self.observer_config.tare_s
        while self.observer is None or not self.observer.tared:
            if time.monotonic() > deadline:
                raise LinkLost(f"the xArm's report stopped within {timeout_s} s of enabling")
            time.sleep(0.01)

    @property
    def contact_source(self) -> str:
        """Where `contact_force` comes from, for summaries and the doctor."""
        return (f"{CONTACT_SOURCE[:-1]}, K = {self.observer_config.gain:g}/s at the "
                f"{1.0 / self.report_period:.0f} Hz report)")

    def _motor_torque(self, tau: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The reported torque less the joints' dry friction the spec's model knows (the
        observer's model has none of its own), smoothed below `FRICTION_SPEED` as in
        `ArmModel.update`; at rest the tare and the dead band take what friction holds."""
        return tau - self.arm.friction * np.tanh(qd / FRICTION_SPEED)

    def _observe(self, frame: int, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> None:
        """One report into the observer; reports the host missed (the frame clock skipped)
        are filled with states interpolated from the last one fed, so the momentum's change
        meets its torque integral over the same time."""
        assert self.observer is not None and self._fed is not None
        last, q0, qd0, tau0 = self._fed
        missing = min(frame - last - 1, MAX_FILLED_FRAMES)
        for k in range(1, missing + 1):
            share = k / (missing + 1)
            qd_k = qd0 + share * (qd - qd0)
            self.observer.update(q0 + share * (q - q0), qd_k,
                                 self._motor_torque(tau0 + share * (tau - tau0), qd_k))
        self.observer.update(q, qd, self._motor_torque(tau, qd))
        self._fed = (frame, q, qd, tau)

    def _on_report(self, report: dict) -> None:
        """The SDK's report thread, once per frame: the state and what follows from it."""
        now = time.perf_counter()
        q = np.asarray(report["joints"][: self.spec.dof], dtype=float)
        tau = np.asarray(self.api.joints_torque[: self.spec.dof], dtype=float)
        if self._derivatives is None:  # the period not known yet: the arm is at rest
            qd = np.zeros_like(q)
            self.arm.momentum_terms(q, qd)  # FK and the Jacobian
            force = np.zeros(3)
            if self._zeroing is not None:
                self._zeroing.append(now)
                if len(self._zeroing) >= ZERO_FRAMES:
                    self.report_period = float(np.median(np.diff(self._zeroing)))
                    self._derivatives = ReportDerivatives(q, self.report_period)
                    self._derivatives.update(q, now)
                    self.observer = MomentumObserver(self.arm, self.report_period,
                                                     self.observer_config)
                    self.observer.reset(q, qd)
                    self._fed = (0, q, qd, tau)
                    self._zeroing = None
        else:
            qd = self._derivatives.update(q, now).copy()
            self._observe(self._derivatives.frame, q, qd, tau)  # FK and Jacobian follow
            force = self.observer.force.copy()
        state = ArmState(now, q, qd, tau, self.arm.tcp_position(),
                         self.arm.jacobian()[:3] @ qd, force, int(report["state"]),
                         int(self.api.mode))
        with self._state_lock:
            self._state = state
            self.reports += 1

    def state(self) -> ArmState:
        """The newest report's state; a LinkLost when it is older than `stale_s`."""
        with self._state_lock:
            state = self._state
        if state is None:
            raise LinkLost("no real-time report from the xArm yet")
        age = time.perf_counter() - state.t
        if age > self.stale_s or not self.api.connected:
            raise LinkLost(
                f"the xArm's link is lost (last report {age * 1e3:.0f} ms ago, connected: "
                f"{self.api.connected}); the arm holds its last target: check the cable, then "
                "start again")
        return state

    # ------------------------------------------------------------ command thread
    def _check(self) -> None:
        state = self.state()
        if state.state >= STOPPED or state.mode != SERVO_MODE:
            raise ControllerFault(self._why_stopped(state))

    def _why_stopped(self, state: ArmState) -> str:
        code, (error, warning) = self.api.get_err_warn_code()
        if code == 0 and error:
            return error_words(error)
        extra = f"; {warn_words(warning)}" if code == 0 and warning else ""
        return (f"the xArm left servo mode: mode {state.mode} ({MODES.get(state.mode, '?')}), "
                f"state {state.state} ({STATES.get(state.state, '?')}){extra}")

    def _send(self, q: np.ndarray) -> None:
        if not np.all(np.isfinite(q)):  # the guard never yields one; a last line of defence
            raise NonFiniteTarget(f"non-finite command {q.tolist()} was not sent")
        code = self.api.set_servo_angle_j(q.tolist(), is_radian=True)
        if code == 0:
            return
        if code in (1, 9):
            raise ControllerFault(self._why_stopped(self.state()))
        if code in (3, 8, -1) or not self.api.connected:
            raise LinkLost(f"the xArm's link is lost ({SDK_CODES.get(code, code)}); the arm "
                           "holds its last target: check the cable, then start again")
        raise ControllerFault(f"the xArm refused a servo command: "
                              f"{SDK_CODES.get(code, f'SDK code {code}')}")

    def _stop_arm(self) -> None:
        """The safe state: stop (state 4), motors on and holding."""
        if self.api.connected:
            self.api.set_state(4)

    # ---------------------------------------------------------------- Follower
    def step(self, q_target: np.ndarray, qd_target: np.ndarray,
             qdd_target: np.ndarray | None = None) -> None:
        """Post the newest target (it returns at once); raises what stopped the arm."""
        if not np.all(np.isfinite(q_target)):
            self.stream.close()  # stops the arm
            raise NonFiniteTarget(f"non-finite joint target {np.asarray(q_target).tolist()}; "
                                  "the xArm was stopped and nothing was sent")
        if not self._started:
            self.guard.check_start(q_target, self.state().q)
            self.stream.start()
            self._started = True
        self.stream.post(q_target)

    def set_gripper(self, closure: float) -> None:
        """Not driven: the xArm gripper speaks Modbus-RTU through the tool port, which the
        emulator does not emulate; use UFactory's gripper API beside acef for now."""

    def tcp_position(self) -> np.ndarray:
        """The TCP (FK of the reported joints) displaced by the contact force / k_cue, past
        the cue's dead band: the paper cue mode's deflection."""
        state = self._latest()
        return state.tcp + self.cue.deflection(state.force)

    def tcp_velocity(self) -> np.ndarray:
        return self._latest().tcp_velocity

    def _latest(self) -> ArmState:
        self.stream.raise_fault()
        return self.state()

    # --------------------------------------------------------- robot-server backend
    @property
    def q(self) -> np.ndarray:
        return self._latest().q

    @property
    def qd(self) -> np.ndarray:
        return self._latest().qd

    def hold(self) -> None:
        """Brake to a stop and stay (the robot server's hold)."""
        if self._started:
            self.stream.post(self.guard.stopping_point())

    def contact_force(self) -> np.ndarray:
        """The force the environment exerts on the robot at the TCP (N, base frame), from the
        momentum observer: pressing down on a table reads +z."""
        return self._latest().force

    def telemetry(self) -> dict:
        return {"reports": self.reports, **self.stream.summary()}

    # ------------------------------------------------------------------ exit paths
    def close(self) -> None:
        """Stop the command thread and the arm, then disconnect (idempotent)."""
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        self.stream.close()
        with contextlib.suppress(Exception):
            self.api.release_report_callback(self._on_report)
        with contextlib.suppress(Exception):
            self.api.disconnect()
