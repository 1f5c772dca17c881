"""Leader arm: analytic model vs the generated MJCF, friction and motor models, the simulator."""

import mujoco
import numpy as np
import pytest
from numpy.typing import NDArray

from acef.leader import (
    ACTUATOR_NAMES,
    JOINT_NAMES,
    TIP_SITE,
    LeaderArm,
    SimulatedLeader,
    leader_mjcf,
    load_leader_spec,
)

SPEC = load_leader_spec()
ARM = LeaderArm(SPEC)
RNG_SEED = 20240611

# Poses well inside the joint limits, with substantial gravity load on both pitch joints.
HOLD_POSES = [
    np.array([0.0, 0.0, 0.0]),
    np.array([0.5, 0.8, -0.3]),
    np.array([-1.0, -0.3, 0.9]),
    np.array([2.0, 1.2, 0.4]),
]


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(leader_mjcf(SPEC))


def _random_q(n: int, seed: int = RNG_SEED, wide: bool = False) -> NDArray[np.float64]:
    rng = np.random.default_rng(seed)
    if wide:
        return rng.uniform(-np.pi, np.pi, size=(n, 3))
    return rng.uniform(ARM.joint_lower, ARM.joint_upper, size=(n, 3))


def _site(model: mujoco.MjModel, name: str) -> int:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)


# --- MJCF -------------------------------------------------------------------------------------

def test_mjcf_carries_the_spec(model: mujoco.MjModel) -> None:
    links = (SPEC.links.base, SPEC.links.upper_arm, SPEC.links.forearm)
    np.testing.assert_array_equal(model.body_mass[1:], [lk.mass for lk in links])
    np.testing.assert_array_equal(model.body_ipos[1:], [lk.com for lk in links])
    np.testing.assert_array_equal(model.body_inertia[1:], [lk.inertia for lk in links])
    np.testing.assert_allclose(model.dof_armature,
                               SPEC.motor.rotor_inertia * SPEC.motor.gear_ratio**2, rtol=1e-15)
    np.testing.assert_array_equal(model.dof_damping, 0.0)
    np.testing.assert_array_equal(model.dof_frictionloss, 0.0)
    np.testing.assert_array_equal(model.jnt_range, np.stack([ARM.joint_lower, ARM.joint_upper], 1))
    assert model.opt.timestep == 0.001
    lim = SPEC.motor.torque_limit
    np.testing.assert_array_equal(model.actuator_ctrlrange, [[-lim, lim]] * 3)
    for i, (act, joint) in enumerate(zip(ACTUATOR_NAMES, JOINT_NAMES, strict=True)):
        assert mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) == act
        assert int(model.actuator_trntype[i]) == int(mujoco.mjtTrn.mjTRN_JOINT)
        assert mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, model.actuator_trnid[i, 0]) \
            == joint
        assert int(model.actuator_dyntype[i]) == int(mujoco.mjtDyn.mjDYN_NONE)
    np.testing.assert_array_equal(model.actuator_gear[:, 0], 1.0)
    assert model.ngeom > 0
    np.testing.assert_array_equal(model.geom_contype, 0)
    np.testing.assert_array_equal(model.geom_conaffinity, 0)
    assert _site(model, TIP_SITE) >= 0
    assert mujoco.MjModel.from_xml_string(leader_mjcf(SPEC, timestep=0.002)).opt.timestep == 0.002


# --- kinematics -------------------------------------------------------------------------------

