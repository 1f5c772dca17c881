"""The driver, on dynamixel-sdk, against the XM430 emulator over a real pseudo-terminal."""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from conftest import eventually, torque_enables

from acef.devices.dynamixel.bus import (
    USB_SERIAL_SYSFS_ENV,
    BusError,
    BusFault,
    DynamixelBus,
    PortNotFoundError,
    check_latency_timer,
)
from acef.devices.dynamixel.control_table import CURRENT_UNIT_A, XM430
from acef.emulators.dynamixel import DynamixelEmulator
from acef.emulators.motor_plant import FreeMotorPlant

IDS = (1, 2, 3)


@pytest.fixture
def emu() -> Iterator[DynamixelEmulator]:
    plant = FreeMotorPlant(3, initial_positions=[-20.0, 0.5, 30.0])  # multi-turn, both signs
    with DynamixelEmulator(IDS, plant) as e:
        yield e


@pytest.fixture
def bus(emu: DynamixelEmulator) -> Iterator[DynamixelBus]:
    # reply timeouts of ~22 ms (a 10 ms latency timer): a busy machine's late reply is no loss
    with DynamixelBus(emu.port, IDS, watchdog_ms=40, latency_ms=10,
                      install_signal_handlers=False) as b:
        b.configure()
        yield b


def _ticks_until_fault(bus: DynamixelBus, max_ticks: int) -> tuple[BusFault, int]:
    for k in range(1, max_ticks + 1):
        try:
            bus.read_state()
            bus.write_currents([0.1, 0.1, 0.1])
        except BusFault as exc:
            return exc, k
    raise AssertionError(f"no BusFault in {max_ticks} ticks")


def _watchdogs(emu: DynamixelEmulator, ids: tuple[int, ...] = IDS) -> list[int]:
    return [emu.register(i, "bus_watchdog") for i in ids]


def test_scan_finds_the_motors(emu: DynamixelEmulator) -> None:
    with DynamixelBus(emu.port, IDS, install_signal_handlers=False) as bus:
        assert bus.scan(range(6)) == {1: 1020, 2: 1020, 3: 1020}
        assert bus.ping(7) is None
        assert "not a USB serial device" in bus.latency.message


def test_configure_sets_the_registers(emu: DynamixelEmulator, bus: DynamixelBus) -> None:
    for i in IDS:
        assert emu.register(i, "operating_mode") == 0
        assert emu.register(i, "return_delay_time") == 0
        assert emu.register(i, "current_limit") == round(1.0 / CURRENT_UNIT_A)
        assert emu.register(i, "bus_watchdog") == 2  # 40 ms in 20 ms units
        assert emu.register(i, "torque_enable") == 1
        assert bus.read(i, XM430["operating_mode"]) == 0  # and the driver reads them back
    assert bus.armed


def test_state_is_multi_turn_and_signed(bus: DynamixelBus) -> None:
    pos, vel, cur = bus.read_state()
    np.testing.assert_allclose(pos, [-20.0, 0.5, 30.0], atol=2e-3)
    np.testing.assert_allclose(vel, 0.0)
    np.testing.assert_allclose(cur, 0.0)


def test_goal_currents_move_the_motors(emu: DynamixelEmulator, bus: DynamixelBus) -> None:
    p0, _, _ = bus.read_state()
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < 0.2:
        bus.write_currents([0.4, -0.4, 0.0])
        pos, vel, cur = bus.read_state()
    assert pos[0] - p0[0] > 0.05 and vel[0] > 0.5
    assert pos[1] - p0[1] < -0.05 and vel[1] < -0.5
    assert abs(pos[2] - p0[2]) < 1e-3  # 0 A against Coulomb friction: it stays
    np.testing.assert_allclose(cur, [0.4, -0.4, 0.0], atol=CURRENT_UNIT_A)
    bus.write_currents([5.0, -5.0, 0.0])  # beyond the bus's 1 A limit
    _, _, cur = bus.read_state()
    np.testing.assert_allclose(cur, [1.0, -1.0, 0.0], atol=CURRENT_UNIT_A)


