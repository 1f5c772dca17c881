"""Wrist IMUs: frame codecs, background readers, hand alignment (emulators: `acef.emulators.imu`).

Typical use::

    with open_imu("bno055", "/dev/ttyUSB0") as imu:
        align = ImuAlignment.load("calib/imu.json")
        q_hand = align.hand(imu.fresh().quat)
"""

from acef.devices.imu.alignment import ImuAlignment, NotCalibratedError
from acef.devices.imu.framing import DecodeStats, Reject
from acef.devices.imu.reader import (
    READERS,
    Bno055Reader,
    Bno08xRvcReader,
    ImuError,
    ImuReader,
    ImuSample,
    ImuStaleError,
    PortNotFoundError,
    Wt901Reader,
    open_imu,
)

__all__ = [
    "READERS",
    "Bno055Reader",
    "Bno08xRvcReader",
    "DecodeStats",
    "ImuAlignment",
    "ImuError",
    "ImuReader",
    "ImuSample",
    "ImuStaleError",
    "NotCalibratedError",
    "PortNotFoundError",
    "Reject",
    "Wt901Reader",
    "open_imu",
]
