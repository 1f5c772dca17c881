"""What the emulated motors drive: a small protocol so a simulated leader arm can plug in."""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

TORQUE_PER_AMP = 1.79  # N·m/A, fit of forum data for the XM430-W350 (a calibration parameter)
FRICTION_TORQUE = 0.23  # N·m, the offset of the same fit, modelled as Coulomb friction
NO_LOAD_SPEED = 46.0 * 2.0 * np.pi / 60.0  # rad/s at 12 V; the current loop saturates beyond


@runtime_checkable
class MotorPlant(Protocol):
    """Physics behind a set of motors, indexed in the emulator's ID order."""

    def set_goal_currents(self, amps: np.ndarray) -> None: ...

    def advance(self, dt: float) -> None: ...

    def positions(self) -> np.ndarray: ...  # rad, multi-turn

    def velocities(self) -> np.ndarray: ...  # rad/s

    def currents(self) -> np.ndarray: ...  # A


class FreeMotorPlant:
    """Unloaded output shafts: inertia, viscous damping and Coulomb friction.

    The current loop is assumed ideal (present current = goal current) up to the no-load
    speed, where the supply voltage would saturate it; the velocity is clamped there.
    Velocity is integrated exactly (exponential decay) in ≤1 ms substeps so any ``dt`` is
    stable. Scalar Python on purpose: for a handful of motors it is faster than numpy, and the
    emulator steps it on every packet.
    """

    def __init__(
        self,
        n: int,
        *,
        inertia: ArrayLike = 0.012,  # kg·m², mostly the rotor reflected through 353.5:1
        damping: ArrayLike = 0.05,  # N·m·s/rad
        torque_per_amp: ArrayLike = TORQUE_PER_AMP,
        friction: ArrayLike = FRICTION_TORQUE,
        initial_positions: ArrayLike = 0.0,
    ) -> None:
        def per_motor(x: ArrayLike) -> list[float]:
            return np.broadcast_to(np.asarray(x, float), (n,)).tolist()

        self.n = n
        self.inertia = per_motor(inertia)
        self.damping = [max(b, 1e-9) for b in per_motor(damping)]
        self.kt = per_motor(torque_per_amp)
        self.friction = per_motor(friction)
        self._q = per_motor(initial_positions)
        self._qd = [0.0] * n
        self._i = [0.0] * n

    def set_goal_currents(self, amps: np.ndarray) -> None:
        self._i = np.asarray(amps, dtype=float).reshape(self.n).tolist()

    def advance(self, dt: float) -> None:
        steps = max(1, math.ceil(dt / 1e-3))
        h = dt / steps
        for k in range(self.n):
            q, qd = self._q[k], self._qd[k]
            J, b, fc = self.inertia[k], self.damping[k], self.friction[k]
            tau = self.kt[k] * self._i[k]
            decay = math.exp(-b * h / J)
            for _ in range(steps):
                if qd == 0.0 and abs(tau) <= fc:
                    continue  # static friction holds
                direction = math.copysign(1.0, qd if qd != 0.0 else tau)
                qd_ss = (tau - fc * direction) / b
                new = qd_ss + (qd - qd_ss) * decay
                q += qd_ss * h + (qd - qd_ss) * (1.0 - decay) * J / b
                if new * direction < 0.0 and abs(tau) <= fc:
                    new = 0.0  # friction stops the motion; it cannot reverse it
                qd = max(-NO_LOAD_SPEED, min(NO_LOAD_SPEED, new))
            self._q[k], self._qd[k] = q, qd

    def positions(self) -> np.ndarray:
        return np.array(self._q)

    def velocities(self) -> np.ndarray:
        return np.array(self._qd)

    def currents(self) -> np.ndarray:
        return np.array(self._i)