def test_eeprom_write_with_torque_on_is_refused(emu: DynamixelEmulator,
                                                bus: DynamixelBus) -> None:
    with pytest.raises(BusError, match=r"refused.*not available"):
        bus.write(1, XM430["operating_mode"], 3)
    assert emu.register(1, "operating_mode") == 0
    bus.torque_off()
    bus.write(1, XM430["operating_mode"], 3)  # with torque off EEPROM is writable
    assert emu.register(1, "operating_mode") == 3


def test_disappearing_motor_faults_and_stays_disarmed(emu: DynamixelEmulator,
                                                      bus: DynamixelBus) -> None:
    for _ in range(20):
        bus.read_state()
        bus.write_currents([0.2, 0.2, 0.2])
    emu.disconnect(2)
    fault, _ = _ticks_until_fault(bus, bus.max_failures)
    # the motors that can hear were switched off
    assert eventually(lambda: torque_enables(emu, (1, 3)) == [0, 0])
    assert fault.motors == (2,) and "[2]" in str(fault) and "rearm()" in str(fault)
    # motor 2 heard nothing for > 40 ms: its bus watchdog stopped it
    assert eventually(lambda: _watchdogs(emu, (2,)) == [-1])
    assert emu.plant.currents()[1] == 0.0
    assert not bus.armed
    with pytest.raises(BusFault, match="not armed"):
        bus.write_currents([0.1, 0.1, 0.1])

    emu.reconnect(2)
    bus.read_state()  # communication is back ...
    time.sleep(0.01)
    assert not bus.armed and torque_enables(emu)[0] == 0  # ... but nothing re-armed by itself
    with pytest.raises(BusFault):
        bus.write_currents([0.1, 0.1, 0.1])
    bus.rearm()
    assert bus.armed and torque_enables(emu) == [1, 1, 1]
    assert emu.register(2, "bus_watchdog") == 2  # the watchdog error was cleared
    bus.write_currents([0.1, 0.1, 0.1])
    bus.read_state()
    assert emu.plant.currents()[1] == pytest.approx(0.1, abs=CURRENT_UNIT_A)


def test_lost_replies_fault_with_torque_off(emu: DynamixelEmulator, bus: DynamixelBus) -> None:
    bus.read_state()
    emu.faults.drop_reply_p = 1.0  # the motors hear the host but their replies are lost
    fault, _ = _ticks_until_fault(bus, bus.max_failures)  # lost replies in a row
    assert eventually(lambda: torque_enables(emu) == [0, 0, 0])
    assert fault.motors == IDS
    with pytest.raises(BusFault, match="still not responding"):
        bus.rearm()
    emu.faults.drop_reply_p = 0.0
    bus.rearm()
    assert torque_enables(emu) == [1, 1, 1]


def test_silent_bus_faults_and_the_watchdog_stops_the_motors(emu: DynamixelEmulator,
                                                             bus: DynamixelBus) -> None:
    bus.write_currents([0.3, 0.3, 0.3])
    bus.read_state()
    emu.faults.silent = True  # the adapter's cable is out: nothing reaches the motors
    fault, _ = _ticks_until_fault(bus, bus.max_failures)
    assert fault.motors == IDS
    assert eventually(lambda: _watchdogs(emu) == [-1, -1, -1])  # nothing heard for > 40 ms
    np.testing.assert_array_equal(emu.plant.currents(), 0.0)


def test_corrupted_replies_fault(emu: DynamixelEmulator, bus: DynamixelBus) -> None:
    emu.faults.corrupt_crc_p = 1.0
    _ticks_until_fault(bus, bus.max_failures)
    assert eventually(lambda: torque_enables(emu) == [0, 0, 0])


