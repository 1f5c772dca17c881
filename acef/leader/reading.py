"""What one read of the leader arm's joints gives, whichever leader (simulated or on a bus)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class LeaderReading:
    """Joint angles (rad), rates (rad/s) and the time of the read (s)."""

    q: np.ndarray
    qd: np.ndarray
    time: float
