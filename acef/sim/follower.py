"""A simulated follower: the robot's scene in MuJoCo, driven by the soft controller.

Like a real arm it estimates the force the world exerts on it from its own motion and torques
(a momentum observer on the spec's nominal model, `acef.feedback.observer`), never from the
simulator's contact data; by default the plant differs from that model as a real arm's does
(`acef.sim.model_error`). And like a real arm it has a collision reflex at its spec's
`contact_limit`: the first estimate above it is kept (`reflex`, so a scenario can say it would
have tripped a real arm); with `stop_on_reflex` the arm then holds where it was and ignores
commands until `reset`, as a Panda does after a `cartesian_reflex`.
"""

from __future__ import annotations

import mujoco
import numpy as np

from acef.control.soft import SoftController
from acef.errors import InputError
from acef.feedback.observer import MomentumObserver, ObserverConfig
from acef.retarget.hand import HandMap
from acef.robots.dynamics import ArmModel
from acef.robots.model import GRIPPER_PREFIX, RobotIndex, as_slice
from acef.robots.scene import ROBOT_PREFIX, TableLayout, build_scene
from acef.robots.spec import RobotSpec, SpecError
from acef.sim.model_error import ModelError


def substeps_for(rate_hz: float, timestep: float) -> int:
    """Physics steps per control period for a loop at `rate_hz`; refuses a rate that does not
    divide the physics rate (it would silently run at another one), naming the valid ones."""
    physics_hz = 1.0 / timestep
    steps = round(physics_hz / rate_hz) if rate_hz > 0 else 0
    if steps < 1 or abs(physics_hz / steps - rate_hz) > 1e-6 * physics_hz:
        valid = ", ".join(f"{physics_hz / k:g}" for k in (1, 2, 4, 5, 8, 10, 20))
        raise InputError(
            f"loop rate {rate_hz:g} Hz does not divide the {physics_hz:g} Hz physics rate; "
            f"use {physics_hz:g}/k Hz for a whole k, e.g. {valid}"
        )
    return steps


def check_gain_stability(
    spec: RobotSpec, model: mujoco.MjModel, data: mujoco.MjData, index: RobotIndex
) -> None:
    """Refuse gains that an explicit PD at this timestep cannot integrate stably.

    A joint with inertia I (link + armature) is stable under explicit damping while
    kd·dt/I < 2; we ask for < 1 to keep a margin, and name the joint and the bound.
    """
    inertia = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, inertia)
    diag = np.diag(inertia)[index.dof]
    ratio = spec.kd * model.opt.timestep / diag
    for joint, r, bound in zip(spec.arm_joints, ratio, diag / model.opt.timestep, strict=True):
        if r > 1.0:
            raise SpecError(
                f"{spec.source}: kd for joint '{joint}' is too high for the {model.opt.timestep}"
                f" s timestep (joint inertia {bound * model.opt.timestep:.4f} kg·m²): lower kd"
                f" below {bound:.2f} or add 'armature' for that joint"
            )


class Reflex:
    """A contact reflex: when (simulated s), how hard (N), the threshold (N), and whether the
    arm stopped for it or only would have (reflex disarmed)."""

    def __init__(self, time: float, force: float, threshold: float, stopped: bool):
        self.time, self.force, self.threshold, self.stopped = time, force, threshold, stopped

    def __str__(self) -> str:
        what = ("the arm stopped and holds" if self.stopped
                else "a real arm's reflex would have stopped it (disarmed here)")
        return (f"contact reflex at t = {self.time:.2f} s: estimated contact {self.force:.0f} N "
                f"over the {self.threshold:g} N limit; {what}")