def test_occasional_lost_reply_is_tolerated(emu: DynamixelEmulator) -> None:
    # Reply timeouts, watchdog and fault budget sized for a busy machine, where a reply may
    # come late: only the lost replies fail a read.
    with DynamixelBus(emu.port, IDS, watchdog_ms=200, latency_ms=10, fault_budget_s=0.5,
                      install_signal_handlers=False) as bus:
        bus.configure()
        emu.faults.drop_reply_p = 0.05
        for _ in range(100):
            bus.read_state()
            bus.write_currents([0.0, 0.0, 0.0])
        assert bus.armed and bus.stats.read_failures > 0


def test_hardware_error_faults(emu: DynamixelEmulator, bus: DynamixelBus) -> None:
    emu.inject_hardware_error(3, 0x04)  # overheating: the motor shuts itself down
    with pytest.raises(BusFault, match="hardware error") as info:
        bus.read_state()
    assert info.value.motors == (3,)
    with pytest.raises(BusError, match="reboot"):
        bus.rearm()


def test_wrong_model_is_refused(emu: DynamixelEmulator) -> None:
    emu.set_register(2, "model_number", 1060)
    with (DynamixelBus(emu.port, IDS, install_signal_handlers=False) as bus,
          pytest.raises(BusError, match="motor 2 is model 1060")):
        bus.configure()


def test_wrong_baud_rate_is_reported() -> None:
    with (DynamixelEmulator(IDS, baud=57_600) as emu,
          DynamixelBus(emu.port, IDS, install_signal_handlers=False) as bus,
          pytest.raises(BusError, match=r"does not answer.*4000000 baud.*57600")):
        bus.configure()


def test_missing_port_names_itself() -> None:
    with pytest.raises(PortNotFoundError, match=r"/dev/ttyUSB_nope does not exist.*present"):
        DynamixelBus("/dev/ttyUSB_nope").connect()


def test_latency_timer_check_on_a_pty(emu: DynamixelEmulator) -> None:
    info = check_latency_timer(emu.port)
    assert info.ok and info.latency_ms is None


def _latency_timer(root: Path, port: str, value: str) -> Path:
    """A sysfs tree of our own: the adapter behind ``port`` has this latency timer."""
    timer = root / os.path.basename(os.path.realpath(port)) / "latency_timer"
    timer.parent.mkdir(parents=True, exist_ok=True)
    timer.write_text(value)
    return timer


