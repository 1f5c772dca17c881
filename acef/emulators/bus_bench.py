"""How fast the driver's tick (one sync read + one sync write) runs through the pty emulator,
next to what the wire itself allows at that baud rate."""

from __future__ import annotations

import time
from typing import Literal

import numpy as np

from acef.devices.dynamixel.bus import DynamixelBus
from acef.devices.dynamixel.control_table import STATE_LENGTH
from acef.emulators.dynamixel import DynamixelEmulator, EmulatorProcess


def bytes_per_loop(motors: int, state_bytes: int = STATE_LENGTH) -> int:
    """Wire bytes of one tick: sync-read instruction, one status per motor, goal-current write.

    Sync read: 14 + n; status: 11 + data each; sync write of 2 bytes: 14 + 3n (103 for n = 3).
    """
    return (14 + motors) + motors * (11 + state_bytes) + (14 + 3 * motors)


def wire_limit_hz(
    baud: int, motors: int, return_delay_us: float = 0.0, latency_ms: float = 0.0
) -> float:
    """Ticks per second if the bus carried nothing but this traffic (10 bits per byte).

    With ``latency_ms`` the USB adapter's latency timer is charged once per tick: the sync
    read's replies wait that long in the adapter before the host sees them.
    """
    seconds = (
        bytes_per_loop(motors) * 10.0 / baud + motors * return_delay_us * 1e-6 + latency_ms * 1e-3
    )
    return 1.0 / seconds


def run_bus_bench(
    seconds: float = 2.0,
    baud: int = 4_000_000,
    motors: int = 3,
    wire_model: bool = True,
    latency_ms: float = 0.0,
    emulator: Literal["thread", "process"] = "thread",
) -> dict[str, float | int | bool | str]:
    """Run the real driver against the emulator for ``seconds`` and report the loop rate.

    ``latency_ms`` emulates the USB adapter's latency timer (1 ms on a tuned FTDI). In a
    thread the emulator's Python work shares the driver's GIL and is billed to the loop (a
    conservative figure); ``"process"`` runs it apart, as real motors are, but on a small VM
    cross-process wake-ups add millisecond outliers.
    """
    ids = tuple(range(1, motors + 1))
    kind = EmulatorProcess if emulator == "process" else DynamixelEmulator
    with (
        kind(ids, baud=baud, wire_model=wire_model, latency_ms=latency_ms) as emu,
        DynamixelBus(emu.port, ids, baud=baud, latency_ms=max(1.0, latency_ms),
                     install_signal_handlers=False) as bus,
    ):
        bus.configure()
        amps = np.zeros(motors)
        for _ in range(50):  # warm-up: caches, first plant steps
            bus.read_state()
            bus.write_currents(amps)
        dts: list[float] = []
        t_end = time.perf_counter() + seconds
        t = time.perf_counter()
        while t < t_end:
            bus.read_state()
            bus.write_currents(amps)
            now = time.perf_counter()
            dts.append(now - t)
            t = now
        failures = bus.stats.read_failures
    loop = np.asarray(dts)
    limit = wire_limit_hz(baud, motors, latency_ms=latency_ms)
    median_hz = float(1.0 / np.median(loop))
    return {
        "motors": motors,
        "baud": baud,
        "wire_model": wire_model,
        "emulator": emulator,
        "latency_ms": latency_ms,
        "iterations": int(loop.size),
        "read_failures": int(failures),
        "loop_hz_median": median_hz,
        "loop_hz_mean": float(loop.size / loop.sum()),
        "loop_us_median": float(np.median(loop) * 1e6),
        "loop_us_p99": float(np.percentile(loop, 99) * 1e6),
        "loop_us_max": float(loop.max() * 1e6),
        "bytes_per_loop": bytes_per_loop(motors),
        "wire_us_per_loop": float(1e6 / limit),
        "wire_limit_hz": float(limit),
        "byte_limit_hz": float(wire_limit_hz(baud, motors)),
        "fraction_of_wire_limit": median_hz / limit,
    }
