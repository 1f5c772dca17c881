"""A simulated operator's hand on the leader's handle: a spring-damper to a moving hand target.

The hand is not a position source: it holds the handle through human-range grip impedance, so
a rendered force both moves the handle a little and is felt as a force — as with a person. On
a joint-copy leader the hand also turns the handle (the wrist's rotational impedance), since
there the handle's orientation is the tool's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class HandImpedance:
    """Grip stiffness (N/m) and damping (N·s/m); humans span roughly 100–1000 N/m."""

    stiffness: float = 400.0
    damping: float = 8.0
    rotational_stiffness: float = 1.0  # N·m/rad: a relaxed wrist holding a light handle
    rotational_damping: float = 0.02  # N·m·s/rad

    def __post_init__(self) -> None:
        if not (self.stiffness > 0 and self.damping >= 0):
            raise ValueError("hand stiffness must be > 0 and damping >= 0")
        if not (self.rotational_stiffness > 0 and self.rotational_damping >= 0):
            raise ValueError("hand rotational stiffness must be > 0 and damping >= 0")


class Hand:
    def __init__(self, impedance: HandImpedance | None = None):
        self.impedance = impedance or HandImpedance()
        self.felt_force = np.zeros(3)

    def force_on_handle(
        self, hand_pos: np.ndarray, hand_vel: np.ndarray, tip: np.ndarray, tip_vel: np.ndarray
    ) -> np.ndarray:
        """The force the hand applies to the handle; the hand feels its opposite."""
        k, d = self.impedance.stiffness, self.impedance.damping
        force = k * (hand_pos - tip) + d * (hand_vel - tip_vel)
        self.felt_force = -force
        return force

    def torque_on_handle(self, rotation_error: np.ndarray, handle_omega: np.ndarray
                         ) -> np.ndarray:
        """The torque the wrist applies to turn the handle by `rotation_error` (a rotation
        vector from the handle's orientation to the hand's), against the handle's spin."""
        k, d = self.impedance.rotational_stiffness, self.impedance.rotational_damping
        return k * rotation_error - d * handle_omega
