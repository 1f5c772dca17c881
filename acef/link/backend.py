"""What `acef robot-server` drives: one robot behind a small interface.

The simulated follower is one backend (`acef.assembly.robot_server.SimBackend`); a real robot's
adapter is another. The server calls `step` once per control period while the robot follows
the leader and `hold` while it must not move; it reads the state after either.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from acef.robots.spec import RobotSpec


class RobotBackend(Protocol):
    spec: RobotSpec

    @property
    def dt(self) -> float:
        """The control period (s): the server steps the backend this often."""

    @property
    def q(self) -> np.ndarray: ...

    @property
    def qd(self) -> np.ndarray: ...

    @property
    def table_top_in_base(self) -> float | None:
        """The table's height in the base frame, where a simulated operator plans (None: not
        known, a real robot)."""

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper joint positions (rad), spec order."""

    def step(self, q_target: np.ndarray, qd_target: np.ndarray, qdd_target: np.ndarray) -> None:
        """One control period towards the targets (the robot's soft controller)."""

    def hold(self) -> None:
        """One control period standing still (sim: the targets frozen; a real robot: its own
        stop engaged)."""

    def set_gripper(self, closure: float) -> None: ...

    def tcp_position(self) -> np.ndarray: ...

    def tcp_velocity(self) -> np.ndarray: ...

    def contact_force(self) -> np.ndarray:
        """The robot's estimate of the contact force on it (N, base frame; sim: its momentum
        observer, a real arm: its adapter's source); an empty array where it has none."""
