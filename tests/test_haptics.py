"""The leader's torque rendering: compensation holds the arm, forces map through Jᵀ, limits."""

from __future__ import annotations

import numpy as np

from acef.leader import SimulatedLeader
from acef.leader.haptics import HapticRenderer


def test_compensation_alone_holds_the_leader_still_in_any_pose():
    leader = SimulatedLeader()
    renderer = HapticRenderer(leader.arm)
    rng = np.random.default_rng(4)
    for _ in range(4):
        q0 = rng.uniform(leader.arm.joint_lower + 0.2, leader.arm.joint_upper - 0.2)
        leader.reset(q0)
        for _ in range(2000):
            leader.step(renderer.torque(leader.q, leader.qd, np.zeros(3)))
        assert np.max(np.abs(leader.q - q0)) < 1e-3


def test_tip_force_is_rendered_through_the_jacobian_transpose():
    leader = SimulatedLeader()
    renderer = HapticRenderer(leader.arm, friction_compensation=0.0)
    q = np.array([0.3, 0.4, 0.2])
    force = np.array([0.0, 0.0, 1.5])
    tau = renderer.torque(q, np.zeros(3), force) - leader.arm.gravity_torque(q)
    np.testing.assert_allclose(tau, leader.arm.jacobian(q).T @ force, atol=1e-12)


def test_torques_stay_within_the_motor_limit_and_nan_is_not_hidden():
    """A NaN force gives a NaN torque, not a silent 0 that would drop the arm; the loop and
    the drivers refuse it (tests/test_loop_hardening.py, tests/test_leader_hw.py)."""
    leader = SimulatedLeader()
    renderer = HapticRenderer(leader.arm)
    tau = renderer.torque(np.array([0.0, 0.5, 0.5]), np.zeros(3), np.array([100.0, 0, -100.0]))
    assert np.all(np.abs(tau) <= leader.arm.torque_limit)
    tau = renderer.torque(np.array([0.0, 0.5, 0.5]), np.zeros(3), np.array([np.nan, 0, 0]))
    assert np.isnan(tau).any()
