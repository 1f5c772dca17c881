"""Robot spec files: everything acef needs to know about a follower arm, in one TOML file.

A new robot is a spec, not code: the spec names a model file (MJCF or URDF), the frames and
joints the IK and controller use, the home pose and the controller gains. Its end effector is
either a `[gripper]` (one closure value drives it) or a dexterous `[hand]` (one flexion per
finger and the thumb's opposition drive it, through `acef.retarget.hand`).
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
    "hand",
    "fix_other_joints",
    "contact_limit",
)
GRIPPER_FIELDS = ("model", "root_body", "tcp_site", "open", "closed")
MOUNT_FIELDS = ("model", "root_body", "tcp_site")
HAND_FIELDS = (*MOUNT_FIELDS, "fingers", "retarget", "mount_quat")
FINGER_FIELDS = ("flexion", "coupled", "opposition")
FINGERS = ("thumb", "index", "middle", "ring", "pinky")  # a glove's and a hand spec's names
RETARGET_MODES = ("joint", "vector")
# N at the TCP: the contact force at which an arm's collision reflex stops it (a Panda's Desk
# sets 20-40 N); the force cue reaches its cap here and the simulated follower stops here
DEFAULT_CONTACT_LIMIT_N = 40.0


@dataclass(frozen=True)
class GripperSpec:
    """A gripper model attached at the arm's end-effector body; `open`/`closed` are ctrl values."""

    model: str
    root_body: str
    tcp_site: str
    open: tuple[float, ...]
    closed: tuple[float, ...]
    mount_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class FingerSpec:
    """One finger of a dexterous hand: the joint its flexion drives, the joints coupled to it
    (q = ratio · q_flexion, as the hand's linkage moves them) and, for a thumb, the joint its
    opposition (rotation across the palm) drives."""

    flexion: str
    coupled: tuple[tuple[str, float], ...] = ()
    opposition: str | None = None

    @property
    def joints(self) -> tuple[str, ...]:
        """Driven joints first (opposition, flexion), then the coupled ones."""
        own = (self.opposition,) if self.opposition else ()
        return (*own, self.flexion, *(name for name, _ in self.coupled))


@dataclass(frozen=True)
class HandSpec:
    """A dexterous hand attached at the arm's end-effector body, as a gripper is.

    `retarget` picks how glove angles become finger flexions: "joint" (the calibrated glove
    joints, directly) or "vector" (fingertip directions relative to the palm).
    """

    model: str
    root_body: str
    tcp_site: str
    fingers: dict[str, FingerSpec]
    retarget: str = "joint"
    mount_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    @property
    def joints(self) -> tuple[str, ...]:
        """Every hand joint, finger by finger in `FINGERS` order: the hand's command vector."""
        return tuple(j for f in FINGERS if f in self.fingers for j in self.fingers[f].joints)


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
    hand: HandSpec | None = None
    fix_other_joints: bool = False
    workspace_min: np.ndarray = field(default_factory=lambda: np.array([-1.0, -1.0, -0.5]))
    workspace_max: np.ndarray = field(default_factory=lambda: np.array([1.0, 1.0, 1.2]))
    tcp_offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    contact_limit: float = DEFAULT_CONTACT_LIMIT_N

    @property
    def end_effector(self) -> GripperSpec | HandSpec | None:
        """The model attached at the end-effector body: the gripper or the hand."""
        return self.hand if self.hand is not None else self.gripper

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
        mount_quat=_quat(path, "gripper", raw),
    )


def _quat(path: Path, table: str, raw: dict) -> tuple[float, float, float, float]:
    if "mount_quat" not in raw:
        return (1.0, 0.0, 0.0, 0.0)
    quat = _vector(path, raw, "mount_quat", 4)
    norm = float(np.linalg.norm(quat))
    if norm < 1e-9:
        raise _fail(path, f"[{table}] 'mount_quat' must be a non-zero quaternion (w, x, y, z)")
    return tuple(float(v) for v in quat / norm)  # type: ignore[return-value]


