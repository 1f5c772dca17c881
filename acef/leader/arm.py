"""Analytic model of the 3-DoF leader: kinematics, gravity, friction and motor conversions.

It runs inside the haptic loop (500 Hz–1 kHz, next to bus I/O), so it is closed-form scalar
math on three joints instead of a MuJoCo call; the MJCF in `mjcf.py` is generated from the same
spec and the tests hold the two equal.

Sign conventions: `gravity_torque(q)` and `friction_torque(qd)` are the motor torques that
*cancel* gravity and friction (gravity_torque equals MuJoCo's `qfrc_bias` at rest), so a
compensating command is their sum. Physically, friction acts on the joint as `-friction_torque`.
"""

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from acef.leader.spec import LeaderSpec, load_leader_spec

GRAVITY = 9.81
"""m/s², along -z of the leader base frame; the MJCF is written with the same value."""

_NEWTON_MAX_ITERATIONS = 10
_NEWTON_TOL = 1e-15  # N·m

WORKING_POSE = (0.0, 0.3, 0.3)
"""rad: a pose in the middle of the arm's working range (tip forward, elbow bent), from which
inverse kinematics reaches every point of the workspace without crossing a singularity."""


class LeaderArm:
    """Closed-form model of one leader arm (tip position, Jacobian, gravity, friction, current)."""

    def __init__(self, spec: LeaderSpec | None = None) -> None:
        self.spec = spec if spec is not None else load_leader_spec()
        g, links = self.spec.geometry, self.spec.links
        motor, fr = self.spec.motor, self.spec.friction
        self._h, self._l1, self._l2 = g.base_height, g.upper_arm, g.forearm
        # Gravity: only the in-plane (x, z) COM coordinates of the two pitching links enter,
        # weighted by m·g; the yaw link's never do (its axis is parallel to gravity).
        m1, m2 = links.upper_arm.mass, links.forearm.mass
        c1, c2 = links.upper_arm.com, links.forearm.com
        self._g1x, self._g1z = GRAVITY * m1 * c1[0], GRAVITY * m1 * c1[2]
        self._g2x, self._g2z = GRAVITY * m2 * c2[0], GRAVITY * m2 * c2[2]
        self._g2l = GRAVITY * m2 * g.upper_arm
        self._coulomb = np.array(fr.coulomb)
        self._viscous = np.array(fr.viscous)
        self._inv_vs = 1.0 / fr.smoothing_velocity
        self._limit = motor.torque_limit
        self._kt, self._tau0 = motor.torque_constant, motor.torque_offset
        self._inv_blend = 1.0 / motor.torque_offset_blend
        self.joint_lower = np.array(self.spec.joints.lower)
        self.joint_upper = np.array(self.spec.joints.upper)

    @property
    def torque_limit(self) -> float:
        """Largest |torque| (N·m) any joint is ever commanded."""
        return self._limit

    def fk(self, q: ArrayLike) -> NDArray[np.float64]:
        """Tip position (m) in the leader base frame."""
        q0, q1, q2 = float(q[0]), float(q[1]), float(q[2])
        s1, c1 = math.sin(q1), math.cos(q1)
        s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
        r = self._l1 * s1 + self._l2 * c12
        z = self._h + self._l1 * c1 - self._l2 * s12
        return np.array((r * math.cos(q0), r * math.sin(q0), z))

    def jacobian(self, q: ArrayLike) -> NDArray[np.float64]:
        """d tip / d q (3×3, rows x y z): maps joint rates to tip velocity, forces to torques."""
        return self.fk_jacobian(q)[1]

    def fk_jacobian(self, q: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Tip position and Jacobian together; the haptic tick needs both and they share trig."""
        q0, q1, q2 = float(q[0]), float(q[1]), float(q[2])
        s0, c0 = math.sin(q0), math.cos(q0)
        s1, c1 = math.sin(q1), math.cos(q1)
        s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
        l1, l2 = self._l1, self._l2
        r = l1 * s1 + l2 * c12
        z = self._h + l1 * c1 - l2 * s12
        dr1, dz1 = l1 * c1 - l2 * s12, -l1 * s1 - l2 * c12
        dr2, dz2 = -l2 * s12, -l2 * c12
        pos = np.array((r * c0, r * s0, z))
        jac = np.array((
            (-r * s0, dr1 * c0, dr2 * c0),
            (r * c0, dr1 * s0, dr2 * s0),
            (0.0, dz1, dz2),
        ))
        return pos, jac

    def pose_for_tip(self, tip: ArrayLike, q0: ArrayLike = WORKING_POSE) -> NDArray[np.float64]:
        """Joint angles that put the tip at `tip` (damped least squares within the joint limits);
        the nearest reachable pose when `tip` is out of reach."""
        target = np.asarray(tip, dtype=float)
        q = np.array(q0, dtype=float)
        for _ in range(100):
            position, jacobian = self.fk_jacobian(q)
            error = target - position
            if np.linalg.norm(error) < 1e-6:
                break
            step = jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + 1e-4 * np.eye(3), error)
            q = np.clip(q + step, self.joint_lower, self.joint_upper)
        return q

    def gravity_torque(self, q: ArrayLike) -> NDArray[np.float64]:
        """Joint torques (N·m) that hold the arm still against gravity at pose q."""
        q1, q2 = float(q[1]), float(q[2])
        s1, c1 = math.sin(q1), math.cos(q1)
        s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
        t2 = -(self._g2x * c12 + self._g2z * s12)
        t1 = -(self._g1x * c1 + self._g1z * s1) - self._g2l * s1 + t2
        return np.array((0.0, t1, t2))

    def friction_torque(self, qd: ArrayLike) -> NDArray[np.float64]:
        """Torque (N·m) that cancels joint friction at velocity qd: odd, smooth, → Coulomb+viscous.

        tanh instead of sign() keeps the compensation continuous at rest, so it cannot chatter
        when the operator holds the handle still; the price is no true stiction.
        """
        qd = np.asarray(qd, dtype=float)
        return self._coulomb * np.tanh(qd * self._inv_vs) + self._viscous * qd

    def clip_torque(self, tau: ArrayLike) -> NDArray[np.float64]:
        """Saturate to ±torque_limit. NaN stays NaN: a silent 0 would drop the arm (it cancels
        gravity compensation too); the loop and the drivers refuse it instead."""
        return np.minimum(np.maximum(np.asarray(tau, dtype=float), -self._limit), self._limit)

    def torque_to_current(self, tau: ArrayLike) -> NDArray[np.float64]:
        """Motor current (A) for joint torque tau (N·m) under the calibrated model.

        τ = k_t·I − τ₀ (odd in I) needs |I| = (|τ| + τ₀)/k_t; the offset is blended in with
        tanh(τ/blend) so that commands near zero torque do not flip ±τ₀/k_t.
        """
        tau = np.asarray(tau, dtype=float)
        return (tau + self._tau0 * np.tanh(tau * self._inv_blend)) / self._kt

    def current_to_torque(self, current: ArrayLike) -> NDArray[np.float64]:
        """Joint torque (N·m) for motor current (A): the exact inverse of `torque_to_current`.

        f(τ) = τ + τ₀·tanh(τ/blend) is increasing and concave for τ > 0 (convex for τ < 0), so
        Newton started from the dead-band estimate sign(x)·max(|x| − τ₀, 0) ≤ |root| climbs
        monotonically to the root: at most 7 steps to machine precision, usually 2–3.
        """
        x = self._kt * np.asarray(current, dtype=float)
        tau = np.sign(x) * np.maximum(np.abs(x) - self._tau0, 0.0)
        for _ in range(_NEWTON_MAX_ITERATIONS):
            th = np.tanh(tau * self._inv_blend)
            f = tau + self._tau0 * th - x
            if np.max(np.abs(f), initial=0.0) <= _NEWTON_TOL:
                break
            tau = tau - f / (1.0 + self._tau0 * self._inv_blend * (1.0 - th * th))
        return tau
