"""`acef robot-server`: the robot PC's side — a follower backend behind `acef.link.server`.

Backends by name in `BACKENDS`, each an opener `(spec, ip, port, dt) → RobotBackend`: `sim`,
the simulated follower in its scene (the physics at 1 kHz under the soft controller, exactly as
in-process). A real robot's follower is one more entry: it opens its controller at `ip`
(`port` where it is not the vendor's), is stepped every `dt` and stops itself on `close`.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable

import numpy as np

from acef.errors import InputError
from acef.link.backend import RobotBackend
from acef.link.engage import EngageConfig
from acef.link.server import RobotServer
from acef.robots.registry import get_spec
from acef.robots.scene import ROBOT_PREFIX, TableLayout
from acef.robots.spec import RobotSpec
from acef.sim.contact import ContactForce
from acef.sim.follower import SimFollower, substeps_for

UNLIMITED_RAD = 1e3  # the bound reported for a joint without limits (continuous)


class SimBackend:
    """The simulated follower as a robot server's backend: `hold` freezes its targets."""

    def __init__(self, spec: RobotSpec, layout: TableLayout | None = None, substeps: int = 1):
        self.spec = spec
        self.follower = SimFollower(spec, layout, substeps=substeps)
        self.contact = ContactForce(self.follower.model)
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
        return self.contact.on_robot(self.follower.data)

    def close(self) -> None:
        """Nothing to let go of: the simulation ends with the process."""


Opener = Callable[[RobotSpec, str | None, int | None, float], RobotBackend]


def _sim(spec: RobotSpec, ip: str | None, port: int | None, dt: float) -> SimBackend:
    if ip is not None or port is not None:
        raise InputError("--ip and --port name a real robot's controller; the sim backend has "
                         "none: leave them out, or pick a real robot's --backend")
    layout = TableLayout()
    return SimBackend(spec, layout, substeps_for(1.0 / dt, layout.timestep))


BACKENDS: dict[str, tuple[str, Opener]] = {
    "sim": ("the simulated follower in its scene (MuJoCo)", _sim),
}


def make_backend(name: str, spec: RobotSpec, ip: str | None = None, port: int | None = None,
                 dt: float = 0.001) -> RobotBackend:
    if name not in BACKENDS:
        raise InputError(f"unknown robot backend {name!r}; valid: {', '.join(BACKENDS)}")
    return BACKENDS[name][1](spec, ip, port, dt)


def run_robot_server(
    robot: str,
    backend: str = "sim",
    bind: str = "tcp://127.0.0.1:5555",
    config: EngageConfig | None = None,
    seconds: float | None = None,
    ip: str | None = None,
    port: int | None = None,
    rate_hz: float = 1000.0,
) -> dict:
    """Serve until `seconds` (None: until Ctrl-C or SIGTERM); returns the summary. The backend
    is stepped at `rate_hz`, and closed (a real robot stopped) on every way out."""
    if not rate_hz > 0:
        raise InputError(f"--rate must be positive, got {rate_hz}")
    with contextlib.ExitStack() as stack:
        opened = make_backend(backend, get_spec(robot), ip, port, 1.0 / rate_hz)
        stack.callback(opened.close)
        server = RobotServer(opened, bind, config)
        stack.callback(server.close)
        return {**server.serve(seconds), "backend": backend}
