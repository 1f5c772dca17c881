"""Franka Emika Panda as the loop's follower, through `panda-python` (panda-py, libfranka 0.9).

The Panda's joint-impedance interface is the paper's soft controller: panda-py's
`JointPosition` controller runs K·(q_d − q) + D·(q̇_d − q̇) with Coriolis compensation in its
own 1 kHz thread, libfranka adds gravity compensation on the robot, and the inertial feed-
forward M(q)·q̈* (from libfranka's model) enters as an offset of the setpoint,
q_d = q* + K⁻¹·M(q)·q̈*. Together: PD + inverse dynamics, robot-side. The gains are the
spec's (`kp`, `kd`: soft, so contact shows up as tracking error), so the cue is what it is in
simulation: the follower's lag, from the FK of the measured joints.

Control is asynchronous: `set_control` only replaces the setpoint the controller thread reads.
Errors do not propagate by themselves; `step` asks (`raise_error`) and stops on any, with
libfranka's error names in words. A Franka FR3 needs libfranka ≥ 0.10 (franky-control);
acef drives the Panda only.

The contact force is libfranka's own estimate, `O_F_ext_hat_K` (the robot's model against its
link-side torque sensors, at the stiffness frame, base axes). libfranka's `RobotState` says of
it: "Forces applied by the robot to the environment are positive, while forces applied by the
environment on the robot are negative", the opposite of acef's `contact_force` (the force ON
the robot), so its sign is flipped: pressing down on a table reads +z here, −z in libfranka.

The setpoints go through `MotionGuard` at the loop's rate (start check, ramp, speed and
acceleration bounds, never a non-finite value); `close` stops the controller (the robot
holds, brakes engaged by libfranka when idle).
"""

from __future__ import annotations

import atexit
import contextlib
import re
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
from acef.robots.dynamics import ArmModel
from acef.robots.spec import RobotSpec

FIXES = {
    "cartesian_reflex": "a contact force above the collision threshold: move the arm free "
                        "(guiding mode), then start again (the robot recovers)",
    "joint_reflex": "a joint torque above its collision threshold: free the arm, then start "
                    "again",
    "joint_velocity_violation": "a joint moved faster than its limit: the leader moved too "
                                "fast for the follower (lower MotionLimits.max_speed)",
    "communication_constraints_violation": "the 1 kHz control loop missed its deadline "
                                           "(≈ 20 cycles): use a real-time kernel, a direct "
                                           "cable and no other load on this PC",
    "power_limit_violation": "the motion asked for more power than allowed: move slower",
}


TORQUE_LIMITS = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])  # N·m, Franka's datasheet
FEEDFORWARD_SHARE = 0.25  # of a joint's torque limit the inertial feed-forward may take
QDD_FILTER_S = 0.02
CONTACT_SOURCE = "libfranka's external wrench estimate (O_F_ext_hat_K, sign flipped to on-robot)"


def error_words(message: str) -> str:
    """libfranka's error message (its error names in snake_case) with acef's fix for each."""
    names = list(dict.fromkeys(re.findall(r"\b[a-z]+(?:_[a-z]+)+\b", message)))
    fixes = "; ".join(FIXES.get(n, "see Desk for details, then start again") for n in names)
    return f"the Panda stopped: {', '.join(names) or message} — {fixes or 'see Desk'}"


