"""Robot spec files: everything acef needs to know about a follower arm, in one TOML file.

A new robot is a spec, not code: the spec names a model file (MJCF or URDF), the frames and
joints the IK and controller use, the home pose and the controller gains.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from acef.errors import InputError


class SpecError(InputError):
    """A robot spec file is malformed; the message names the file, the field and the fix."""


REQUIRED_FIELDS = ("name", "model", "ee_frame", "arm_joints", "home", "kp", "kd")
OPTIONAL_FIELDS = (
    "description",
    "base_yaw_offset",
    "yaw_weight",
    "elbow_joint",
    "torque_limits",
    "gripper",
    "workspace_min",
    "workspace_max",
    "tcp_offset",
    "armature",
)
GRIPPER_FIELDS = ("model", "root_body", "tcp_site", "open", "closed")


@dataclass(frozen=True)
class GripperSpec:
    """A gripper model attached at the arm's end-effector body; `open`/`closed` are ctrl values."""

    model: str
    root_body: str
    tcp_site: str
    open: tuple[float, ...]
    closed: tuple[float, ...]


@dataclass(frozen=True)
class RobotSpec:
    """One follower embodiment. Angles in rad, torques in N·m, lengths in m (robot base frame)."""

    name: str
    model: str
    ee_frame: str
    arm_joints: tuple[str, ...]
    home: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    source: Path
    description: str = ""
    base_yaw_offset: float | None = None
    yaw_weight: float = 1.0
    elbow_joint: str | None = None
    torque_limits: np.ndarray | None = None
    armature: np.ndarray | None = None
    gripper: GripperSpec | None = None
    workspace_min: np.ndarray = field(default_factory=lambda: np.array([-1.0, -1.0, -0.5]))
    workspace_max: np.ndarray = field(default_factory=lambda: np.array([1.0, 1.0, 1.2]))
    tcp_offset: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def dof(self) -> int:
        return len(self.arm_joints)

    @property
    def redundant(self) -> bool:
        return self.dof > 6


def _fail(path: Path, message: str) -> SpecError:
    return SpecError(f"{path}: {message}")


def _vector(path: Path, raw: dict, key: str, length: int | None) -> np.ndarray:
    value = raw[key]
    try:
        array = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise _fail(path, f"field '{key}' must be a list of numbers, got {value!r}") from exc
    if length is not None and array.size != length:
        raise _fail(path, f"field '{key}' has {array.size} values; it needs {length}")
    if not np.all(np.isfinite(array)):
        raise _fail(path, f"field '{key}' contains a non-finite value: {value!r}")
    return array


def _gripper(path: Path, raw: object) -> GripperSpec:
    if not isinstance(raw, dict):
        raise _fail(path, "field 'gripper' must be a table with " + ", ".join(GRIPPER_FIELDS))
    missing = [k for k in GRIPPER_FIELDS if k not in raw]
    if missing:
        raise _fail(path, f"[gripper] lacks {missing}; a gripper needs {list(GRIPPER_FIELDS)}")
    return GripperSpec(
        model=str(raw["model"]),
        root_body=str(raw["root_body"]),
        tcp_site=str(raw["tcp_site"]),
        open=tuple(float(v) for v in np.atleast_1d(raw["open"])),
        closed=tuple(float(v) for v in np.atleast_1d(raw["closed"])),
    )


def load_spec(path: str | Path) -> RobotSpec:
    """Read and validate one spec file; every problem is reported with the field to fix."""
    path = Path(path)
    if not path.is_file():
        raise SpecError(f"robot spec file {path} does not exist")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise _fail(path, f"is not valid TOML: {exc}") from exc
    missing = [k for k in REQUIRED_FIELDS if k not in raw]
    if missing:
        raise _fail(path, f"missing field(s) {missing}; required fields: {list(REQUIRED_FIELDS)}")
    unknown = sorted(set(raw) - set(REQUIRED_FIELDS) - set(OPTIONAL_FIELDS))
    if unknown:
        valid = list(REQUIRED_FIELDS + OPTIONAL_FIELDS)
        raise _fail(path, f"unknown field(s) {unknown}; valid fields: {valid}")
    joints = raw["arm_joints"]
    if not isinstance(joints, list) or not joints or not all(isinstance(j, str) for j in joints):
        raise _fail(path, "field 'arm_joints' must be a non-empty list of joint names")
    n = len(joints)
    offset = raw.get("base_yaw_offset")
    if offset is not None and not (isinstance(offset, int | float) and math.isfinite(offset)):
        raise _fail(path, f"field 'base_yaw_offset' must be a number, got {offset!r}")
    spec = RobotSpec(
        name=str(raw["name"]),
        model=str(raw["model"]),
        ee_frame=str(raw["ee_frame"]),
        arm_joints=tuple(joints),
        home=_vector(path, raw, "home", n),
        kp=_vector(path, raw, "kp", n),
        kd=_vector(path, raw, "kd", n),
        source=path.resolve(),
        description=str(raw.get("description", "")),
        base_yaw_offset=None if offset is None else float(offset),
        yaw_weight=float(raw.get("yaw_weight", 1.0 if n > 6 else 0.0)),
        elbow_joint=raw.get("elbow_joint"),
        torque_limits=_vector(path, raw, "torque_limits", n) if "torque_limits" in raw else None,
        armature=_vector(path, raw, "armature", n) if "armature" in raw else None,
        gripper=_gripper(path, raw["gripper"]) if "gripper" in raw else None,
        **{
            key: _vector(path, raw, key, 3)
            for key in ("workspace_min", "workspace_max", "tcp_offset")
            if key in raw
        },
    )
    if np.any(spec.kp < 0) or np.any(spec.kd < 0):
        raise _fail(path, "gains 'kp' and 'kd' must be non-negative")
    if np.any(spec.workspace_min >= spec.workspace_max):
        raise _fail(path, "'workspace_min' must be below 'workspace_max' on every axis")
    return spec
