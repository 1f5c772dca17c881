"""The joint-copy leader (GELLO-style): a scaled replica of the robot, its joints copied.

Simulated: the replica's kinematics are the robot's scaled, a hand drags it, the follower
copies it through the soft controller. On hardware: a read-only Dynamixel chain through the
real driver and SDK against the XM430 emulator on a pseudo-terminal. Both refuse to start
when the leader's pose is far from the follower's, and ramp when it is near.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from acef.assembly.builder import ScriptedPlan, TaskOperator, build_sim_teleop
from acef.assembly.session import run_teleop
from acef.assembly.trial import run_trial
from acef.devices.calibration import LeaderCalibration, calibrate_leader
from acef.devices.dynamixel import DynamixelBus
from acef.devices.replica_hw import open_replica
from acef.emulators.dynamixel import DynamixelEmulator
from acef.errors import InputError
from acef.feedback.spring import FeedbackConfig
from acef.leader.replica import ReplicaChain, ReplicaKinematics, SimulatedReplica, replica_model
from acef.robots import builtin_robots, get_spec
from acef.robots.model import TCP_SITE, RobotIndex, compile_arm
from acef.teleop.joint_copy import (
    MAX_SPEED,
    MAX_START_ERROR,
    RAMP_SPEED,
    JointTargets,
    StartMismatchError,
)

logging.getLogger("acef.teleop").setLevel(logging.ERROR)

PANDA = get_spec("panda")
IDS = tuple(range(1, PANDA.dof + 1))
BUS = {"install_signal_handlers": False, "latency_ms": 5.0}
OFFSETS = np.array([1.0, 2.5, 0.3, 4.0, 5.9, 0.7, 3.3])  # motor angle at joint angle 0 (rad)
DIRECTIONS = (1, -1, 1, 1, -1, 1, -1)


class HandMovedMotors:
    """Unpowered servos that stay where a hand puts them (`MotorPlant`)."""

    def __init__(self, raw: np.ndarray):
        self.raw = np.array(raw, dtype=float)

    def set_goal_currents(self, amps: np.ndarray) -> None:
        pass  # a read-only chain is never driven

    def advance(self, dt: float) -> None:
        pass

    def positions(self) -> np.ndarray:
        return self.raw.copy()

    def velocities(self) -> np.ndarray:
        return np.zeros(self.raw.size)

    def currents(self) -> np.ndarray:
        return np.zeros(self.raw.size)


def raw_for(q: np.ndarray) -> np.ndarray:
    """The motor angles of the replica at joint angles `q` (a turn away on joint 2)."""
    return np.asarray(DIRECTIONS) * np.asarray(q) + OFFSETS + np.array([0, 2 * math.pi, 0, 0,
                                                                        0, 0, 0])


def write_calibration(path: Path) -> Path:
    LeaderCalibration(
        ids=IDS, offsets=tuple(float(o) for o in np.mod(OFFSETS, 2 * math.pi)),
        directions=DIRECTIONS, leader_spec=ReplicaChain.of(PANDA).name,
        model_numbers=(1020,) * len(IDS), baud=4_000_000,
        calibration_pose=tuple(float(x) for x in PANDA.home),
    ).save(path)
    return path


@pytest.mark.parametrize("robot", builtin_robots())
def test_replica_kinematics_are_the_robots_scaled(robot):
    spec = get_spec(robot)
    model = replica_model(spec)
    kinematics = ReplicaKinematics(model)
    arm = compile_arm(spec)
    data = mujoco.MjData(arm)
    index = RobotIndex.find(arm, spec)
    rng = np.random.default_rng(0)
    assert model.nq == spec.dof and model.nu == 0 and model.ngeom == 0  # passive, no parts
    low, high = np.clip(model.jnt_range[:, 0], -3, 3), np.clip(model.jnt_range[:, 1], -3, 3)
    for _ in range(5):
        q = rng.uniform(low, high)
        data.qpos[index.qpos] = q
        mujoco.mj_kinematics(arm, data)
        handle, rotation = kinematics.handle_pose(q)
        tcp = data.site_xpos[arm.site(TCP_SITE).id]
        np.testing.assert_allclose(handle, 2 / 3 * tcp, atol=1e-9)
        np.testing.assert_allclose(rotation, data.site_xmat[arm.site(TCP_SITE).id].reshape(3, 3),
                                   atol=1e-9)


def test_replica_is_passive_friction_holds_it():
    replica = SimulatedReplica(PANDA)
    q0 = replica.q
    for _ in range(300):
        replica.step(np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(replica.q, q0, atol=1e-6)  # no gravity, no motors: it stays
    for _ in range(300):
        replica.step(np.array([0.0, 3.0, 0.0]), np.zeros(3))
    assert replica.handle_position[1] > 0.01 + SimulatedReplica(PANDA).handle_position[1]


def test_mismatched_start_is_refused_in_simulation():
    system = build_sim_teleop("panda", ScriptedPlan(lambda home, table: [(1.0, home, "", 0.0)]),
                              device="joint_copy")
    replica = system.rig.replica
    q = system.follower.q
    q[3] += 1.2 * MAX_START_ERROR
    replica.reset(q)
    loop = type(system.loop)
    with pytest.raises(StartMismatchError, match="joint 4"):
        loop(system.rig, system.follower, system.follower.q, replica.kinematics.handle_pose,
             replica.spec.scale)


def test_joint_copy_has_no_force_cue():
    with pytest.raises(InputError, match="no motors"):
        build_sim_teleop("panda", TaskOperator("force"), "lift", device="joint_copy",
                         feedback=FeedbackConfig(enabled=True))


def test_hand_on_the_replica_lifts_the_cube():
    """The same operator policy, on the joint-copy device: the follower copies the replica."""
    system = build_sim_teleop("panda", TaskOperator("vision"), "lift", device="joint_copy",
                              seed=3)
    result = run_trial(system, 15.0)
    assert result["success"] and result["device"] == "joint_copy", result
    np.testing.assert_allclose(system.follower.q, system.rig.replica.q, atol=0.1)


# --- hardware: a Dynamixel chain through the real driver, on the emulator -------------------


def test_chain_reads_the_replicas_joints(tmp_path):
    q = PANDA.home + np.array([0.2, -0.1, 0.0, 0.3, 0.0, -0.2, 0.1])
    with DynamixelEmulator(IDS, HandMovedMotors(raw_for(q))) as emu:
        replica = open_replica(emu.port, PANDA, calibration_path=write_calibration(
            tmp_path / "cal.json"), **BUS)
        with replica:
            np.testing.assert_allclose(replica.read().q, q, atol=2 * 2 * math.pi / 4096)
            assert all(emu.register(i, "torque_enable") == 0 for i in IDS)  # never driven


def test_hardware_session_refuses_a_mismatched_start_and_ramps_a_near_one(tmp_path):
    calibration = str(write_calibration(tmp_path / "cal.json"))
    far = PANDA.home.copy()
    far[5] -= 1.0
    with (DynamixelEmulator(IDS, HandMovedMotors(raw_for(far))) as emu,
          pytest.raises(StartMismatchError, match="joint 6")):
        run_teleop("panda", emu.port, seconds=0.05, calibration=calibration,
                   leader_type="joint_copy", accept_slow_usb=True)
    near = PANDA.home.copy()
    near[0] += 0.3
    with DynamixelEmulator(IDS, HandMovedMotors(raw_for(near))) as emu:
        result = run_teleop("panda", emu.port, seconds=0.1, calibration=calibration,
                            leader_type="joint_copy", accept_slow_usb=True, rate_hz=100.0)
    assert result.ticks == 10 and result.stopped_by == "time"


def test_a_replica_is_calibrated_in_the_robots_home_pose(tmp_path):
    motors = HandMovedMotors(raw_for(PANDA.home))
    chain = ReplicaChain.of(PANDA)
    q = PANDA.home.copy()
    joints = iter(range(len(IDS)))

    def operator(message: str) -> None:
        """Hold the home pose, then turn each joint positive by 0.4 rad when asked."""
        if message.startswith("Step 2/2"):
            q[next(joints)] += 0.4
            motors.raw = raw_for(q)

    with DynamixelEmulator(IDS, motors) as emu, DynamixelBus(emu.port, IDS, **BUS) as bus:
        calibration = calibrate_leader(bus, operator, tmp_path / "cal.json", spec=chain,
                                       pose=PANDA.home, motions=["turn it"] * len(IDS))
    assert calibration.directions == DIRECTIONS
    np.testing.assert_allclose(calibration.offsets, np.mod(OFFSETS, 2 * math.pi), atol=2e-3)
    assert calibration.leader_spec == "joint_copy_panda"


def test_targets_ramp_to_the_leader_then_follow_it_within_a_bounded_step():
    dt = 0.002
    targets = JointTargets(np.zeros(7), dt)
    leader = np.full(7, 0.3)
    steps = 0
    while targets.ramping:
        before = targets.target.copy()
        after = targets.update(leader)
        assert np.max(np.abs(after - before)) <= RAMP_SPEED * dt + 1e-12
        steps += 1
    assert steps == math.ceil(0.3 / (RAMP_SPEED * dt))
    np.testing.assert_allclose(targets.update(leader + 0.001), leader + 0.001)  # copying now
    jump = targets.update(leader + 1.0)  # a glitch on the bus is not a jump of the robot
    assert np.max(np.abs(jump - (leader + 0.001))) <= MAX_SPEED * dt + 1e-12
