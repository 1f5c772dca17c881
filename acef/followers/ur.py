"""Universal Robots e-Series as the loop's follower, through `ur-rtde` (SDU Robotics).

`RTDEControlInterface` uploads ur_rtde's control script and streams `servoJ` through RTDE
registers; `RTDEReceiveInterface` reads the controller's RTDE outputs at 500 Hz. A command
thread (`CommandStream`) runs the e-Series' 500 Hz cycle with `initPeriod` / `waitPeriod`,
sends one `MotionGuard` command per cycle with `servoJ(q, 0, 0, dt, lookahead, gain)`, and kicks
the watchdog (`setWatchdog`, armed with the first target) in any cycle without a new one: a
silent host stops the script.

The cue: servoJ is a stiff position servo, so the tracking error says little. The e-Series
measures the wrench at its tool flange (`actual_TCP_force`, base frame, gravity and payload
compensated, read here as the force the environment exerts on the tool); past a dead band it
displaces the reported TCP by F/k_cue, as on the xArm (`acef.followers.wrench`).

Every exit path ends in `servoStop` and `stopScript`; a protective or emergency stop, a stopped
script (the watchdog) or a lost RTDE link stops the thread with the reason in words.
"""

from __future__ import annotations

import atexit
import contextlib
import threading
import time
from typing import Any

import numpy as np

from acef.errors import DeviceError
from acef.followers.base import RealFollower
from acef.followers.guard import (
    ControllerFault,
    LinkLost,
    MotionGuard,
    MotionLimits,
    NonFiniteTarget,
)
from acef.followers.stream import CommandStream, Pacer
from acef.followers.wrench import ContactEstimate, CueConfig
from acef.robots.dynamics import ArmModel
from acef.robots.spec import RobotSpec

FREQUENCY = 500.0  # e-Series; a CB3 runs at 125 Hz
RTDE_PORT = 30004
VARIABLES = ["timestamp", "actual_q", "actual_qd", "actual_TCP_force", "robot_mode",
             "safety_mode", "runtime_state", "safety_status_bits"]
DOCTOR_VARIABLES = ["timestamp", "robot_mode", "safety_mode"]
SAFETY_MODES = {1: "normal", 2: "reduced", 3: "protective stop", 4: "recovery",
                5: "safeguard stop", 6: "system emergency stop", 7: "robot emergency stop",
                8: "violation", 9: "fault"}
SAFETY_FIXES = {
    3: "the arm stopped to protect itself (a collision, a force or speed limit): free it, "
       "unlock the protective stop on the teach pendant, and start again",
    5: "a safeguard input (a light curtain, a door) stopped the arm: clear it, then resume",
    6: "an emergency stop is pressed on the system: release it, then power on again",
    7: "the robot's emergency stop is pressed: release it, then power on again",
}
RUNNING = 7  # robot_mode


class RTDEPacer(Pacer):
    """The controller's cycle: `initPeriod` starts it, `waitPeriod` waits for its end."""

    def __init__(self, control: Any, period_s: float):
        super().__init__(period_s)
        self.control = control

    def begin(self) -> Any:
        return self.control.initPeriod()

    def wait(self, started: Any) -> None:
        self.control.waitPeriod(started)