def test_fk_matches_mujoco_tip_site(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    tip = _site(model, TIP_SITE)
    np.testing.assert_allclose(ARM.fk(np.zeros(3)),
                               [SPEC.geometry.forearm, 0.0,
                                SPEC.geometry.base_height + SPEC.geometry.upper_arm], atol=1e-15)
    for q in _random_q(200, wide=True):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(ARM.fk(q), data.site_xpos[tip], rtol=0, atol=1e-12)


def test_jacobian_matches_finite_differences_and_jac_site(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    tip = _site(model, TIP_SITE)
    jacp = np.zeros((3, 3))
    eps = 1e-6
    for q in _random_q(100, wide=True):
        jac = ARM.jacobian(q)
        fd = np.column_stack([(ARM.fk(q + eps * e) - ARM.fk(q - eps * e)) / (2 * eps)
                              for e in np.eye(3)])
        np.testing.assert_allclose(jac, fd, rtol=0, atol=1e-8)
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_jacSite(model, data, jacp, None, tip)
        np.testing.assert_allclose(jac, jacp, rtol=0, atol=1e-12)
        pos, jac2 = ARM.fk_jacobian(q)
        np.testing.assert_array_equal(pos, ARM.fk(q))
        np.testing.assert_array_equal(jac2, jac)


# --- gravity ----------------------------------------------------------------------------------

def test_gravity_torque_matches_qfrc_bias_at_rest(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    for q in _random_q(200, wide=True):
        data.qpos[:] = q
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        np.testing.assert_allclose(ARM.gravity_torque(q), data.qfrc_bias, rtol=0, atol=1e-12)
    # Not trivially zero: at home the forearm sticks out horizontally.
    assert abs(ARM.gravity_torque(np.zeros(3))[2]) > 0.05


def _hold(sim: SimulatedLeader, q: NDArray[np.float64], seconds: float, compensate: bool,
          tip_force: NDArray[np.float64] | None = None) -> float:
    """Largest joint drift (rad) while holding pose q with (or without) model compensation."""
    sim.reset(q)
    for _ in range(round(seconds / sim.model.opt.timestep)):
        qn, qd = sim.q, sim.qd
        tau = np.zeros(3)
        if compensate:
            tau = ARM.gravity_torque(qn) + ARM.friction_torque(qd)
            if tip_force is not None:
                tau -= ARM.jacobian(qn).T @ tip_force
        sim.step(tau, tip_force)
    return float(np.max(np.abs(sim.q - q)))


@pytest.mark.parametrize("q", HOLD_POSES, ids=lambda q: np.array2string(q, separator=","))
def test_gravity_compensation_holds_and_its_absence_falls(q: NDArray[np.float64]) -> None:
    sim = SimulatedLeader(SPEC)
    assert _hold(sim, q, 2.0, compensate=True) < 1e-3
    assert _hold(sim, q, 2.0, compensate=False) > 0.05


def test_tip_force_is_applied_at_the_tip_in_world_frame() -> None:
    sim = SimulatedLeader(SPEC)
    force = np.array([1.0, -0.6, 1.5])
    q = HOLD_POSES[1]
    # Cancelling gravity and Jᵀ·F exactly keeps the arm still; gravity alone does not.
    assert _hold(sim, q, 1.0, compensate=True, tip_force=force) < 1e-3
    sim.reset(q)
    for _ in range(1000):
        sim.step(ARM.gravity_torque(sim.q) + ARM.friction_torque(sim.qd), force)
    assert np.max(np.abs(sim.q - q)) > 0.05


# --- friction ---------------------------------------------------------------------------------

def test_friction_is_odd_continuous_and_saturates_to_coulomb() -> None:
    fc = np.array(SPEC.friction.coulomb)
    b = np.array(SPEC.friction.viscous)
    vs = SPEC.friction.smoothing_velocity
    rng = np.random.default_rng(RNG_SEED)
    for qd in rng.normal(scale=5 * vs, size=(100, 3)):
        np.testing.assert_allclose(ARM.friction_torque(-qd), -ARM.friction_torque(qd), atol=0)
    np.testing.assert_array_equal(ARM.friction_torque(np.zeros(3)), 0.0)
    tiny = np.full(3, 1e-9)
    assert np.max(np.abs(ARM.friction_torque(tiny))) < 1e-8
    assert np.max(np.abs(ARM.friction_torque(-tiny))) < 1e-8
    # Shape at the smoothing velocity (guards the scaling) and far beyond it.
    np.testing.assert_allclose(ARM.friction_torque(np.full(3, vs)), fc * np.tanh(1.0) + b * vs)
    for v in (20 * vs, 100 * vs, 3.0):
        fast = np.full(3, v)
        np.testing.assert_allclose(ARM.friction_torque(fast), fc + b * v, rtol=1e-12)
        np.testing.assert_allclose(ARM.friction_torque(-fast), -(fc + b * v), rtol=1e-12)
    grid = np.linspace(-1.0, 1.0, 2001)
    f = np.array([ARM.friction_torque(np.full(3, v))[0] for v in grid])
    assert np.all(np.diff(f) > 0)  # strictly increasing: dissipative, no negative damping


# --- motor ------------------------------------------------------------------------------------

def test_clip_torque_never_exceeds_the_limit() -> None:
    lim = SPEC.motor.torque_limit
    rng = np.random.default_rng(RNG_SEED)
    for tau in rng.normal(scale=10.0, size=(500, 3)):
        before = tau.copy()
        out = ARM.clip_torque(tau)
        np.testing.assert_array_equal(tau, before)  # the caller's array is left alone
        assert np.all(np.abs(out) <= lim)
        inside = np.abs(tau) <= lim
        np.testing.assert_array_equal(out[inside], tau[inside])
        np.testing.assert_array_equal(out[~inside], np.sign(tau[~inside]) * lim)
    out = ARM.clip_torque([np.inf, -np.inf, np.nan])
    np.testing.assert_array_equal(out[:2], [lim, -lim])
    assert np.isnan(out[2])  # not hidden as a 0 that would drop the arm


def test_simulator_clips_motor_torque_and_refuses_nan() -> None:
    sim = SimulatedLeader(SPEC)
    sim.step(np.array([50.0, -50.0, 0.0]))
    lim = SPEC.motor.torque_limit
    np.testing.assert_array_equal(sim.data.ctrl, [lim, -lim, 0.0])
    with pytest.raises(ValueError, match="non-finite motor torque"):
        sim.step(np.array([0.0, 0.0, np.nan]))


def test_current_model_matches_calibration_and_round_trips() -> None:
    m = SPEC.motor
    big = np.array([0.5, 1.0, -1.2])
    # Away from zero it is exactly the calibrated line τ = k_t·I − τ₀ (mirrored for τ < 0).
    np.testing.assert_allclose(ARM.torque_to_current(big),
                               np.sign(big) * (np.abs(big) + m.torque_offset) / m.torque_constant,
                               rtol=1e-12)
    taus = np.concatenate([np.linspace(-4.0, 4.0, 4001), [1e-12, -1e-12, 0.0]])
    currents = ARM.torque_to_current(taus)
    assert np.all(np.diff(currents[:4001]) > 0)
    np.testing.assert_allclose(ARM.current_to_torque(currents), taus, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ARM.torque_to_current(-taus), -currents, atol=0)
    # Holding the safety limit stays far below the 2.3 A stall current.
    assert ARM.torque_to_current(m.torque_limit) < 1.0


# --- simulator --------------------------------------------------------------------------------

def test_one_step_follows_the_rigid_body_equation(model: mujoco.MjModel) -> None:
    """qd⁺ = qd + dt·M⁻¹(clip(τ) − bias − friction + Jᵀ·F) — catches any sign or point error."""
    sim = SimulatedLeader(SPEC)
    ref = mujoco.MjData(model)
    tip = _site(model, TIP_SITE)
    dt = sim.model.opt.timestep
    rng = np.random.default_rng(RNG_SEED)
    mid, half = (ARM.joint_lower + ARM.joint_upper) / 2, (ARM.joint_upper - ARM.joint_lower) / 2
    for _ in range(50):
        q = rng.uniform(mid - 0.8 * half, mid + 0.8 * half)
        qd = rng.normal(scale=0.5, size=3)
        tau = rng.normal(scale=1.0, size=3)
        force = rng.normal(scale=2.0, size=3)
        ref.qpos[:], ref.qvel[:] = q, qd
        mujoco.mj_forward(model, ref)
        M = np.zeros((3, 3))
        mujoco.mj_fullM(model, ref, M)
        jacp = np.zeros((3, 3))
        mujoco.mj_jacSite(model, ref, jacp, None, tip)
        rhs = ARM.clip_torque(tau) - ref.qfrc_bias - ARM.friction_torque(qd) + jacp.T @ force
        qacc = np.linalg.solve(M, rhs)

        sim.reset(q, qd)
        sim.step(tau, force)
        np.testing.assert_allclose(sim.qd, qd + dt * qacc, rtol=0, atol=1e-10)
        np.testing.assert_allclose(sim.q, q + dt * sim.qd, rtol=0, atol=1e-12)


def test_simulator_readings_are_current() -> None:
    sim = SimulatedLeader(SPEC)
    sim.reset(HOLD_POSES[1], np.array([0.3, -0.2, 0.5]))
    push = np.array([0.2, 0.15, -0.1])
    for _ in range(200):
        sim.step(ARM.gravity_torque(sim.q) + push)
    assert sim.time == pytest.approx(200 * 0.001)
    np.testing.assert_allclose(sim.tip_position, ARM.fk(sim.q), atol=1e-12)
    np.testing.assert_allclose(sim.tip_velocity, ARM.jacobian(sim.q) @ sim.qd, atol=1e-12)
    assert np.linalg.norm(sim.qd) > 0.1  # the readings above were of a moving arm
    sim.reset()
    assert sim.time == 0.0
    np.testing.assert_array_equal(sim.q, 0.0)


def test_simulator_refuses_a_timestep_the_friction_cannot_take() -> None:
    with pytest.raises(ValueError, match="timestep"):
        SimulatedLeader(SPEC, timestep=0.05)
