"""DYNAMIXEL XM430 bus: Protocol 2.0 codec, control table and driver (its emulator and bench
are in `acef.emulators`)."""

from .bus import (
    BusError,
    BusFault,
    DynamixelBus,
    PortNotFoundError,
    PositionServo,
    check_latency_timer,
)

__all__ = [
    "BusError",
    "BusFault",
    "DynamixelBus",
    "PortNotFoundError",
    "PositionServo",
    "check_latency_timer",
]
