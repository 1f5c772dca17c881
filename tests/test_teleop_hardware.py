"""The closed loop through the real drivers: dynamixel-sdk → pty → XM430 emulator → leader.

The emulated motors are backed by the simulated leader with the simulated operator's hand on
it, stepped in lockstep with the loop, so the only difference from the pure simulation is
the hardware path itself: calibration, unit conversions, quantisation, the current model.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
from conftest import eventually, torque_enables

from acef.assembly.builder import ScriptedPlan, build_sim_teleop, scripted_operator, start_tip
from acef.devices.calibration import LeaderCalibration
from acef.devices.leader_hw import open_leader
from acef.emulators.dynamixel import DynamixelEmulator
from acef.emulators.leader_plant import LeaderPlant
from acef.ik import AugmentedIK
from acef.leader.sim import SimulatedLeader
from acef.retarget import Clutch, WorkspaceMap
from acef.robots import get_spec
from acef.robots.scene import TableLayout
from acef.sim.follower import SimFollower
from acef.teleop.loop import TeleopLoop
from acef.teleop.session import FixedOrientation

LAYOUT = TableLayout()
TABLE = LAYOUT.table_top_in_base
OFFSETS = (0.3, -1.2 + 2 * math.pi, 2.0)  # how the horns happen to sit on the motors
DIRECTIONS = (1, -1, 1)


def press_plan(home, table):
    c = np.array([home[0], 0.0, table])
    return [(1.0, c + [0, 0, 0.03], "approach", 1.0), (0.8, c - [0, 0, 0.04], "press", 1.0),
            (0.8, c - [0, 0, 0.04], "hold", 1.0)]


def _felt_in_hold(loop, operator, workspace, seconds: float) -> np.ndarray:
    felt = []
    for _ in range(round(seconds / loop.dt)):
        loop.tick()
        if operator.label == "hold":
            felt.append(workspace.direction_to_robot(operator.hand.felt_force))
    return np.mean(felt[-400:], axis=0)


def test_emulated_hardware_path_gives_the_same_contact_cue(tmp_path):
    spec = get_spec("panda")
    # the pure simulation
    system = build_sim_teleop(spec, ScriptedPlan(press_plan))
    duration = system.duration
    pure = _felt_in_hold(system.loop, system.operator, system.workspace, duration)

    # the same operator on the emulated Dynamixel leader
    follower = SimFollower(spec)
    ik = AugmentedIK(spec)  # built before the leader arms its bus watchdog
    home_tcp = ik.tcp_pose()[0]
    sim = SimulatedLeader(timestep=0.001)
    start = sim.arm.pose_for_tip(start_tip(home_tcp, TABLE, 1.5))
    sim.reset(start)
    operator = scripted_operator(
        ScriptedPlan(press_plan), WorkspaceMap.anchored(sim.arm.fk(start), home_tcp, 1.5),
        sim.arm.fk(start), TABLE, home_tcp,
    )
    plant = LeaderPlant(
        sim, offsets=OFFSETS, directions=DIRECTIONS,
        tip_force=lambda s: operator.force(s.tip_position, s.tip_velocity, 0.001),
    )
    calibration = LeaderCalibration(
        ids=(1, 2, 3), offsets=tuple(o % (2 * math.pi) for o in OFFSETS), directions=DIRECTIONS,
        leader_spec=sim.arm.spec.name, model_numbers=(1020, 1020, 1020), baud=4_000_000,
    )
    path = calibration.save(tmp_path / "leader.json")
    with (
        DynamixelEmulator((1, 2, 3), plant, lockstep_s=0.001) as emulator,
        # generous reply timeouts: this test is about the cue, not fault timing (tested in
        # test_dynamixel_bus), and the in-process emulator shares a loaded CI machine
        open_leader(
            emulator.port, calibration_path=path, install_signal_handlers=False,
            latency_ms=10.0, max_failures=50, fault_budget_s=2.0,
        ) as leader,
    ):
        np.testing.assert_allclose(leader.read().q, start, atol=3e-3)
        workspace = WorkspaceMap.anchored(sim.arm.fk(leader.read().q), home_tcp, 1.5)
        loop = TeleopLoop.anchored(leader, sim.arm, FixedOrientation(), follower, ik,
                                   Clutch(workspace))
        emulated = _felt_in_hold(loop, operator, workspace, duration)
        loop.stop()
        # the torque off is a broadcast without a reply: the emulator applies it a moment later
        limp = eventually(lambda: torque_enables(emulator) == [0, 0, 0])
    assert pure[2] > 0.5, pure
    assert abs(emulated[2] - pure[2]) < 0.2 * pure[2], (emulated, pure)
    assert limp


def test_teleop_cli_sim_and_missing_calibration():
    run = subprocess.run(
        [sys.executable, "-m", "acef.cli", "teleop", "--seconds", "0.5"],
        capture_output=True, text=True, timeout=120,
    )
    assert run.returncode == 0, run.stderr
    assert "ticks" in run.stdout and "ik" in run.stdout
    run = subprocess.run(
        [sys.executable, "-m", "acef.cli", "teleop", "--leader", "/dev/null",
         "--calibration", "/nonexistent/leader.json"],
        capture_output=True, text=True, timeout=60,
    )
    assert run.returncode == 2
    assert "acef calibrate leader --port /dev/null" in run.stderr
    assert "torque is off" in run.stderr