class SimFollower:
    """Joint targets in, physics out: one `step` is one control period with fresh dynamics
    terms at every physics step, then the contact estimate.

    Poses are reported in the robot's base frame, the frame the IK and retargeting use.
    `model_error` sets how the estimator's model differs from the plant (`seed`: its noise).
    """

    def __init__(
        self,
        spec: RobotSpec,
        layout: TableLayout | None = None,
        scene: mujoco.MjSpec | None = None,
        gain_scale: float = 1.0,
        substeps: int = 1,
        model_error: ModelError | None = None,
        observer: ObserverConfig | None = None,
        stop_on_reflex: bool = False,
        seed: int = 0,
    ):
        if substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps}")
        self.spec = spec
        self.substeps = substeps
        self.layout = layout or TableLayout()
        self.scene = scene if scene is not None else build_scene(spec, self.layout)
        self.model = self.scene.compile()
        self.data = mujoco.MjData(self.model)
        self.index = RobotIndex.find(self.model, spec, ROBOT_PREFIX)
        self.controller = SoftController(spec, self.index, gain_scale)
        self._actuators = as_slice(self.index.actuators)
        self.base = np.asarray(self.layout.robot_base, dtype=float)
        self._grip_open = np.asarray(spec.gripper.open) if spec.gripper else np.zeros(0)
        self._grip_closed = np.asarray(spec.gripper.closed) if spec.gripper else np.zeros(0)
        self._closure = float("nan")  # the last closure commanded (NaN: none yet)
        self.hand_map = (HandMap.from_model(spec.hand, self.model, ROBOT_PREFIX + GRIPPER_PREFIX)
                         if spec.hand is not None else None)
        self._hand_actuators = as_slice(self.index.hand_actuators)
        self._tcp_jac = np.zeros((3, self.model.nv))
        self.model_error = model_error or ModelError()
        self.model.dof_frictionloss[self.index.dof] = self.model_error.friction(
            self.index.torque_limits)
        bound = tuple(self.model_error.friction(self.index.torque_limits))
        self.observer = MomentumObserver(ArmModel(spec, self.model_error.mass_scale), self.dt,
                                         observer or ObserverConfig(
                                             gain=min(ObserverConfig.gain, 0.5 / self.dt),
                                             friction_bound=bound))
        self._noise = np.random.default_rng(seed)
        self._tau = np.zeros(spec.dof)
        self.stop_on_reflex = stop_on_reflex
        self.reflex: Reflex | None = None
        self._held = np.zeros(spec.dof)
        self.reset()
        check_gain_stability(spec, self.model, self.data, self.index)

    @property
    def contact_source(self) -> str:
        """Where `contact_force` comes from, for summaries and the doctor."""
        return f"momentum observer on the spec's model ({self.model_error.label()})"

    def reset(self, q: np.ndarray | None = None) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.index.qpos] = self.spec.home if q is None else q
        self._closure = float("nan")  # mj_resetData cleared the gripper's ctrl
        self.set_gripper(0.0)
        mujoco.mj_forward(self.model, self.data)
        self.reflex = None
        self.observer.reset(self.q, self.qd)

    @property
    def table_top_in_base(self) -> float:
        """The table top's height in the robot's base frame (m), where targets live."""
        return self.layout.table_top_in_base

    @property
    def dt(self) -> float:
        """The control period: `substeps` physics steps per command."""
        return float(self.model.opt.timestep) * self.substeps

    @property
    def q(self) -> np.ndarray:
        return self.data.qpos[self.index.qpos].copy()

    @property
    def qd(self) -> np.ndarray:
        return self.data.qvel[self.index.dof].copy()

    @property
    def hand_q(self) -> np.ndarray:
        """The hand's joint angles (rad, `HandSpec.joints` order; empty without a hand)."""
        return self.data.qpos[self.index.hand_qpos].copy()

    def set_hand(self, targets: np.ndarray) -> None:
        """Hand joint targets (rad, `HandSpec.joints` order) to the hand's position actuators."""
        self.data.ctrl[self._hand_actuators] = targets

    def set_gripper(self, closure: float) -> None:
        """0 = open, 1 = closed, through the gripper's own actuators (a hand: along its
        open→closed path)."""
        if closure == self._closure:
            return
        self._closure = closure
        if self.hand_map is not None:
            self.set_hand(self.hand_map.closure(closure))
        elif self._grip_open.size:
            closure = min(max(float(closure), 0.0), 1.0)
            ctrl = self._grip_open + closure * (self._grip_closed - self._grip_open)
            self.data.ctrl[self.index.gripper_actuators] = ctrl[: self.index.gripper_actuators.size]

    def step(
        self, q_target: np.ndarray, qd_target: np.ndarray, qdd_target: np.ndarray | None = None
    ) -> None:
        """One control period under the soft controller, recomputed at every physics step with
        M and bias fresh from mj_step1; then the contact estimate and the reflex check.
        After a reflex the arm holds where it stopped."""
        if self.reflex is not None and self.reflex.stopped:
            q_target, qd_target, qdd_target = self._held, np.zeros_like(self._held), None
        self._tau[:] = 0.0
        for _ in range(self.substeps):
            mujoco.mj_step1(self.model, self.data)
            tau = self.controller.compute(self.model, self.data, q_target, qd_target, qdd_target)
            self.data.ctrl[self._actuators] = tau
            self._tau += tau
            mujoco.mj_step2(self.model, self.data)
        self._estimate()

    def _estimate(self) -> None:
        """The observer on what the arm would report: q, q̇ and the mean commanded torque,
        the last two with the model error's noise; then the reflex check."""
        e = self.model_error
        tau, qd = self._tau / self.substeps, self.qd
        if e.torque_noise:
            tau = tau + self._noise.normal(0.0, e.torque_noise, tau.size)
        if e.velocity_noise:
            qd += self._noise.normal(0.0, e.velocity_noise, qd.size)
        force = self.observer.update(self.q, qd, tau)
        if self.reflex is None:
            size = float(np.sqrt(force @ force))
            if size > self.spec.contact_limit:
                self.reflex = Reflex(float(self.data.time), size, self.spec.contact_limit,
                                     self.stop_on_reflex)
                self._held = self.q

    def contact_force(self) -> np.ndarray:
        """The estimated force the world exerts on the arm at the TCP (N, base frame)."""
        return self.observer.force.copy()

    def tcp_position(self) -> np.ndarray:
        """TCP position in the robot's base frame (the mount does not rotate the base)."""
        return self.data.site_xpos[self.index.tcp_site] - self.base

    def tcp_velocity(self) -> np.ndarray:
        mujoco.mj_jacSite(self.model, self.data, self._tcp_jac, None, self.index.tcp_site)
        return self._tcp_jac.dot(self.data.qvel)

    def tcp_quat(self) -> np.ndarray:
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, self.data.site_xmat[self.index.tcp_site])
        return quat
