"""Real follower robots behind the loop's `Follower` interface, each on its vendor's library.

- `xarm`: UFactory xArm 6 / 7 on xarm-python-sdk (servo mode; the contact force from the
  reported joint torques through the momentum observer).
- `ur`: Universal Robots e-Series on ur-rtde (servoJ at 500 Hz; the contact force from the
  flange sensor, `actual_TCP_force`).
- `panda`: Franka Panda on panda-python (joint impedance; the contact force is libfranka's
  `O_F_ext_hat_K`, sign flipped; the paper cue is the tracking error).

Each names its source in words (`contact_source`); `contact_force` is the force the world
exerts on the robot at the TCP, base frame, on all of them.

Each is also a robot-server backend (`q`, `qd`, `joint_limits`, `hold`, `contact_force`,
`table_top_in_base`), and every one sends through `acef.followers.guard.MotionGuard`.
Their emulators and stand-ins live in `acef.emulators`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from acef.errors import InputError
from acef.robots.spec import RobotSpec


def _xarm(spec: RobotSpec, ip: str, port: int | None, dt: float, **kwargs: Any) -> Any:
    from acef.followers.xarm import XArmFollower

    return XArmFollower.connect(spec, ip, port, dt=dt, **kwargs)


def _ur(spec: RobotSpec, ip: str, port: int | None, dt: float, **kwargs: Any) -> Any:
    from acef.followers.ur import URFollower

    return URFollower.connect(spec, ip, dt=dt, **kwargs)


def _panda(spec: RobotSpec, ip: str, port: int | None, dt: float, **kwargs: Any) -> Any:
    from acef.followers.franka import PandaFollower

    return PandaFollower.connect(spec, ip, dt=dt, **kwargs)


BACKENDS: dict[str, tuple[str, Callable[..., Any], tuple[str, ...]]] = {
    "xarm": ("UFactory xArm 6 / 7 through xarm-python-sdk", _xarm, ("xarm6", "xarm7")),
    "ur": ("Universal Robots e-Series through ur-rtde", _ur, ("ur5e",)),
    "panda": ("Franka Emika Panda through panda-python", _panda, ("panda",)),
}
"""name → (what it drives, opener(spec, ip, port, dt, **kwargs), the robots it can drive)."""


def open_follower(backend: str, spec: RobotSpec, ip: str | None, port: int | None,
                  dt: float, **kwargs: Any) -> Any:
    """Connect the real robot `backend` for `spec`; every check names the fix."""
    if backend not in BACKENDS:
        raise InputError(f"unknown follower backend {backend!r}; valid: sim, "
                         f"{', '.join(BACKENDS)}")
    _, opener, robots = BACKENDS[backend]
    if spec.name not in robots:
        raise InputError(f"the {backend} backend drives {', '.join(robots)}, not "
                         f"{spec.name}: run with --robot {robots[-1]}")
    if not ip:
        raise InputError(f"the {backend} backend needs the robot's address: --ip IP")
    return opener(spec, ip, port, dt, **kwargs)
