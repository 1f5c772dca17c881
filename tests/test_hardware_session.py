"""The hardware session end to end: `acef teleop` and `acef record` (`run_teleop`,
`record_hardware`) on the XM430 emulator and the IMU emulators, ptys, through the real drivers.

A slow USB adapter is played by a sysfs tree of the test's own (`ACEF_USB_SERIAL_SYSFS`) whose
latency timer reads 16 ms, the FTDI default. A subprocess opens the in-process emulator's pty
by its path, like any serial device; in its own interpreter the loop does not wait on the
emulators' threads for the GIL, as with real devices.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pytest
from conftest import eventually, torque_enables

from acef.devices.calibration import LeaderCalibration
from acef.devices.dynamixel.bus import USB_SERIAL_SYSFS_ENV
from acef.emulators.dynamixel import DynamixelEmulator
from acef.emulators.imu import (
    Bno055Emulator,
    Bno08xRvcEmulator,
    PtyEmulator,
    Wt901Emulator,
)
from acef.emulators.leader_plant import LeaderPlant, holding_hand
from acef.leader.sim import SimulatedLeader

IDS = (1, 2, 3)
START = np.array([0.0, 0.3, 0.4])
IMUS: dict[str, Callable[..., PtyEmulator]] = {
    "wt901": Wt901Emulator,
    "bno055": Bno055Emulator,
    "bno08x-rvc": Bno08xRvcEmulator,
}
# Three bus watchdog periods (100 ms): armed first, the motors would go limp while it waits.
IMU_SLOW_START_S = 0.3
STARVED = "no reply to the state sync read"
Run = TypeVar("Run", bound=tuple[subprocess.CompletedProcess[str], Any])


@pytest.fixture
def leader(tmp_path: Path) -> Iterator[tuple[DynamixelEmulator, Path]]:
    """The emulated leader, held still by a hand, and its calibration file."""
    sim = SimulatedLeader(timestep=0.001)
    sim.reset(START)
    plant = LeaderPlant(sim, tip_force=holding_hand(START))
    calibration = LeaderCalibration(
        ids=IDS, offsets=(0.0, 0.0, 0.0), directions=(1, 1, 1),
        leader_spec=sim.arm.spec.name, model_numbers=(1020,) * 3, baud=4_000_000,
    )
    path = calibration.save(tmp_path / "leader.json")
    with DynamixelEmulator(IDS, plant) as emulator:
        yield emulator, path


def _slow_usb(tmp_path: Path, port: str, latency_ms: int) -> tuple[dict[str, str], Path]:
    """An environment whose sysfs says the adapter behind `port` has this latency timer."""
    root = tmp_path / "usb-serial"
    timer = root / os.path.basename(os.path.realpath(port)) / "latency_timer"
    timer.parent.mkdir(parents=True)
    timer.write_text(f"{latency_ms}\n")
    return {**os.environ, USB_SERIAL_SYSFS_ENV: str(root)}, timer


def _acef(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    """`acef` in its own process: the emulators here do not share the loop's interpreter."""
    return subprocess.run([sys.executable, "-m", "acef.cli", *args], capture_output=True,
                          text=True, timeout=180, env=env)


def _unless_starved(attempt: Callable[[], Run]) -> Run:
    """`attempt()`, run again (three tries in all) while the driver faults because the emulator
    here got no CPU in time: on a loaded machine its thread can miss the driver's fault budget
    (3 replies lost in a row, or none for 50 ms), and faulting then is the driver doing its job.
    Any other outcome, a tripped bus watchdog included, is returned at once."""
    for _ in range(2):
        result = attempt()
        if STARVED not in result[0].stderr:
            return result
    return attempt()


