"""The loop survives long sessions and bad values: fixed-memory telemetry, NaN and infinity
never reaching a motor, deadlines and late wake-ups counted, IK failures reported."""

from __future__ import annotations

import os
import time
import tracemalloc

import numpy as np
import pytest

from acef.assembly.builder import ScriptedPlan, build_sim_teleop
from acef.errors import InputError, NonFiniteError
from acef.feedback.spring import FeedbackConfig
from acef.ik.solver import AugmentedIK
from acef.leader.arm import LeaderArm
from acef.leader.haptics import FRICTION_DEADBAND, HapticRenderer
from acef.sim.follower import substeps_for
from acef.teleop.clock import RateClock
from acef.teleop.telemetry import STAGES, StageTimes

XM430_VELOCITY_QUANTUM = 0.229 * 2 * np.pi / 60  # rad/s per count


def _hold(home, table):
    return [(2.0, home, "hold", 0.0)]


@pytest.fixture
def system():
    return build_sim_teleop("panda", ScriptedPlan(_hold), feedback=FeedbackConfig(mode="paper"))


def _resident_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def test_telemetry_keeps_fixed_memory_over_five_million_ticks():
    # A growing array of these rows holds 56 bytes a tick: 5.6 MB over the traced 100 000
    # ticks, 224 MB from the first million to the fifth. The ring holds the same from the start.
    times = StageTimes()
    row = [1e-5] * len(STAGES)
    for _ in range(1_000_000):
        times.add(row)
    base = _resident_bytes()
    tracemalloc.start()
    try:
        for _ in range(100_000):
            times.add(row)
        held, _peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    for _ in range(3_900_000):
        times.add(row)
    grown = _resident_bytes() - base
    assert held < 10_000, held
    assert grown < 20_000_000, grown
    summary = times.summary()
    assert summary["tick"]["ticks"] == 5_000_000
    assert summary["tick"]["median_us"] == pytest.approx(len(STAGES) * 10.0)


def test_telemetry_window_holds_the_latest_ticks_in_order():
    times = StageTimes(window=4)
    for k in range(10):
        times.add([float(k)] * len(STAGES))
    np.testing.assert_array_equal(times.array[:, 0], [6.0, 7.0, 8.0, 9.0])
    assert times.worst_s == pytest.approx(9.0 * len(STAGES))


@pytest.mark.parametrize("where", ["leader", "imu", "follower_speed", "contact", "force"])
def test_a_non_finite_value_stops_the_loop_with_the_leader_safe(system, where):
    loop, rig = system.loop, system.rig
    for _ in range(20):
        loop.tick()
    assert not rig.stopped
    if where == "leader":
        rig.leader.data.qvel[1] = np.nan
    elif where == "imu":
        loop.imu = type("BrokenImu", (), {"orientation": lambda self: np.full(4, np.nan)})()
    elif where == "follower_speed":
        follower = loop.follower
        follower.tcp_velocity = lambda: np.array([np.inf, 0.0, 0.0])
    elif where == "contact":  # the observer cue's input: caught before any cue renders it
        loop.follower.contact_force = lambda: np.array([0.0, np.nan, 0.0])
    else:
        object.__setattr__(loop.cue.config, "stiffness", np.inf)  # inf · 0 = NaN
    commanded = rig._tau.copy()
    with pytest.raises(NonFiniteError) as err:
        loop.tick()
    stage = {"leader": "leader/retarget", "imu": "leader/retarget",
             "follower_speed": "follower", "contact": "follower",
             "force": "feedback/render"}[where]
    assert err.value.stage == stage
    assert "torque is off" in str(err.value)
    assert rig.stopped and np.all(rig._tau == 0.0)  # safe state, not the last command
    assert np.all(np.isfinite(commanded))
    assert loop.cue.held_speed < np.inf  # the infinite speed never reached the factor


def test_friction_compensation_is_quiet_on_quantised_velocities_at_rest():
    arm = LeaderArm()
    renderer = HapticRenderer(arm)
    q = np.array([0.0, 0.3, 0.3])
    currents = []
    for quanta in (-1, 0, 1, 0, -1, 1):
        qd = np.array([quanta, quanta, quanta]) * XM430_VELOCITY_QUANTUM
        currents.append(arm.torque_to_current(renderer.torque(q, qd, np.zeros(3))))
    spread = np.ptp(np.array(currents), axis=0)
    assert np.all(spread < 1e-9), spread  # without the dead band the yaw motor flips ±0.12 A
    # moving: compensation comes back, continuously from the band's edge
    moving = renderer.torque(q, np.array([0.5, 0.0, 0.0]), np.zeros(3))
    just_outside = renderer.torque(q, np.array([FRICTION_DEADBAND + 1e-6, 0, 0]), np.zeros(3))
    assert moving[0] > 0.02 and abs(just_outside[0]) < 1e-4


def test_rates_that_do_not_divide_the_physics_rate_are_refused():
    assert substeps_for(1000.0, 0.001) == 1 and substeps_for(500.0, 0.001) == 2
    assert substeps_for(250.0, 0.001) == 4
    for rate in (700.0, 300.0, 0.0, -5.0):
        with pytest.raises(InputError, match="does not divide the 1000 Hz physics rate"):
            substeps_for(rate, 0.001)


def test_ik_steps_without_a_solution_are_counted(system):
    ik: AugmentedIK = system.loop.ik
    upper = ik.model.jnt_range[ik.model.joint(ik.spec.arm_joints[0]).id, 1]
    q = ik.q.copy()
    q[0] = upper + 0.5  # outside the joint's range: no velocity satisfies the limits
    ik.reset(q)
    before = ik.q.copy()
    ik.step(ik.tcp_pose()[0], ik.tcp_pose()[1], 0.001)
    assert ik.no_solution == 1
    np.testing.assert_array_equal(ik.q, before)  # held
    assert system.loop.telemetry()["ik_no_solution_ticks"] == 1


def test_clock_counts_missed_deadlines_and_their_lateness():
    clock = RateClock(1000.0, realtime=True)
    clock.start()
    for work in (0.0, 0.003, 0.0):
        begin = time.perf_counter()
        while time.perf_counter() - begin < work:
            pass
        clock.wait(work)
    assert clock.misses >= 1
    assert clock.worst_lateness_s >= 0.0019  # 3 ms of work in a 1 ms period


def test_clock_counts_late_wake_ups():
    def late(seconds: float) -> None:  # an OS that hands the thread back 2 ms late
        time.sleep(seconds + 0.002)

    clock = RateClock(1000.0, realtime=True, sleep=late)
    clock.start()
    for _ in range(5):
        clock.wait(0.0)
    assert clock.late_wakeups >= 1
    assert clock.summary()["late_wakeups"] == clock.late_wakeups