def _finger(path: Path, name: str, raw: object) -> FingerSpec:
    where = f"[hand.fingers.{name}]"
    if not isinstance(raw, dict):
        raise _fail(path, f"{where} must be a table with {list(FINGER_FIELDS)}")
    unknown = sorted(set(raw) - set(FINGER_FIELDS))
    if unknown or "flexion" not in raw:
        raise _fail(path, f"{where} needs 'flexion' (a joint name) and may have 'coupled' and "
                          f"'opposition'; got {sorted(raw)}")
    coupled = raw.get("coupled", {})
    if not isinstance(coupled, dict) or not all(
        isinstance(r, int | float) and not isinstance(r, bool) and math.isfinite(r) and r > 0
        for r in coupled.values()
    ):
        raise _fail(path, f"{where} 'coupled' must map joint names to positive ratios, e.g. "
                          "{ joint_distal = 1.1 }")
    opposition = raw.get("opposition")
    if opposition is not None and not isinstance(opposition, str):
        raise _fail(path, f"{where} 'opposition' must be a joint name")
    return FingerSpec(str(raw["flexion"]), tuple((str(k), float(v)) for k, v in coupled.items()),
                      opposition)


def _hand(path: Path, raw: object) -> HandSpec:
    if not isinstance(raw, dict):
        raise _fail(path, "field 'hand' must be a table with " + ", ".join(HAND_FIELDS))
    missing = [k for k in (*MOUNT_FIELDS, "fingers") if k not in raw]
    unknown = sorted(set(raw) - set(HAND_FIELDS))
    if missing or unknown:
        raise _fail(path, f"[hand] lacks {missing} / has unknown {unknown}; a hand has "
                          f"{list(HAND_FIELDS)}")
    fingers = raw["fingers"]
    if not isinstance(fingers, dict) or not fingers or set(fingers) - set(FINGERS):
        raise _fail(path, f"[hand.fingers] must name some of {list(FINGERS)}, got "
                          f"{sorted(fingers) if isinstance(fingers, dict) else fingers!r}")
    mode = raw.get("retarget", "joint")
    if mode not in RETARGET_MODES:
        raise _fail(path, f"[hand] retarget '{mode}' is unknown; use one of {list(RETARGET_MODES)}")
    hand = HandSpec(
        model=str(raw["model"]), root_body=str(raw["root_body"]), tcp_site=str(raw["tcp_site"]),
        fingers={f: _finger(path, f, fingers[f]) for f in FINGERS if f in fingers},
        retarget=mode, mount_quat=_quat(path, "hand", raw),
    )
    joints = hand.joints
    repeated = sorted({j for j in joints if joints.count(j) > 1})
    if repeated:
        raise _fail(path, f"[hand] joint(s) {repeated} are named by more than one finger")
    return hand


def _positive(path: Path, raw: dict, key: str, default: float) -> float:
    value = raw.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float) or not (
            math.isfinite(value) and value > 0):
        raise _fail(path, f"field '{key}' must be a positive number, got {value!r}")
    return float(value)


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
        hand=_hand(path, raw["hand"]) if "hand" in raw else None,
        fix_other_joints=bool(raw.get("fix_other_joints", False)),
        contact_limit=_positive(path, raw, "contact_limit", DEFAULT_CONTACT_LIMIT_N),
        **{
            key: _vector(path, raw, key, 3)
            for key in ("workspace_min", "workspace_max", "tcp_offset")
            if key in raw
        },
    )
    if spec.gripper is not None and spec.hand is not None:
        raise _fail(path, "has both [gripper] and [hand]; an arm carries one end effector")
    if np.any(spec.kp < 0) or np.any(spec.kd < 0):
        raise _fail(path, "gains 'kp' and 'kd' must be non-negative")
    if np.any(spec.workspace_min >= spec.workspace_max):
        raise _fail(path, "'workspace_min' must be below 'workspace_max' on every axis")
    return spec
