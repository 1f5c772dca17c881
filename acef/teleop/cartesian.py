"""Teleoperation without the leader arm: a keyboard or a SpaceMouse gives the EE target.

There is no haptics here, said plainly: nothing pushes back on the operator's hand. The rest
of Algorithm 1 is the same parts as `TeleopLoop`: the augmented IK, the target derivatives,
the follower, and the cue, which still computes the force so the view can
*show* it (an arrow at the TCP) and a recording can store it.

Why a sibling loop and not an option of `TeleopLoop`: the leader's half of a tick (joint
read, tip Jacobian, the spring on the leader, the haptic renderer, the torque command) has
nothing to act on without a leader. A branch in `TeleopLoop.tick` would add work and a second
code path to the 1 kHz leader tick; a fake leader whose joints encode the target would be
limited to the leader's 3-DoF reach and would lie in the recorded `leader/q`. So the input
sits behind the one-method `CartesianInput`, and `CartesianLoop` offers what a session needs
of a loop (`tick`, `telemetry`, `stop`, `clock`, `dt`, `sim_time`, `follower`) and returns the
same `Tick`, with the leader's fields zero.

The spring sees the target as the "tip" through an identity workspace map (scale 1), and the
cue's force is in the robot's base frame.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from acef.control.targets import TargetDerivatives
from acef.errors import NonFiniteError
from acef.feedback.modes import make_cue
from acef.feedback.spring import FeedbackConfig
from acef.ik.solver import AugmentedIK
from acef.retarget.workspace import WorkspaceMap
from acef.teleop.clock import RateClock
from acef.teleop.interfaces import Follower
from acef.teleop.loop import Simulated, Tick
from acef.teleop.telemetry import StageTimes


@dataclass
class CartesianCommand:
    """Where the operator wants the TCP (robot base frame, m; wxyz) and the gripper (0..1)."""

    position: np.ndarray
    quat: np.ndarray
    gripper: float


class CartesianInput(Protocol):
    """A leader-less source of the EE target: called once per tick by the control thread."""

    def command(self, dt: float) -> CartesianCommand: ...

    def reset(self, position: np.ndarray, quat: np.ndarray) -> None:
        """Start again from this pose (the robot's home), gripper open."""


_NO_LEADER = np.zeros(3)


class CartesianLoop:
    """Input → IK → follower → cue (shown, not felt), paced by `clock`."""

    haptics = False

    def __init__(
        self,
        source: CartesianInput,
        follower: Follower,
        ik: AugmentedIK,
        feedback: FeedbackConfig | None = None,
        simulated: Sequence[Simulated] = (),
        clock: RateClock | None = None,
    ):
        self.source = source
        self.follower = follower
        self.ik = ik
        self.workspace = WorkspaceMap(scale=1.0)
        self.cue = make_cue(feedback or FeedbackConfig(), self.workspace, ik.spec.contact_limit)
        self.simulated = list(simulated)
        self.dt = follower.dt
        self.clock = clock or RateClock(1.0 / self.dt, realtime=False)
        self.times = StageTimes()
        self.home = ik.tcp_pose()
        self.derivatives = TargetDerivatives(ik.q, self.dt)
        self.sim_time = 0.0
        source.reset(*self.home)

    def reset(self, q_home: np.ndarray) -> None:
        """The IK and the input back at the robot's home pose (after a follower reset)."""
        self.ik.reset(q_home)
        self.derivatives.reset(self.ik.q)
        self.source.reset(*self.home)

    def tick(self) -> Tick:
        t0 = time.perf_counter()
        command = self.source.command(self.dt)
        target, quat, gripper = command.position, command.quat, command.gripper
        t1 = time.perf_counter()
        if not (math.isfinite(float(target @ target) + float(quat @ quat))
                and math.isfinite(gripper)):
            self.stop()
            raise NonFiniteError("input", "target", np.round(target, 6).tolist())
        t2 = time.perf_counter()
        q_target = self.ik.step(target, quat, self.dt)
        t3 = time.perf_counter()
        self.follower.set_gripper(gripper)
        qd_target, qdd_target = self.derivatives.update(q_target)
        self.follower.step(q_target, qd_target, qdd_target)
        ee = self.follower.tcp_position()
        ee_velocity = self.follower.tcp_velocity()
        contact = self.follower.contact_force()
        if not math.isfinite(float(ee @ ee) + float(ee_velocity @ ee_velocity)
                             + float(contact @ contact)):
            self.stop()
            raise NonFiniteError("follower", "follower TCP", np.round(ee, 6).tolist())
        t4 = time.perf_counter()
        feedback = self.cue.update(target, ee, ee_velocity, target, _NO_LEADER, self.dt,
                                   contact)
        t5 = time.perf_counter()
        for part in self.simulated:
            part.advance(self.dt)
        t6 = time.perf_counter()
        self.times.add((t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, 0.0, t6 - t5))
        self.clock.wait(t6 - t0)
        self.sim_time += self.dt
        return Tick(self.sim_time, _NO_LEADER, _NO_LEADER, target, quat, q_target, gripper,
                    ee, ee_velocity, feedback, _NO_LEADER, t6 - t0)

    def telemetry(self) -> dict:
        """The loop's health, as `TeleopLoop.telemetry` (the leader's stages read the input)."""
        return {
            **self.clock.summary(),
            "ik_no_solution_ticks": self.ik.no_solution,
            "stages": self.times.summary(),
        }

    def stop(self) -> None:
        """Nothing to make safe on the input side; the follower holds its last target."""
