"""`acef robot-server`: the robot PC's side — a follower backend behind `acef.link.server`.

Backends by name: `sim`, the simulated follower in its scene (the physics at 1 kHz under the
soft controller, exactly as in-process), and the real robots of `acef.followers` (`xarm`,
`ur`, `panda`) behind the same `acef.link.backend.RobotBackend` interface, stepped every
`REAL_DT` (each adapter's own thread sends at its robot's rate).
"""

from __future__ import annotations

import contextlib

import numpy as np

from acef.errors import InputError
from acef.followers import BACKENDS as FOLLOWERS
from acef.followers import open_follower
from acef.link.backend import RobotBackend
from acef.link.engage import EngageConfig
from acef.link.server import RobotServer
from acef.robots.registry import get_spec
from acef.robots.scene import ROBOT_PREFIX, TableLayout
from acef.robots.spec import RobotSpec
from acef.sim.follower import SimFollower

UNLIMITED_RAD = 1e3  # the bound reported for a joint without limits (continuous)


class SimBackend:
    """The simulated follower as a robot server's backend: `hold` freezes its targets."""

    def __init__(self, spec: RobotSpec, layout: TableLayout | None = None):
        self.spec = spec
        self.follower = SimFollower(spec, layout)
        self._target = np.asarray(spec.home, float).copy()
        self._zero = np.zeros(spec.dof)

    @property
    def dt(self) -> float:
        return self.follower.dt

    @property
    def q(self) -> np.ndarray:
        return self.follower.q

    @property
    def qd(self) -> np.ndarray:
        return self.follower.qd

    @property
    def table_top_in_base(self) -> float:
        return self.follower.table_top_in_base

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        model = self.follower.model
        ids = [model.joint(ROBOT_PREFIX + j).id for j in self.spec.arm_joints]
        limited = model.jnt_limited[ids].astype(bool)
        lower = np.where(limited, model.jnt_range[ids, 0], -UNLIMITED_RAD)
        upper = np.where(limited, model.jnt_range[ids, 1], UNLIMITED_RAD)
        return lower, upper

    def step(self, q_target: np.ndarray, qd_target: np.ndarray, qdd_target: np.ndarray) -> None:
        self._target = q_target.copy()
        self.follower.step(q_target, qd_target, qdd_target)

    def hold(self) -> None:
        self.follower.step(self._target, self._zero, self._zero)

    def set_gripper(self, closure: float) -> None:
        self.follower.set_gripper(closure)

    def tcp_position(self) -> np.ndarray:
        return self.follower.tcp_position()

    def tcp_velocity(self) -> np.ndarray:
        return self.follower.tcp_velocity()

    def contact_force(self) -> np.ndarray:
        """The follower's own estimate (its momentum observer), as a real arm would send."""
        return self.follower.contact_force()

    @property
    def contact_source(self) -> str:
        """Where `contact_force` comes from (the welcome names it to the leader)."""
        return f"simulated follower: {self.follower.contact_source}"


SIM_BACKEND = "the simulated follower in its scene (MuJoCo)"
BACKENDS: dict[str, str] = {"sim": SIM_BACKEND,
                            **{name: doc for name, (doc, _, _) in FOLLOWERS.items()}}
"""name → what it drives: the simulated follower, or a real robot (`acef.followers`)."""
REAL_DT = 0.002  # a real robot's server period: its adapter sends at the robot's own rate


def make_backend(name: str, spec: RobotSpec, ip: str | None = None,
                 port: int | None = None) -> RobotBackend:
    """The backend `name` for `spec`: simulated, or the real robot at `ip` (command `port`)."""
    if name == "sim":
        return SimBackend(spec)
    if name not in BACKENDS:
        raise InputError(f"unknown robot backend {name!r}; valid: {', '.join(BACKENDS)}")
    return open_follower(name, spec, ip, port, REAL_DT)


def run_robot_server(
    robot: str,
    backend: str = "sim",
    bind: str = "tcp://127.0.0.1:5555",
    config: EngageConfig | None = None,
    seconds: float | None = None,
    ip: str | None = None,
    port: int | None = None,
) -> dict:
    """Serve until `seconds` (None: until Ctrl-C or SIGTERM); returns the summary. A real
    robot is stopped however the server ends (its adapter's `close`)."""
    with contextlib.ExitStack() as stack:
        driven = make_backend(backend, get_spec(robot), ip, port)
        if hasattr(driven, "close"):
            stack.callback(driven.close)
        server = RobotServer(driven, bind, config)
        stack.callback(server.close)
        summary = {**server.serve(seconds), "backend": backend}
        if hasattr(driven, "telemetry"):
            summary["robot_commands"] = driven.telemetry()
        return summary