def test_teleop_refuses_a_slow_usb_adapter_unless_accepted(tmp_path, leader) -> None:
    emulator, calibration = leader
    env, timer = _slow_usb(tmp_path, emulator.port, 16)
    args = ("teleop", "--leader", emulator.port, "--calibration", str(calibration),
            "--seconds", "0.3", "--view", "none")
    refused = _acef(*args, env=env)
    assert refused.returncode == 2, refused.stderr
    lines = refused.stderr.splitlines()
    assert "USB latency timer is 16 ms" in lines[0], lines
    assert f"`echo 1 | sudo tee {timer}`" in lines[0], lines
    assert lines[1:] == ["leader torque is off; the follower holds."], lines
    assert emulator.packets_received == 0  # refused before a byte went out on the bus
    assert torque_enables(emulator) == [0, 0, 0]

    accepted, _ = _unless_starved(lambda: (_acef(*args, "--accept-slow-usb", env=env), None))
    assert accepted.returncode == 0, accepted.stderr
    assert "USB latency timer is 16 ms" in accepted.stderr  # the warning
    assert "150 ticks" in accepted.stdout, accepted.stdout  # 0.3 s at 500 Hz
    assert emulator.packets_received > 150
    assert eventually(lambda: torque_enables(emulator) == [0, 0, 0])


def test_record_refuses_a_slow_usb_adapter(tmp_path, leader) -> None:
    emulator, calibration = leader
    env, timer = _slow_usb(tmp_path, emulator.port, 16)
    out = tmp_path / "data"
    run = _acef("record", "--leader", emulator.port, "--calibration", str(calibration),
                "--out", str(out), env=env)
    assert run.returncode == 2, run.stderr
    (line,) = run.stderr.splitlines()
    assert line.startswith("acef: error: ") and "USB latency timer is 16 ms" in line
    assert f"`echo 1 | sudo tee {timer}`" in line
    assert emulator.packets_received == 0
    assert not out.exists()  # nothing recorded, nothing half-written


@pytest.mark.parametrize("kind", IMUS)
def test_session_arms_the_leader_after_a_slow_imu(kind: str, leader) -> None:
    """The IMU's first orientation comes 0.3 s after it is opened: with the motors armed first
    their 100 ms bus watchdog would trip (a `BusFault` on the first tick); armed last, the
    session starts, ticks and reports, and leaves torque off."""
    emulator, calibration = leader

    def attempt() -> tuple[subprocess.CompletedProcess[str], PtyEmulator]:
        with IMUS[kind](start_delay_s=IMU_SLOW_START_S) as imu:
            return _acef("teleop", "--leader", emulator.port, "--calibration", str(calibration),
                         "--imu", imu.port, "--imu-kind", kind, "--seconds", "0.4",
                         "--view", "none"), imu

    run, imu = _unless_starved(attempt)
    assert run.returncode == 0, run.stderr
    # the emulator saw the port open and went through its slow start to real orientations
    assert imu.opened_at is not None and imu.last_orientation is not None
    ticks, loop, *stages = run.stdout.splitlines()
    assert ticks.startswith("200 ticks in ") and ticks.endswith("stopped by time")  # 0.4 s
    assert "deadline" in loop, loop
    assert any(line.split()[0] == "ik" for line in stages), stages
    assert eventually(lambda: torque_enables(emulator) == [0, 0, 0])


def test_a_stale_imu_mid_session_stops_it_with_torque_off(leader) -> None:
    """Every kind's reader reports staleness alike (test_imu_reader); here the session stops."""
    emulator, calibration, kind = *leader, "wt901"

    def attempt() -> tuple[subprocess.CompletedProcess[str], PtyEmulator]:
        with IMUS[kind]() as imu:
            done = threading.Event()

            def pause_once_armed() -> None:
                def armed() -> bool:
                    return done.is_set() or torque_enables(emulator) == [1, 1, 1]

                if eventually(armed, 120.0):
                    time.sleep(0.2)  # ticking by now
                    imu.pause()

            threading.Thread(target=pause_once_armed, daemon=True).start()
            run = _acef("teleop", "--leader", emulator.port, "--calibration", str(calibration),
                        "--imu", imu.port, "--imu-kind", kind, "--seconds", "20", "--view", "none")
            done.set()
            return run, imu

    run, imu = _unless_starved(attempt)
    assert run.returncode == 2, run.stderr
    *_, error, torque = run.stderr.splitlines()  # after any late-tick warnings: the error
    assert error.startswith(f"acef teleop: {kind} IMU on {imu.port}: last valid sample "), error
    assert torque == "leader torque is off; the follower holds."
    assert eventually(lambda: torque_enables(emulator) == [0, 0, 0])