class URFollower(RealFollower):
    """A UR on ur-rtde as a `Follower` with loop period `dt`; `URFollower.connect` opens it."""

    def __init__(self, spec: RobotSpec, control: Any, receive: Any, dt: float, *,
                 limits: MotionLimits | None = None, cue: CueConfig | None = None,
                 frequency: float = FREQUENCY, lookahead_s: float = 0.1, gain: float = 300.0,
                 watchdog_hz: float = 10.0):
        self.spec = spec
        self.control, self.receive = control, receive
        self.dt = dt
        self.period = 1.0 / frequency
        self.lookahead_s, self.gain = lookahead_s, gain
        self.arm = ArmModel(spec)
        self.estimate = ContactEstimate(cue, window=1)
        m = self.arm.model
        ids = [m.joint(j).id for j in spec.arm_joints]
        self.lower, self.upper = m.jnt_range[ids, 0].copy(), m.jnt_range[ids, 1].copy()
        self._lock = threading.Lock()
        deadline = time.monotonic() + 2.0
        while receive.getTimestamp() <= 0.0:  # the first RTDE package is on its way
            if time.monotonic() > deadline:
                raise LinkLost("the UR's RTDE stream sent nothing within 2 s")
            time.sleep(0.01)
        self._check_running()
        self.estimate.bias = self._raw_force()
        self.guard = MotionGuard(self._joints(), self.lower, self.upper, self.period, limits)
        self.stream = CommandStream(self.guard, self._send, self._stop_arm,
                                    RTDEPacer(control, self.period), check=self._check_running,
                                    idle=self._kick, name="ur-commands")
        self.watchdog_hz = watchdog_hz
        self._started = False
        self._closed = False
        atexit.register(self.close)

    @classmethod
    def connect(cls, spec: RobotSpec, ip: str, *, dt: float = 0.002, **kwargs: Any) -> URFollower:
        """RTDE control and receive interfaces on the robot at `ip` (the robot must be in
        remote control, powered on and brakes released)."""
        import rtde_control
        import rtde_receive

        try:
            receive = rtde_receive.RTDEReceiveInterface(ip, FREQUENCY, VARIABLES)
            control = rtde_control.RTDEControlInterface(ip, FREQUENCY)
        except RuntimeError as exc:
            raise LinkLost(
                f"no UR controller at {ip} takes RTDE ({exc}); check the IP, the cable, that "
                "the robot is powered on with brakes released and in Remote Control mode "
                "(teach pendant, top right)") from None
        return cls(spec, control, receive, dt, **kwargs)

    # ------------------------------------------------------------------- state
    def _joints(self) -> np.ndarray:
        return np.asarray(self.receive.getActualQ(), dtype=float)

    def _raw_force(self) -> np.ndarray:
        return np.asarray(self.receive.getActualTCPForce()[:3], dtype=float)

    def _check_running(self) -> None:
        if not (self.receive.isConnected() and self.control.isConnected()):
            raise LinkLost("the UR's RTDE link is lost; the arm stops with its control "
                           "script: check the cable, then start again")
        safety = int(self.receive.getSafetyMode())
        if safety not in (1, 2):
            raise ControllerFault(
                f"the UR is in {SAFETY_MODES.get(safety, f'safety mode {safety}')}: "
                f"{SAFETY_FIXES.get(safety, 'see the teach pendant, fix it, start again')}")
        if int(self.receive.getRobotMode()) != RUNNING:
            raise ControllerFault("the UR is not running (robot mode "
                                  f"{self.receive.getRobotMode()}): power it on and release "
                                  "the brakes on the teach pendant")
        if not self.control.isProgramRunning():
            time.sleep(5 * self.period)  # the cause, if it is a safety stop, is on its way
            safety = int(self.receive.getSafetyMode())
            if safety not in (1, 2):
                self._check_running()
            raise ControllerFault("the UR's control script stopped (its watchdog, or the "
                                  "teach pendant): start again")

    def _kick(self) -> None:
        self.control.kickWatchdog()

    def _send(self, q: np.ndarray) -> None:
        if not np.all(np.isfinite(q)):
            raise NonFiniteTarget(f"non-finite command {q.tolist()} was not sent")
        if not self.control.servoJ(q.tolist(), 0.0, 0.0, self.period, self.lookahead_s,
                                   self.gain):
            self._check_running()
            raise ControllerFault("the UR refused a servoJ command")

    def _stop_arm(self) -> None:
        with contextlib.suppress(Exception):
            self.control.servoStop()
        with contextlib.suppress(Exception):
            self.control.stopScript()

    # ------------------------------------------------------------------ Follower
    def step(self, q_target: np.ndarray, qd_target: np.ndarray,
             qdd_target: np.ndarray | None = None) -> None:
        if not np.all(np.isfinite(q_target)):
            self.stream.close()
            raise NonFiniteTarget(f"non-finite joint target {np.asarray(q_target).tolist()}; "
                                  "the UR was stopped and nothing was sent")
        if not self._started:
            self.guard.check_start(q_target, self._joints())
            # armed at the first target, not at connect: building the loop (IK, models) can
            # hold the interpreter longer than the watchdog's period
            if not self.control.setWatchdog(self.watchdog_hz):
                raise DeviceError("the UR control script refused setWatchdog")
            self.stream.start()
            self._started = True
        self.stream.post(q_target)

    def set_gripper(self, closure: float) -> None:
        """Not driven (a UR gripper is a URCap or tool I/O of its own)."""

    def _fk(self) -> tuple[np.ndarray, np.ndarray]:
        self.stream.raise_fault()
        q, qd = self._joints(), np.asarray(self.receive.getActualQd(), dtype=float)
        with self._lock:
            self.arm.update(q, qd, np.zeros_like(q))
            return self.arm.tcp_position(), self.arm.jacobian()[:3] @ qd

    def tcp_position(self) -> np.ndarray:
        tcp, _ = self._fk()
        return tcp + self.estimate.deflection(self.contact_force())

    def tcp_velocity(self) -> np.ndarray:
        return self._fk()[1]

    # ------------------------------------------------------ robot-server backend
    @property
    def q(self) -> np.ndarray:
        return self._joints()

    @property
    def qd(self) -> np.ndarray:
        return np.asarray(self.receive.getActualQd(), dtype=float)

    def hold(self) -> None:
        if self._started:
            self.stream.post(self.guard.stopping_point())

    def contact_force(self) -> np.ndarray:
        """The flange's force sensor, zeroed at start, past the dead band (N, base frame)."""
        with self._lock:
            return self.estimate.update(self._raw_force())

    def telemetry(self) -> dict:
        return self.stream.summary()

    # ---------------------------------------------------------------- exit paths
    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        self.stream.close()
        for interface in (self.control, self.receive):
            with contextlib.suppress(Exception):
                interface.disconnect()
