"""The emulator as the stock dynamixel-sdk sees it: control table rules, instructions, watchdog."""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import pytest
from conftest import eventually
from dynamixel_sdk import (
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    GroupBulkRead,
    GroupSyncRead,
    PortHandler,
)
from dynamixel_sdk.protocol2_packet_handler import Protocol2PacketHandler

from acef.devices.dynamixel import control_table as ct
from acef.devices.dynamixel.protocol import ErrorCode
from acef.emulators.dynamixel import DynamixelEmulator
from acef.emulators.motor_plant import FreeMotorPlant, MotorPlant

ACCESS, RANGE, LENGTH, LIMIT = (ErrorCode.ACCESS, ErrorCode.DATA_RANGE, ErrorCode.DATA_LENGTH,
                                ErrorCode.DATA_LIMIT)


Sdk = tuple[DynamixelEmulator, PortHandler, Protocol2PacketHandler]


@pytest.fixture
def sdk() -> Iterator[Sdk]:
    with DynamixelEmulator((1, 2, 3)) as emu:
        port = PortHandler(emu.port)
        port.baudrate = 4_000_000
        assert port.openPort()
        try:
            yield emu, port, Protocol2PacketHandler()
        finally:
            port.closePort()


def test_control_table_layout() -> None:
    t = ct.XM430
    assert (t["present_current"].address, t["present_velocity"].address,
            t["present_position"].address) == (126, 128, 132)
    assert ct.STATE_ADDRESS == 126 and ct.STATE_LENGTH == 10
    assert t["operating_mode"].area is ct.Area.EEPROM and t["torque_enable"].area is ct.Area.RAM
    assert t["present_position"].access == "R" and t["goal_current"].access == "RW"
    assert t["present_position"].decode(b"\xff\xff\xff\xff") == -1
    table = ct.default_table(5)
    assert table[7] == 5 and table[9] == 250 and int.from_bytes(table[0:2], "little") == 1020


def test_unit_conversions() -> None:
    assert ct.raw_to_amps(1193) == pytest.approx(3.209, abs=1e-3)
    assert ct.amps_to_raw([0.5, -10.0]).tolist() == [186, -1193]
    assert ct.raw_to_rad_s(1) == pytest.approx(0.229 * 2 * np.pi / 60)
    assert ct.raw_to_rad(4096) == pytest.approx(2 * np.pi)
    assert ct.rad_to_raw(-2 * np.pi) == -4096


def test_free_plant_is_a_motor_plant() -> None:
    plant = FreeMotorPlant(2)
    assert isinstance(plant, MotorPlant)
    plant.set_goal_currents(np.array([1.0, 0.1]))  # 0.1 A: 0.18 N·m < 0.23 N·m friction
    plant.advance(0.5)
    assert plant.velocities()[0] > 1.0 and plant.velocities()[1] == 0.0
    plant.set_goal_currents(np.zeros(2))
    plant.advance(2.0)
    assert plant.velocities()[0] == 0.0  # friction stops it, never reverses it
    assert plant.positions()[0] > 0.5


def test_ping_and_missing_id(sdk: Sdk) -> None:
    _, port, ph = sdk
    assert ph.ping(port, 2)[:2] == (1020, COMM_SUCCESS)
    assert ph.ping(port, 9)[1] == COMM_RX_TIMEOUT


def test_access_rules(sdk: Sdk) -> None:
    emu, port, ph = sdk
    assert ph.write1ByteTxRx(port, 1, 11, 0) == (COMM_SUCCESS, 0)  # EEPROM, torque off
    assert ph.write2ByteTxRx(port, 1, 38, 500) == (COMM_SUCCESS, 0)  # Current Limit
    assert ph.write1ByteTxRx(port, 1, 64, 1) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 1, 11, 3) == (COMM_SUCCESS, ACCESS)  # EEPROM locked
    assert emu.register(1, "operating_mode") == 0
    assert ph.write4ByteTxRx(port, 1, 132, 0) == (COMM_SUCCESS, ACCESS)  # read-only
    assert ph.write1ByteTxRx(port, 1, 102, 0) == (COMM_SUCCESS, LENGTH)  # half a register
    assert ph.write1ByteTxRx(port, 1, 68, 9) == (COMM_SUCCESS, RANGE)
    assert ph.write2ByteTxRx(port, 1, 102, 1200) == (COMM_SUCCESS, RANGE)  # > motor's range
    assert ph.write2ByteTxRx(port, 1, 102, 600) == (COMM_SUCCESS, LIMIT)  # > Current Limit
    assert ph.write2ByteTxRx(port, 1, 102, 100)[1] == 0