def test_a_slow_latency_timer_is_refused_or_warned_about(
    emu: DynamixelEmulator, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(USB_SERIAL_SYSFS_ENV, str(tmp_path))
    timer = _latency_timer(tmp_path, emu.port, "16\n")
    info = check_latency_timer(emu.port)
    assert (info.latency_ms, info.ok) == (16, False)
    assert "\n" not in info.message and f"`echo 1 | sudo tee {timer}`" in info.message
    with pytest.raises(BusError, match="USB latency timer is 16 ms"):
        DynamixelBus(emu.port, IDS, install_signal_handlers=False).connect()
    assert emu.packets_received == 0
    with (pytest.warns(RuntimeWarning, match="16 ms"),
          DynamixelBus(emu.port, IDS, install_signal_handlers=False,
                       latency_policy="warn") as bus):
        assert bus.latency is not None and bus.latency.latency_ms == 16
        bus.configure()  # works, with reply timeouts sized for the 16 ms timer
    _latency_timer(tmp_path, emu.port, "1\n")
    assert check_latency_timer(emu.port).ok


def test_exit_paths_turn_torque_off(emu: DynamixelEmulator) -> None:
    with DynamixelBus(emu.port, IDS, install_signal_handlers=False) as bus:
        bus.configure()
        assert torque_enables(emu) == [1, 1, 1]
    assert eventually(lambda: torque_enables(emu) == [0, 0, 0])  # context manager
    with pytest.raises(RuntimeError, match="boom"), DynamixelBus(emu.port, IDS) as bus:
        bus.configure()
        raise RuntimeError("boom")
    # exception inside the block
    assert eventually(lambda: torque_enables(emu) == [0, 0, 0])


def test_sigterm_turns_torque_off_and_chains(emu: DynamixelEmulator) -> None:
    seen: list[int] = []

    def handler(signum: int, frame: object) -> None:
        seen.append(signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        with DynamixelBus(emu.port, IDS) as bus:
            bus.configure()
            os.kill(os.getpid(), signal.SIGTERM)
            assert eventually(lambda: torque_enables(emu) == [0, 0, 0])
            assert not bus.armed
            assert seen == [signal.SIGTERM]  # the handler that was there before still ran
        assert signal.getsignal(signal.SIGTERM) is handler  # restored on close
    finally:
        signal.signal(signal.SIGTERM, previous)


@pytest.mark.parametrize("pause_before", ["read", "write"])
def test_host_pause_trips_the_watchdog_and_the_next_tick_says_so(
        emu: DynamixelEmulator, bus: DynamixelBus, pause_before: str) -> None:
    for _ in range(20):
        bus.read_state()
        bus.write_currents([0.1, 0.1, 0.1])
    if pause_before == "write":
        bus.read_state()
    time.sleep(0.12)  # a GC pause: 120 ms of silence against a 40 ms watchdog
    assert eventually(lambda: _watchdogs(emu) == [-1, -1, -1])  # limp
    if pause_before == "write":
        bus.write_currents([0.1, 0.1, 0.1])  # ignored by the motors, and no reply says so
    fault, ticks = _ticks_until_fault(bus, 2)
    assert ticks == 1 and fault.motors == IDS
    message = str(fault)
    assert "bus watchdog tripped on motors [1, 2, 3]" in message
    assert "the host was silent for" in message and "torque is off" in message
    assert "rearm deliberately" in message
    silent_ms = float(message.split("silent for ")[1].split(" ms")[0])
    assert silent_ms >= 110
    assert not bus.armed and eventually(lambda: torque_enables(emu) == [0, 0, 0])
    with pytest.raises(BusFault, match="not armed"):  # no automatic re-arm
        bus.write_currents([0.1, 0.1, 0.1])
    bus.rearm()
    assert [emu.register(i, "bus_watchdog") for i in IDS] == [2, 2, 2]
    for _ in range(20):
        bus.read_state()
        bus.write_currents([0.1, 0.1, 0.1])
    assert bus.armed


def test_a_trip_without_a_visible_host_gap_is_found_by_the_periodic_check(
        emu: DynamixelEmulator) -> None:
    with DynamixelBus(emu.port, IDS, watchdog_ms=40, watchdog_check_every=10,
                      install_signal_handlers=False) as bus:
        bus.configure()
        for _ in range(15):
            bus.read_state()
            bus.write_currents([0.1, 0.1, 0.1])
        emu.set_register(2, "bus_watchdog", -1)  # e.g. instructions lost on the wire
        fault, _ = _ticks_until_fault(bus, 10)
        assert fault.motors == (2,) and "motors [2]" in str(fault)
        assert bus.stats.watchdog_checks >= 2


def test_short_pauses_do_not_fault(emu: DynamixelEmulator) -> None:
    # A 200 ms watchdog, so that a busy machine's late wake-up does not make a pause a trip,
    # and a fault budget over the pause, so that only a trip could fault a late reply.
    with DynamixelBus(emu.port, IDS, watchdog_ms=200, fault_budget_s=0.5,
                      install_signal_handlers=False) as bus:
        bus.configure()
        for _ in range(6):
            bus.read_state()
            bus.write_currents([0.1, 0.1, 0.1])
            time.sleep(0.11)  # over half the watchdog: checked, but nothing tripped
        assert bus.armed and bus.stats.watchdog_checks >= 5
