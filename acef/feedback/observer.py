"""The contact force from the follower's own motion: a generalized-momentum observer.

De Luca's observer needs no force sensor and no acceleration: with p = M(q)·q̇ the arm's
momentum, ṗ = τ_motor + τ_ext + τ_free + Ṁ·q̇ (τ_free: passive minus bias forces of the
nominal model), so the residual

    r_k = K·(p_k − p_0 − Σ_j [(τ_motor,j + τ_free,j + r_{j−1})·dt + (M_j − M_{j−1})·q̇_j])

follows the external joint torque τ_ext through a first-order lag of time constant 1/K. The
force at the TCP solves Jᵀ·W = r (damped least squares, the wrench's linear part), low-passed
once more against the velocity noise. What the
model gets wrong (mass, friction it does not know) appears in r too: the residual averaged
while the arm holds still at start is its tare, subtracted from then on.

Inputs are what every arm reports: measured q and q̇ and the torque its controller commanded.
The model is the robot spec's nominal one (`acef.robots.dynamics.ArmModel`), never the
simulator's contact data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from acef.errors import InputError
from acef.robots.dynamics import ArmModel


@dataclass(frozen=True)
class ObserverConfig:
    """`gain`: 1/s, the observer's bandwidth (150: a 7 ms time constant). `tare_s`: how long
    the arm holds its start pose before the estimate reads; the residual's mean over the
    second half of it is the tare.
    `damping`: of the least-squares solve at the TCP, near singular poses.
    `smoothing_s`: a first-order low-pass on the force: the measured velocity's noise enters
    the residual unfiltered, scaled by gain·M, and this takes most of it out for 10 ms of lag.
    """

    gain: float = 150.0
    smoothing_s: float = 0.01
    tare_s: float = 0.3
    damping: float = 1e-3

    def __post_init__(self) -> None:
        for name in ("gain", "smoothing_s", "tare_s", "damping"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"observer {name} must be a positive number, got {value}")


class MomentumObserver:
    """τ_ext and the contact force at the TCP (N, the arm's base frame) from q, q̇ and τ."""

    def __init__(self, arm: ArmModel, dt: float, config: ObserverConfig | None = None):
        self.arm = arm
        self.dt = dt
        self.config = config or ObserverConfig()
        n = arm.spec.dof
        self._n = n
        self.residual = np.zeros(n)
        self.tare = np.zeros(n)
        self.force = np.zeros(3)
        self._tare_ticks = max(1, round(self.config.tare_s / dt))
        self._ticks = 0
        self._tare_sum = np.zeros(n)
        self._bias_sum = np.zeros(n)
        self.gravity_scale = 0.0  # κ: the model's bias torque is off by κ·bias (the tare's fit)
        self._integral = np.zeros(n)
        self._p0 = np.zeros(n)
        self._mass = np.zeros((n, n))
        self._damping = np.eye(6) * self.config.damping
        self._normal = np.zeros((6, 6))
        self._rhs = np.zeros(6)
        self._wrench = np.zeros(6)
        self._blend = 1.0 - math.exp(-dt / self.config.smoothing_s)

    @property
    def tared(self) -> bool:
        return self._ticks >= self._tare_ticks

    def reset(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Start again from this state (and take a fresh tare)."""
        self._mass, _ = self.arm.momentum_terms(q, qd)
        self._p0 = self._mass @ qd
        self._integral[:] = 0.0
        self.residual[:] = 0.0
        self.tare[:] = 0.0
        self.force = np.zeros(3)
        self._tare_sum[:] = 0.0
        self._bias_sum[:] = 0.0
        self.gravity_scale = 0.0
        self._ticks = 0

    def _take_tare(self) -> None:
        """At rest the residual is the model's error: mostly its gravity off by a share of
        itself (a heavier or lighter arm), fitted as κ·(model's bias torque) so that it is
        taken out at every pose, not just this one; what the fit leaves is a constant."""
        count = self._tare_ticks - self._tare_ticks // 2
        residual, free = self._tare_sum / count, self._bias_sum / count
        norm = float(free @ free)
        self.gravity_scale = float(residual @ free) / norm if norm > 1e-12 else 0.0
        self.tare = residual - self.gravity_scale * free

    def update(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """One control period's measured state and the torque commanded over it → the
        contact force on the robot at the TCP (zero until the tare is taken)."""
        mass, free = self.arm.momentum_terms(q, qd)
        self._integral += (tau + free + self.residual) * self.dt + (mass - self._mass) @ qd
        self._mass = mass
        self.residual = self.config.gain * (mass @ qd - self._p0 - self._integral)
        self._ticks += 1
        if self._ticks <= self._tare_ticks:
            if 2 * self._ticks > self._tare_ticks:  # the first half holds the observer's rise
                self._tare_sum += self.residual
                self._bias_sum += free
            if self._ticks == self._tare_ticks:
                self._take_tare()
            return self.force
        phantom = self.tare + self.gravity_scale * free
        jac = self.arm.jacobian()
        normal = self._normal  # J·Jᵀ + λ·I, solved by MuJoCo's Cholesky (half numpy's cost)
        np.matmul(jac, jac.T, out=normal)
        normal += self._damping
        mujoco.mju_cholFactor(normal, 0.0)
        np.matmul(jac, self.residual - phantom, out=self._rhs)
        mujoco.mju_cholSolve(self._wrench, normal, self._rhs)
        self.force = self.force + self._blend * (self._wrench[:3] - self.force)
        return self.force
