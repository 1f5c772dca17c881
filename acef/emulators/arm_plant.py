"""A robot arm in its MuJoCo scene, stepped in real time under a controller's law: the body
behind every emulated robot controller (xArm, UR) and stand-in (Franka).

A plant runs on its own thread; `acef.emulators.process` runs a whole emulator in a child
process, so that it has a CPU of its own as a robot's controller does.

The scene is the simulated follower's (`acef.robots.scene.build_scene`: the arm and gripper on
their mount beside the table), so contact with the table is real physics. The law runs after
`mj_step1` at every physics step, with M(q) and the bias forces fresh, and returns the joint
torques the robot's own controller would apply; they are clipped to the motors' limits, and
what was applied is what a controller reports as its joint torques.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

import mujoco
import numpy as np

from acef.robots.model import RobotIndex, as_slice
from acef.robots.scene import ROBOT_PREFIX, TableLayout, build_scene
from acef.robots.spec import RobotSpec

MAX_CATCH_UP_STEPS = 25  # after a stall longer than this many steps the plant skips time
TIMESTEP = 0.002  # 500 Hz: a stiff servo and table contact stay stable, at half the CPU of 1 kHz


class ArmPlant:
    """One robot in its scene. `law(plant)` → arm joint torques, called once per physics step.

    Read and write the plant's state under `lock` while its thread runs (`start`).
    """

    def __init__(self, spec: RobotSpec, layout: TableLayout | None = None,
                 q0: np.ndarray | None = None):
        self.spec = spec
        self.layout = layout or TableLayout(timestep=TIMESTEP)
        self.model = build_scene(spec, self.layout).compile()
        self.data = mujoco.MjData(self.model)
        self.index = RobotIndex.find(self.model, spec, ROBOT_PREFIX)
        self._qpos, self._dof = as_slice(self.index.qpos), as_slice(self.index.dof)
        self._acts = as_slice(self.index.actuators)
        self.base = np.asarray(self.layout.robot_base, dtype=float)
        self.dt = float(self.model.opt.timestep)
        self.lock = threading.RLock()
        self.law: Callable[[ArmPlant], np.ndarray] | None = None
        self.after_step: Callable[[ArmPlant], None] | None = None
        self.tau = np.zeros(spec.dof)  # the torques applied at the last step (N·m)
        self.time = 0.0
        self.skipped_s = 0.0  # real time the plant could not keep up with
        self._acc = np.zeros(self.model.nv)
        self._mass_acc = np.zeros(self.model.nv)
        self._still = mujoco.MjData(self.model)  # qvel stays 0: for gravity alone
        self._thread: threading.Thread | None = None
        self._running = False
        self.lower = self.model.jnt_range[[self.model.joint(ROBOT_PREFIX + j).id
                                           for j in spec.arm_joints], 0].copy()
        self.upper = self.model.jnt_range[[self.model.joint(ROBOT_PREFIX + j).id
                                           for j in spec.arm_joints], 1].copy()
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._qpos] = spec.home if q0 is None else q0
        if spec.gripper is not None and self.index.gripper_actuators.size:
            ctrl = np.asarray(spec.gripper.open)[: self.index.gripper_actuators.size]
            self.data.ctrl[self.index.gripper_actuators] = ctrl
        mujoco.mj_forward(self.model, self.data)

    # ------------------------------------------------------------------ state (copies)
    @property
    def q(self) -> np.ndarray:
        return self.data.qpos[self._qpos].copy()

    @property
    def qd(self) -> np.ndarray:
        return self.data.qvel[self._dof].copy()

    def tcp_position(self) -> np.ndarray:
        """TCP position in the robot's base frame (m)."""
        return self.data.site_xpos[self.index.tcp_site] - self.base

    def tcp_rotation(self) -> np.ndarray:
        return self.data.site_xmat[self.index.tcp_site].reshape(3, 3).copy()

    def external_torque(self) -> np.ndarray:
        """The joint torques of contacts and limits on the arm (N·m): what a controller's
        collision detection sees as the difference between its model and its motors."""
        return self.data.qfrc_constraint[self._dof].copy()

    # --------------------------------------------------------- for laws (after mj_step1)
    def inertial(self, qdd: np.ndarray) -> np.ndarray:
        """M(q)·q̈ on the arm joints (the gripper's joints held still)."""
        self._acc[self._dof] = qdd
        mujoco.mj_mulM(self.model, self.data, self._mass_acc, self._acc)
        return self._mass_acc[self._dof]

    def bias(self) -> np.ndarray:
        """Gravity, Coriolis and centrifugal joint torques c(q, q̇)."""
        return self.data.qfrc_bias[self._dof]

    def gravity(self) -> np.ndarray:
        """Gravity alone, g(q) (N·m): the bias forces at the same q with the arm at rest."""
        still = self._still
        still.qpos[:] = self.data.qpos
        mujoco.mj_kinematics(self.model, still)
        mujoco.mj_comPos(self.model, still)
        mujoco.mj_comVel(self.model, still)
        mujoco.mj_rne(self.model, still, 0, self._mass_acc)
        return self._mass_acc[self._dof].copy()

    # ------------------------------------------------------------------------ stepping
    def step(self) -> None:
        """One physics step under the law (no law: motors off)."""
        mujoco.mj_step1(self.model, self.data)
        tau = self.law(self) if self.law is not None else np.zeros(self.spec.dof)
        np.clip(tau, -self.index.torque_limits, self.index.torque_limits, out=self.tau)
        self.data.ctrl[self._acts] = self.tau
        mujoco.mj_step2(self.model, self.data)
        self.time += self.dt
        if self.after_step is not None:
            self.after_step(self)

    def start(self) -> None:
        """Step in real time on a thread of its own until `close`."""
        self._running = True
        self._thread = threading.Thread(target=self._run, name="arm-plant", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._running = False
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def _run(self) -> None:
        start = time.perf_counter()
        steps = 0
        while self._running:
            due = int((time.perf_counter() - start) / self.dt) - steps
            if due > MAX_CATCH_UP_STEPS:
                skipped = due - MAX_CATCH_UP_STEPS
                start += skipped * self.dt
                self.skipped_s += skipped * self.dt
                due = MAX_CATCH_UP_STEPS
            for _ in range(due):
                with self.lock:
                    self.step()
                steps += 1
            wake = start + (steps + 1) * self.dt
            time.sleep(max(0.0, wake - time.perf_counter()))


class StiffServo:
    """A position-controlled arm's joint servo (xArm servo mode, UR servoJ). The latest
    target is interpolated linearly over the time since the previous one (a controller spreads
    the stream over its faster servo loop),
    smoothed by a critically damped filter of `smoothing_hz` (so a late command is no torque
    spike), and tracked by a stiff computed-torque law of bandwidth `hz`."""

    def __init__(self, q: np.ndarray, hz: float = 12.0, damping_ratio: float = 0.9,
                 smoothing_hz: float = 10.0):
        w = 2.0 * math.pi * hz
        self.kp, self.kd = w * w, 2.0 * damping_ratio * w
        self.ws = 2.0 * math.pi * smoothing_hz
        self.hold(q)

    def hold(self, q: np.ndarray) -> None:
        self.target = np.array(q, dtype=float)  # the latest command
        self.reference = self.target.copy()  # the linear interpolation towards it
        self.velocity = np.zeros_like(self.target)
        self.smooth = self.target.copy()  # the smoothed reference the servo tracks
        self.smooth_velocity = np.zeros_like(self.target)
        self._remaining = 0.0

    def command(self, target: np.ndarray, duration: float) -> None:
        self.velocity = (target - self.reference) / duration
        self.target = np.array(target, dtype=float)
        self._remaining = duration

    def __call__(self, plant: ArmPlant) -> np.ndarray:
        dt = plant.dt
        if self._remaining > 0.0:
            step = min(dt, self._remaining)
            self.reference += self.velocity * step
            self._remaining -= step
        else:
            self.reference[:] = self.target
            self.velocity[:] = 0.0
        ws = self.ws
        acc_ref = (ws * ws * (self.reference - self.smooth)
                   + 2.0 * ws * (self.velocity - self.smooth_velocity))
        self.smooth_velocity += acc_ref * dt
        self.smooth += self.smooth_velocity * dt
        q, qd = plant.data.qpos[plant.index.qpos], plant.data.qvel[plant.index.dof]
        acc = (acc_ref + self.kp * (self.smooth - q)
               + self.kd * (self.smooth_velocity - qd))
        return plant.inertial(acc) + plant.bias()
