"""The simulated leader arm behind the Dynamixel emulator, so the real driver moves real physics.

Goal currents go through the calibrated current model (`LeaderArm.current_to_torque`) into
`SimulatedLeader`; the motors report their own raw angle, ``direction·q + offset``, not the
joint angle, so a calibration procedure has something to recover (mounting offsets, reversed
motors, a motor that powered up some turns away).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from acef.leader.sim import SimulatedLeader

TipForce = Callable[[SimulatedLeader], ArrayLike | None]
"""An operator's hand: called every physics step with the arm, returns a tip force (N, world)."""


class LeaderPlant:
    """A `MotorPlant` (emulator ID order = joint order) driving the simulated leader.

    ``offsets`` (rad, any real value: multi-turn is fine) and ``directions`` (±1) map joint
    angles to motor angles. ``advance(dt)`` steps the physics in fixed sub-steps of the
    simulator's timestep and carries the remainder, so the physics never sees a variable step.
    Every method takes a lock: the emulator steps the plant from its own thread while a test or
    demo moves the arm from another.
    """

    def __init__(
        self,
        sim: SimulatedLeader | None = None,
        *,
        offsets: ArrayLike = (0.0, 0.0, 0.0),
        directions: ArrayLike = (1, 1, 1),
        tip_force: TipForce | None = None,
    ) -> None:
        self.sim = sim if sim is not None else SimulatedLeader()
        self.arm = self.sim.arm
        self.offsets = np.array(offsets, dtype=float).reshape(3)
        self.directions = np.array(directions, dtype=float).reshape(3)
        if not np.all(np.abs(self.directions) == 1.0):
            raise ValueError(f"directions must be +1 or -1, got {self.directions.tolist()}")
        self.tip_force = tip_force
        self._dt = float(self.sim.model.opt.timestep)
        self._pending = 0.0
        self._amps = np.zeros(3)
        self._tau = np.zeros(3)
        self._lock = threading.Lock()

    # ------------------------------------------------------------------------ MotorPlant
    def set_goal_currents(self, amps: np.ndarray) -> None:
        """Motor currents (A); the joint sees ``direction·τ(I)`` of the calibrated model."""
        with self._lock:
            self._amps = np.asarray(amps, dtype=float).reshape(3).copy()
            self._tau = self.directions * self.arm.current_to_torque(self._amps)

    def advance(self, dt: float) -> None:
        """Step the physics by whole timesteps covering ``dt``; the remainder waits."""
        with self._lock:
            self._pending += dt
            steps = math.floor(self._pending / self._dt + 1e-9)
            self._pending -= steps * self._dt
            for _ in range(steps):
                force = self.tip_force(self.sim) if self.tip_force is not None else None
                self.sim.step(self._tau, force)

    def positions(self) -> np.ndarray:
        """Raw motor angles (rad, multi-turn): direction·q + offset."""
        with self._lock:
            return self.directions * self.sim.data.qpos + self.offsets

    def velocities(self) -> np.ndarray:
        with self._lock:
            return self.directions * self.sim.data.qvel

    def currents(self) -> np.ndarray:
        """The ideal current loop: present current = goal current."""
        with self._lock:
            return self._amps.copy()

    # --------------------------------------------------------------------- sim backdoor
    @property
    def q(self) -> NDArray[np.float64]:
        """True joint angles (rad): what a calibrated driver must read."""
        with self._lock:
            return self.sim.q

    def set_state(self, q: ArrayLike, qd: ArrayLike | None = None) -> None:
        """Teleport the arm to pose q (at rest unless qd), keeping the simulated time."""
        with self._lock:
            d = self.sim.data
            d.qpos[:] = q
            d.qvel[:] = 0.0 if qd is None else qd
            mujoco.mj_step1(self.sim.model, d)

    def hold(self, q: ArrayLike) -> None:
        """Put the arm at q and let the operator's hand hold it there (as during calibration)."""
        self.set_state(q)
        self.tip_force = holding_hand(q)

    def power_cycle(self, turns: ArrayLike) -> None:
        """The motors power up ``turns`` whole revolutions away (their multi-turn count resets)."""
        with self._lock:
            self.offsets = self.offsets + 2.0 * math.pi * np.asarray(turns, dtype=float)


def holding_hand(q_target: ArrayLike, stiffness: float = 5.0, damping: float = 0.5) -> TipForce:
    """A hand that holds the handle at joint pose ``q_target``: the tip force whose joint torque
    is gravity compensation plus a joint-space PD (N·m/rad, N·m·s/rad) toward the target.

    With gravity fed forward the hold has no steady-state error, so a calibration taken while
    the hand holds the arm sees exactly ``q_target``. Defaults are critically damped for the
    reflected rotor inertia (~0.0125 kg·m²). At singular poses (tip on the yaw axis) the
    least-squares force is the best a hand at the tip can do.
    """
    qt = np.array(q_target, dtype=float).reshape(3)

    def force(sim: SimulatedLeader) -> NDArray[np.float64]:
        q, qd = sim.data.qpos, sim.data.qvel
        tau = sim.arm.gravity_torque(q) + stiffness * (qt - q) - damping * qd
        jac_t = sim.arm.jacobian(q).T
        try:
            return np.linalg.solve(jac_t, tau)
        except np.linalg.LinAlgError:
            return np.linalg.lstsq(jac_t, tau, rcond=None)[0]

    return force