def test_reg_write_action_and_reboot(sdk: Sdk) -> None:
    emu, port, ph = sdk
    assert ph.regWriteTxRx(port, 2, 65, 1, [1]) == (COMM_SUCCESS, 0)
    assert emu.register(2, "led") == 0 and emu.register(2, "registered_instruction") == 1
    ph.action(port, 0xFE)  # a broadcast: no reply, applied a moment later
    assert eventually(lambda: emu.register(2, "led") == 1)
    assert emu.register(2, "registered_instruction") == 0
    ph.write1ByteTxRx(port, 2, 64, 1)
    assert ph.reboot(port, 2) == (COMM_SUCCESS, 0)
    assert emu.register(2, "torque_enable") == 0 and emu.register(2, "led") == 0


def test_sync_and_bulk_read(sdk: Sdk) -> None:
    emu, port, ph = sdk
    emu.plant.set_goal_currents(np.zeros(3))
    sync = GroupSyncRead(port, ph, 126, 10)
    for i in (3, 1):
        sync.addParam(i)
    assert sync.txRxPacket() == COMM_SUCCESS
    assert sync.getData(3, 132, 4) == 0 and sync.getData(1, 126, 2) == 0
    bulk = GroupBulkRead(port, ph)
    bulk.addParam(1, 0, 2)
    bulk.addParam(2, 7, 1)
    assert bulk.txRxPacket() == COMM_SUCCESS
    assert bulk.getData(1, 0, 2) == 1020 and bulk.getData(2, 7, 1) == 2


def test_status_return_level_zero_keeps_writes_silent(sdk: Sdk) -> None:
    emu, port, ph = sdk
    ph.write1ByteTxRx(port, 3, 68, 0)
    assert ph.write1ByteTxRx(port, 3, 65, 1)[0] == COMM_RX_TIMEOUT  # no status packet ...
    assert emu.register(3, "led") == 1  # ... but the write happened
    assert ph.ping(port, 3)[1] == COMM_SUCCESS  # ping always answers


def test_bus_watchdog(sdk: Sdk) -> None:
    emu, port, ph = sdk
    ph.write1ByteTxRx(port, 1, 11, 0)
    ph.write1ByteTxRx(port, 1, 64, 1)
    ph.write1ByteTxRx(port, 1, 98, 5)  # 100 ms: longer than a busy machine's late wake-up
    ph.write2ByteTxRx(port, 1, 102, 200)
    assert emu.plant.currents()[0] == pytest.approx(200 * ct.CURRENT_UNIT_A)  # before the reply
    # the host silent for > 100 ms
    assert eventually(lambda: emu.register(1, "bus_watchdog") == -1, timeout=2.0)
    assert emu.plant.currents()[0] == 0.0
    assert emu.register(1, "torque_enable") == 1  # as the manual says: it stops, torque stays
    assert ph.write2ByteTxRx(port, 1, 102, 100) == (COMM_SUCCESS, RANGE)  # goals locked
    assert ph.write1ByteTxRx(port, 1, 98, 0) == (COMM_SUCCESS, 0)  # clears the error
    assert ph.write2ByteTxRx(port, 1, 102, 100) == (COMM_SUCCESS, 0)


def test_realtime_tick_advances(sdk: Sdk) -> None:
    _, port, ph = sdk
    t0 = ph.read2ByteTxRx(port, 1, 120)[0]
    time.sleep(0.03)
    assert (ph.read2ByteTxRx(port, 1, 120)[0] - t0) % 32768 >= 25


def test_position_mode_tracks_the_goal(sdk: Sdk) -> None:
    _, port, ph = sdk
    ph.write1ByteTxRx(port, 1, 64, 1)
    ph.write4ByteTxRx(port, 1, 116, 1024)  # a quarter turn
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < 5.0:  # the emulator's plant runs on its own thread
        pos = ph.read4ByteTxRx(port, 1, 132)[0]
        if abs(pos - 1024) < 40:
            break
        time.sleep(0.005)
    assert abs(pos - 1024) < 40


def test_wire_model_delays_replies() -> None:
    with DynamixelEmulator((1,), baud=1_000_000, wire_model=True, latency_ms=2.0) as emu:
        port = PortHandler(emu.port)
        port.baudrate = 1_000_000
        port.openPort()
        ph = Protocol2PacketHandler()
        t0 = time.perf_counter()
        assert ph.ping(port, 1)[1] == COMM_SUCCESS
        # 24 bytes at 10 µs + Return Delay 500 µs + the 2 ms latency timer
        assert time.perf_counter() - t0 > 0.0027
        port.closePort()
