"""The contact force from the follower's own motion: a generalized-momentum observer.

De Luca's observer needs no force sensor and no acceleration: with p = M(q)·q̇ the arm's
momentum, ṗ = τ_motor + τ_ext + τ_free + Ṁ·q̇ (τ_free: passive minus bias forces of the
nominal model), so the residual

    r_k = K·(p_k − p_0 − Σ_j [(τ_motor,j + τ_free,j + r_{j−1})·dt + (M_j − M_{j−1})·q̇_j])

follows the external joint torque τ_ext through a first-order lag of time constant 1/K. The
force at the TCP solves Jᵀ·W = r (damped least squares, the wrench's linear part), low-passed
once more against the velocity noise.

What the model gets wrong appears in r too, and is handled in two ways:
- a wrong mass: at the tare (the arm holds its start pose) the residual is fitted as a share κ
  of the model's own gravity torque, and from then on κ times the model's dynamics
  (gravity, Coriolis and the inertial torque M·q̈ of the measured motion) is taken out at every
  pose. This corrects a uniform mass error fully and a non-uniform one in part.
- friction it does not model: a sliding joint's friction is at most `friction_bound` (N·m), so
  the force is shrunk by what those bounds put at the TCP while the joints slide (their
  velocity low-passed: a joint that jitters in place has friction of both signs, which the
  observer's lag averages out); an arm held still renders even a light touch, an arm in motion
  only what friction cannot explain.

Inputs are what every arm reports: measured q and q̇ and the torque its motors exert. The
model is the robot spec's nominal one (`acef.robots.dynamics.ArmModel`), never the
simulator's contact data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from acef.errors import InputError
from acef.robots.dynamics import ArmModel

# An arm's joint friction, as a bound: 1 % of a joint's torque limit, at least 0.4 N·m (a
# Panda's measured Coulomb friction is 0.5-1 N·m on its 87 N·m joints, ~0.4 on its 12 N·m ones)
FRICTION_SHARE = 0.01
FRICTION_MIN_NM = 0.4


def friction_bound(torque_limits: np.ndarray, share: float = FRICTION_SHARE,
                   minimum: float = FRICTION_MIN_NM) -> np.ndarray:
    """Per-joint Coulomb friction (N·m) for joints with these torque limits: `share` of each
    limit, at least `minimum` (the defaults: the observer's bound)."""
    return np.maximum(share * np.asarray(torque_limits, dtype=float), minimum)


@dataclass(frozen=True)
class ObserverConfig:
    """`gain`: 1/s, the observer's bandwidth (150: a 7 ms time constant; the discrete update
    needs gain·dt < 1). `smoothing_s`: a first-order low-pass on the force: the measured
    velocity's noise enters the residual scaled by gain·M, and this takes most of it out for
    10 ms of lag. `tare_s`: how long the arm holds its start pose before the estimate reads
    (the residual's mean over the second half of it is the tare). `damping`: of the least-
    squares solve at the TCP, near singular poses. `friction_bound`: per joint, N·m (None:
    `friction_bound` of the arm's torque limits); `sliding_speed`: rad/s at which a joint's
    friction counts as sliding."""

    gain: float = 150.0
    smoothing_s: float = 0.01
    tare_s: float = 0.3
    damping: float = 1e-3
    friction_bound: tuple[float, ...] | None = None
    sliding_speed: float = 0.02

    def __post_init__(self) -> None:
        for name in ("gain", "smoothing_s", "tare_s", "damping", "sliding_speed"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"observer {name} must be a positive number, got {value}")
        if self.friction_bound is not None and not all(
                math.isfinite(b) and b >= 0 for b in self.friction_bound):
            raise InputError(f"observer friction_bound must be >= 0 N·m per joint, got "
                             f"{self.friction_bound}")


class MomentumObserver:
    """τ_ext and the contact force at the TCP (N, the arm's base frame) from q, q̇ and τ."""

    def __init__(self, arm: ArmModel, dt: float, config: ObserverConfig | None = None):
        self.arm = arm
        self.dt = dt
        self.config = config or ObserverConfig()
        n = arm.spec.dof
        if self.config.gain * dt >= 1.0:
            raise InputError(f"observer gain {self.config.gain:g}/s is unstable at a {dt:g} s "
                             f"period; use a gain below {0.5 / dt:g}/s")
        bound = (self.config.friction_bound if self.config.friction_bound is not None
                 else friction_bound(arm.index.torque_limits))
        if len(bound) != n:
            raise InputError(f"observer friction_bound has {len(bound)} values for {n} joints")
        self.friction = np.asarray(bound, dtype=float)
        self.residual = np.zeros(n)
        self.tare = np.zeros(n)
        self.gravity_scale = 0.0  # κ: the model's dynamics are off by κ times themselves
        self.force = np.zeros(3)
        self._tare_ticks = max(2, round(self.config.tare_s / dt))
        self._ticks = 0
        self._tare_sum = np.zeros(n)
        self._bias_sum = np.zeros(n)
        self._integral = np.zeros(n)
        self._p0 = np.zeros(n)
        self._mass = np.zeros((n, n))
        self._qd = np.zeros(n)
        self._qdd = np.zeros(n)
        self._sliding = np.zeros(n)  # q̇ low-passed: a joint that jitters in place does not slide
        self._damping = np.eye(6) * self.config.damping
        self._normal = np.zeros((6, 6))
        self._rhs = np.zeros(6)
        self._wrench = np.zeros(6)
        self._jac = np.zeros((6, n))
        self._blend = 1.0 - math.exp(-dt / self.config.smoothing_s)

    @property
    def tared(self) -> bool:
        return self._ticks >= self._tare_ticks

    def reset(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Start again from this state (and take a fresh tare)."""
        self._mass, _ = self.arm.momentum_terms(q, qd)
        self._p0 = self._mass @ qd
        self._qd[:] = qd
        for a in (self._integral, self.residual, self.tare, self._tare_sum, self._bias_sum,
                  self._qdd, self._sliding):
            a[:] = 0.0
        self.force[:] = 0.0
        self.gravity_scale = 0.0
        self._ticks = 0

    def update(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """One control period's measured state and the torque the motors exerted over it →
        the contact force on the robot at the TCP (zero until the tare is taken)."""
        mass, free = self.arm.momentum_terms(q, qd)
        self._integral += (tau + free + self.residual) * self.dt + (mass - self._mass) @ qd
        self._mass = mass
        self.residual = self.config.gain * (mass @ qd - self._p0 - self._integral)
        self._qdd += self._blend * ((qd - self._qd) / self.dt - self._qdd)
        self._qd[:] = qd
        self._sliding += self._blend * (qd - self._sliding)
        self._ticks += 1
        if self._ticks <= self._tare_ticks:
            if 2 * self._ticks > self._tare_ticks:  # the first half holds the observer's rise
                self._tare_sum += self.residual
                self._bias_sum += free
            if self._ticks == self._tare_ticks:
                self._take_tare()
            return self.force
        model_error = self.tare + self.gravity_scale * (free - mass @ self._qdd)
        self._factor()
        force = self._at_tcp(self.residual - model_error)
        friction = self._at_tcp(
            self.friction * np.tanh(np.abs(self._sliding) / self.config.sliding_speed))
        slack = math.sqrt(friction.dot(friction))
        size = math.sqrt(force.dot(force))
        force *= max(size - slack, 0.0) / size if size > 0.0 else 0.0
        self.force += self._blend * (force - self.force)
        return self.force

    def _take_tare(self) -> None:
        """At rest the residual is the model's error: mostly its gravity off by a share of
        itself (a heavier or lighter arm), fitted as κ·(model's bias torque) so that it is
        taken out at every pose, not just this one; what the fit leaves is a constant."""
        count = self._tare_ticks - self._tare_ticks // 2
        residual, free = self._tare_sum / count, self._bias_sum / count
        norm = float(free @ free)
        self.gravity_scale = float(residual @ free) / norm if norm > 1e-12 else 0.0
        self.tare = residual - self.gravity_scale * free

    def _factor(self) -> None:
        """Cholesky of J·Jᵀ + λ·I at this tick's pose (MuJoCo's: half numpy's cost here)."""
        self._jac = jac = self.arm.jacobian()
        np.matmul(jac, jac.T, out=self._normal)
        self._normal += self._damping
        mujoco.mju_cholFactor(self._normal, 0.0)

    def _at_tcp(self, torque: np.ndarray) -> np.ndarray:
        """The force at the TCP whose Jᵀ best explains this joint torque (damped least
        squares on this tick's factor)."""
        np.matmul(self._jac, torque, out=self._rhs)
        mujoco.mju_cholSolve(self._wrench, self._normal, self._rhs)
        return self._wrench[:3].copy()