class PandaFollower(RealFollower):
    """A Panda on panda-py as a `Follower` with loop period `dt`. `PandaFollower.connect`
    opens a robot; tests pass `acef.emulators.franka.PandaStandIn`."""

    def __init__(self, spec: RobotSpec, panda: Any, controllers: Any, dt: float, *,
                 limits: MotionLimits | None = None, filter_coeff: float = 1.0,
                 qdd_filter_s: float = QDD_FILTER_S):
        if spec.dof != 7:
            raise DeviceError(f"a Panda has 7 joints; {spec.name} has {spec.dof}")
        self.spec = spec
        self.panda = panda
        self.dt = dt
        self.kp, self.kd = np.asarray(spec.kp, float), np.asarray(spec.kd, float)
        self.arm = ArmModel(spec)
        m = self.arm.model
        ids = [m.joint(j).id for j in spec.arm_joints]
        self.lower, self.upper = m.jnt_range[ids, 0].copy(), m.jnt_range[ids, 1].copy()
        self._raise()
        self.guard = MotionGuard(self._state().q, self.lower, self.upper, dt,
                                 limits or MotionLimits(smoothing_s=0.0))
        self.controller = controllers.JointPosition(self.kp, self.kd, filter_coeff)
        self._started = False
        self._sent_at: float | None = None
        self.qdd_filter_s = qdd_filter_s
        self._qdd = np.zeros(7)
        self._closed = False
        atexit.register(self.close)

    @classmethod
    def connect(cls, spec: RobotSpec, ip: str, *, dt: float = 0.002,
                **kwargs: Any) -> PandaFollower:
        """panda-py on the robot at `ip` (FCI activated in Desk, joints unlocked)."""
        import panda_py
        from panda_py import controllers

        try:
            panda = panda_py.Panda(ip)
        except Exception as exc:  # libfranka raises its own NetworkException types
            raise LinkLost(f"no Panda answers FCI at {ip} ({exc}); unlock the joints and "
                           "activate FCI in Desk, and check the cable (a direct link)") from None
        return cls(spec, panda, controllers, dt, **kwargs)

    # ------------------------------------------------------------------ state
    def _state(self) -> Any:
        return self.panda.get_state()

    def _raise(self) -> None:
        """The asynchronous controller's errors, now, in words."""
        try:
            self.panda.raise_error()
        except RuntimeError as exc:
            raise ControllerFault(error_words(str(exc))) from None

    def _inertial_offset(self, state: Any, qdd: np.ndarray, dt: float) -> np.ndarray:
        """K⁻¹·M(q)·q̈*, q̈* low-passed over `qdd_filter_s` and the torque bounded by
        `FEEDFORWARD_SHARE` of the joint's limit: q̈* is the IK's second difference, and its
        noise (the IMU's, at 1 kHz) times the mass matrix tripped the joint reflex."""
        self._qdd += (dt / (dt + self.qdd_filter_s)) * (qdd - self._qdd)
        mass = np.asarray(self.panda.get_model().mass(state)).reshape(7, 7, order="F")
        bound = FEEDFORWARD_SHARE * TORQUE_LIMITS
        return np.clip(mass @ self._qdd, -bound, bound) / self.kp

    # ---------------------------------------------------------------- Follower
    def step(self, q_target: np.ndarray, qd_target: np.ndarray,
             qdd_target: np.ndarray | None = None) -> None:
        if not np.all(np.isfinite(q_target)):
            self.close()
            raise NonFiniteTarget(f"non-finite joint target {np.asarray(q_target).tolist()}; "
                                  "the Panda's controller was stopped, nothing was sent")
        self._raise()
        state = self._state()
        if not self._started:
            self.guard.check_start(q_target, np.asarray(state.q))
            self.panda.start_controller(self.controller)
            self._started = True
        now = time.perf_counter()
        elapsed = None if self._sent_at is None else now - self._sent_at
        self._sent_at = now
        setpoint = self.guard.next(q_target, elapsed)
        velocity = np.clip(self.guard.velocity, -self.guard.limits.max_speed,
                           self.guard.limits.max_speed)
        if qdd_target is not None and self.guard.elapsed > self.guard.limits.ramp_s:
            setpoint = setpoint + self._inertial_offset(state, np.asarray(qdd_target),
                                                        elapsed or self.dt)
        if not (np.all(np.isfinite(setpoint)) and np.all(np.isfinite(velocity))):
            raise NonFiniteTarget("a non-finite setpoint was computed and not sent")
        self.controller.set_control(setpoint, velocity)

    def set_gripper(self, closure: float) -> None:
        """Not driven (the Franka Hand is a libfranka Gripper of its own)."""

    def _fk(self) -> tuple[np.ndarray, np.ndarray]:
        state = self._state()
        q, dq = np.asarray(state.q), np.asarray(state.dq)
        self.arm.update(q, dq, np.zeros(7))
        return self.arm.tcp_position(), self.arm.jacobian()[:3] @ dq

    def tcp_position(self) -> np.ndarray:
        """FK of the measured joints: under the soft impedance the lag is the cue."""
        return self._fk()[0]

    def tcp_velocity(self) -> np.ndarray:
        return self._fk()[1]

    # ------------------------------------------------------ robot-server backend
    @property
    def q(self) -> np.ndarray:
        return np.asarray(self._state().q, dtype=float)

    @property
    def qd(self) -> np.ndarray:
        return np.asarray(self._state().dq, dtype=float)

    def hold(self) -> None:
        if self._started:
            self.controller.set_control(self.guard.stopping_point(), np.zeros(7))

    @property
    def contact_source(self) -> str:
        """Where `contact_force` comes from, for summaries and the doctor."""
        return CONTACT_SOURCE

    def contact_force(self) -> np.ndarray:
        """The force the environment exerts on the robot at the stiffness frame (N, base
        frame): −O_F_ext_hat_K, libfranka's being the force the robot applies (module
        docstring). The paper cue mode uses the tracking error instead."""
        return -np.asarray(self._state().O_F_ext_hat_K[:3], dtype=float)

    def telemetry(self) -> dict:
        return {"worst_step_rad": self.guard.worst_step}

    # ---------------------------------------------------------------- exit paths
    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        if self._started:
            with contextlib.suppress(Exception):
                self.panda.stop_controller()
