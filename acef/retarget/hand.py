"""Finger retargeting: a glove's finger angles → a dexterous hand's joint targets.

Three steps, each its own piece:

1. `HandCalibration` turns glove angles into per-finger *flexion* f ∈ [0, 1] and the thumb's
   *opposition* o ∈ [0, 1], from three poses recorded per person and glove: the open hand
   (f = 0, o = 0), the fist (f = 1, thumb curled across: o = 1) and the thumb opposition (fingers
   open, thumb rotated across the palm without curling: f_thumb = 0, o = 1). A finger's
   flexion is the projection of its angles onto its open→fist direction, so joints that barely
   move in a fist count little; the thumb's two numbers are a least-squares fit on its
   open→opposition and opposition→fist directions.
2. A retargeter picks each hand *driver* (one flexion joint per finger, the thumb's opposition
   joint) within its range: `JointRetargeter` maps flexion linearly; `VectorRetargeter` matches
   fingertip directions relative to the palm (below).
3. `HandMap` applies the hand's coupling (a coupled joint = ratio · its finger's driver, as the
   linkage of an underactuated hand moves it) and clamps every joint to its range, so no
   target ever leaves the model's limits.

Vector mode: a finger's knuckle→fingertip direction, as an angle ("curl") in its flexion plane.
The human one comes from the glove angles through a planar finger with human phalanx lengths;
the robot's is measured on the hand's MuJoCo model (the driver swept over its range once, at
start-up); each finger's human curl is scaled so that the calibrated fist maps to the robot's
closed curl, and the driver whose robot curl equals it is found by inverting that monotone
table. Where the human curls with the distal joints, the robot finger closes less than the
joint map would close it; where the human curls from the knuckle, more. The thumb's two drivers
come from its calibration coordinates in both modes: its tip direction depends on the
opposition as much as on flexion, which a planar model does not capture.

Why not dex-retargeting 0.5.0: it installs on Python 3.11 here (pin 4.1.0, nlopt 2.11.0), but
brings ~400 MB of pinocchio/coal/boost/assimp, imports torch at module level (optional in acef),
loads URDF only, and its vector optimiser took ~7.5 ms median per solve on this machine: seven
1 kHz ticks. The monotone-table inversion here costs microseconds and is exact for planar
fingers (a test checks it against scipy's bounded minimiser on the live MuJoCo kinematics).
"""

from __future__ import annotations

import datetime
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from acef.errors import InputError
from acef.robots.spec import FINGERS, HandSpec

CALIBRATION_VERSION = 1
MIN_FIST_SPAN_RAD = 0.3  # a finger's open→fist travel (norm over its joints) below this is noise
HUMAN_PHALANGES_M = (0.040, 0.022, 0.016)  # index finger: proximal, middle, distal
CURL_SAMPLES = 129  # robot driver samples per finger for the vector map's table

Angles = Mapping[str, Sequence[float] | np.ndarray]


class HandCalibrationMismatchError(InputError):
    """A hand calibration that does not fit this glove (another glove's joint counts)."""


@dataclass(frozen=True)
class HandCalibration:
    """Glove angles (rad) per finger, `FINGERS` order, in the three calibration poses."""

    open: dict[str, tuple[float, ...]]
    fist: dict[str, tuple[float, ...]]
    opposition: dict[str, tuple[float, ...]]
    created: str = ""
    _fit: dict[str, Any] = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for pose in ("open", "fist", "opposition"):
            angles = getattr(self, pose)
            if set(angles) != set(FINGERS):
                raise InputError(f"hand calibration pose '{pose}' has fingers {sorted(angles)}; "
                                 f"it needs exactly {list(FINGERS)}")
            for finger in FINGERS:
                values = angles[finger]
                if len(values) != len(self.open[finger]) or not values:
                    raise InputError(
                        f"hand calibration: finger '{finger}' has {len(values)} angles in pose "
                        f"'{pose}' but {len(self.open[finger])} when open; record all three "
                        "poses with the same glove")
                if not all(math.isfinite(v) for v in values):
                    raise InputError(f"hand calibration: pose '{pose}', finger '{finger}' has a "
                                     "non-finite angle")
        for finger in FINGERS:
            span = np.subtract(self.fist[finger], self.open[finger])
            if float(np.linalg.norm(span)) < MIN_FIST_SPAN_RAD:
                raise InputError(
                    f"hand calibration: finger '{finger}' moved only {np.linalg.norm(span):.2f} "
                    f"rad between the open hand and the fist (need {MIN_FIST_SPAN_RAD}); make a "
                    "full fist while calibrating")
            self._fit[finger] = (np.asarray(self.open[finger], dtype=float), span / (span @ span))
        o, p, f = (np.asarray(pose["thumb"], dtype=float)
                   for pose in (self.open, self.opposition, self.fist))
        basis = np.column_stack([p - o, f - p])  # opposition, then flexion
        singular = np.linalg.svd(basis, compute_uv=False)
        if basis.shape[0] < 2 or singular[-1] < 0.2 * MIN_FIST_SPAN_RAD:
            raise InputError(
                "hand calibration: the thumb's opposition pose is not told apart from its fist "
                f"(its {basis.shape[0]} glove joint(s) move alike); rotate the thumb across the "
                "palm without curling it for the opposition pose")
        self._fit["thumb"] = (o, np.linalg.pinv(basis))

    @property
    def joint_counts(self) -> dict[str, int]:
        """Glove joints per finger: what a glove sending to this calibration must match."""
        return {f: len(self.open[f]) for f in FINGERS}

    def check_glove(self, joints: Mapping[str, int], source: str = "") -> None:
        """Refuse a glove whose joint counts differ from the one that was calibrated."""
        counts = self.joint_counts
        if dict(joints) != counts:
            where = f" ({source})" if source else ""
            raise HandCalibrationMismatchError(
                f"the hand calibration{where} was made with a glove sending {counts} joints per "
                f"finger, but this glove sends {dict(joints)}; calibrate this glove "
                "(`HandCalibration.from_samples` with its open, fist and opposition poses)")

    def flexion(self, finger: str, angles: Sequence[float] | np.ndarray) -> float:
        """One finger's flexion in [0, 1]: its angles projected on the open→fist direction."""
        if finger == "thumb":
            return self.thumb(angles)[0]
        origin, direction = self._fit[finger]
        return min(max(float((np.asarray(angles) - origin) @ direction), 0.0), 1.0)

    def thumb(self, angles: Sequence[float] | np.ndarray) -> tuple[float, float]:
        """The thumb's (flexion, opposition), each in [0, 1]."""
        origin, pinv = self._fit["thumb"]
        opposition, flexion = pinv @ (np.asarray(angles) - origin)
        return min(max(float(flexion), 0.0), 1.0), min(max(float(opposition), 0.0), 1.0)

    @classmethod
    def from_samples(cls, open_samples: Sequence[Angles], fist_samples: Sequence[Angles],
                     opposition_samples: Sequence[Angles]) -> HandCalibration:
        """Average glove samples recorded while the person holds each pose."""
        def mean(samples: Sequence[Angles], pose: str) -> dict[str, tuple[float, ...]]:
            if not samples:
                raise InputError(f"hand calibration: no glove samples of the {pose} pose")
            try:
                return {f: tuple(np.mean([np.asarray(s[f], dtype=float) for s in samples],
                                         axis=0).tolist()) for f in FINGERS}
            except (KeyError, ValueError) as exc:
                raise InputError(f"hand calibration: the {pose} samples do not all have the "
                                 f"same fingers and joint counts ({exc})") from exc

        now = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
        return cls(mean(open_samples, "open"), mean(fist_samples, "fist"),
                   mean(opposition_samples, "opposition"), created=now)

    def to_dict(self) -> dict[str, Any]:
        return {"version": CALIBRATION_VERSION, "created": self.created,
                "joints": self.joint_counts,
                **{pose: {f: list(getattr(self, pose)[f]) for f in FINGERS}
                   for pose in ("open", "fist", "opposition")}}

    def save(self, path: str | Path) -> Path:
        """Write the JSON file (folders created); written whole, then renamed."""
        target = Path(path)
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_name(target.name + ".tmp")
        tmp.write_text(json.dumps(self.to_dict(), indent=2) + "\n", "utf-8")
        tmp.replace(target)
        return target

    @classmethod
    def from_dict(cls, data: Any, source: str = "") -> HandCalibration:
        where = f"{source}: " if source else ""
        if not isinstance(data, dict) or data.get("version") != CALIBRATION_VERSION:
            raise InputError(f"{where}not a version-{CALIBRATION_VERSION} hand calibration")
        try:
            poses = {pose: {f: tuple(float(v) for v in data[pose][f]) for f in data[pose]}
                     for pose in ("open", "fist", "opposition")}
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{where}hand calibration field missing or not numbers: {exc}") \
                from exc
        try:
            return cls(**poses, created=str(data.get("created", "")))
        except InputError as exc:
            raise InputError(f"{where}{exc}") from exc

    @classmethod
    def load(cls, path: str | Path) -> HandCalibration:
        path = Path(path)
        if not path.is_file():
            raise InputError(f"hand calibration file {path} does not exist; record one with "
                             "`HandCalibration.from_samples(...).save(path)`")
        try:
            data = json.loads(path.read_text("utf-8"))
        except json.JSONDecodeError as exc:
            raise InputError(f"{path}: hand calibration is not valid JSON ({exc})") from exc
        return cls.from_dict(data, str(path))


class HandMap:
    """Driver values → every hand joint: couplings, then each joint clamped to its range.

    Joints are in `HandSpec.joints` order; drivers are each finger's flexion joint (in
    `FINGERS` order, fingers the hand has) and then the thumb's opposition joint, if any.
    """

    def __init__(self, hand: HandSpec, lower: np.ndarray, upper: np.ndarray):
        self.hand = hand
        self.joints = hand.joints
        self.lower, self.upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        if self.lower.shape != (len(self.joints),) or self.upper.shape != self.lower.shape:
            raise ValueError(f"need {len(self.joints)} joint limits")
        self.fingers = [f for f in FINGERS if f in hand.fingers]
        self.drivers = [hand.fingers[f].flexion for f in self.fingers]
        thumb = hand.fingers.get("thumb")
        self.opposition = thumb.opposition if thumb is not None else None
        if self.opposition is not None:
            self.drivers.append(self.opposition)
        self.coupling = np.zeros((len(self.joints), len(self.drivers)))
        for k, finger in enumerate(self.fingers):
            spec = hand.fingers[finger]
            self.coupling[self.joints.index(spec.flexion), k] = 1.0
            for joint, ratio in spec.coupled:
                self.coupling[self.joints.index(joint), k] = ratio
        if self.opposition is not None:
            self.coupling[self.joints.index(self.opposition), -1] = 1.0
        driver_index = [self.joints.index(d) for d in self.drivers]
        self.driver_lower, self.driver_upper = self.lower[driver_index], self.upper[driver_index]

    @classmethod
    def from_model(cls, hand: HandSpec, model: mujoco.MjModel, prefix: str = "") -> HandMap:
        ids = [model.joint(prefix + j).id for j in hand.joints]
        return cls(hand, model.jnt_range[ids, 0], model.jnt_range[ids, 1])

    def joint_targets(self, drivers: np.ndarray) -> np.ndarray:
        """Every joint's target for these driver angles (rad), within the joint limits."""
        targets = self.coupling @ drivers
        return np.minimum(np.maximum(targets, self.lower), self.upper)

    def drivers_for(self, flexion: np.ndarray, opposition: float) -> np.ndarray:
        """Driver angles for normalised flexions (per finger) and opposition, linearly."""
        u = np.append(flexion, opposition) if self.opposition is not None else flexion
        return self.driver_lower + u * (self.driver_upper - self.driver_lower)

    def closure(self, closure: float) -> np.ndarray:
        """The hand along its open→closed path, as one gripper value drives it (0 open)."""
        c = min(max(float(closure), 0.0), 1.0)
        return self.joint_targets(self.drivers_for(np.full(len(self.fingers), c), c))

    @property
    def open_pose(self) -> np.ndarray:
        return self.closure(0.0)


class JointRetargeter:
    """The direct joint map: each driver moves linearly with its finger's calibrated flexion."""

    mode = "joint"

    def __init__(self, hand_map: HandMap, calibration: HandCalibration):
        self.map = hand_map
        self.calibration = calibration

    def normalised(self, fingers: Angles) -> tuple[np.ndarray, float]:
        """(flexion per hand finger, thumb opposition), each in [0, 1]."""
        flexion = np.empty(len(self.map.fingers))
        opposition = 0.0
        for k, finger in enumerate(self.map.fingers):
            if finger == "thumb":
                flexion[k], opposition = self.calibration.thumb(fingers["thumb"])
            else:
                flexion[k] = self.calibration.flexion(finger, fingers[finger])
        return flexion, opposition

    def drivers(self, fingers: Angles, normalised: tuple[np.ndarray, float] | None = None
                ) -> np.ndarray:
        """Driver angles (rad) for one glove sample (`normalised`: its flexions, if known)."""
        return self.map.drivers_for(*(normalised or self.normalised(fingers)))

    def targets(self, fingers: Angles) -> np.ndarray:
        """Hand joint targets (rad, `HandSpec.joints` order) for one glove sample."""
        return self.map.joint_targets(self.drivers(fingers))

    def retarget(self, fingers: Angles) -> tuple[np.ndarray, float]:
        """(hand joint targets, mean finger flexion in [0, 1]) for one glove sample."""
        normalised = self.normalised(fingers)
        targets = self.map.joint_targets(self.drivers(fingers, normalised))
        return targets, float(np.mean(normalised[0]))


def human_curl(angles: np.ndarray, lengths: np.ndarray) -> float:
    """Angle (rad) of a planar finger's knuckle→tip direction from the straight finger, for
    joint flexions `angles` (proximal first) and phalanx `lengths`."""
    cumulative = np.cumsum(angles)
    return math.atan2(float(lengths @ np.sin(cumulative)), float(lengths @ np.cos(cumulative)))


def phalanges(count: int) -> np.ndarray:
    """Human phalanx lengths for a finger measured by `count` glove joints."""
    if count == len(HUMAN_PHALANGES_M):
        return np.asarray(HUMAN_PHALANGES_M)
    return np.full(count, sum(HUMAN_PHALANGES_M) / count)


def _fingertip(model: mujoco.MjModel, data: mujoco.MjData, body: int, anchor: np.ndarray
               ) -> np.ndarray:
    """The point of `body`'s geoms farthest from `anchor`, in the body's frame (the tip)."""
    best, best_distance = np.zeros(3), -1.0
    for g in np.flatnonzero(model.geom_bodyid == body):
        mesh = int(model.geom_dataid[g])
        if int(model.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_MESH) and mesh >= 0:
            start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
            local = model.mesh_vert[start:start + count]
        else:
            local = np.zeros((1, 3))
        world = data.geom_xpos[g] + local @ data.geom_xmat[g].reshape(3, 3).T
        distances = np.linalg.norm(world - anchor, axis=1)
        i = int(np.argmax(distances))
        if distances[i] > best_distance:
            best_distance = float(distances[i])
            best = world[i]
    rotation = data.xmat[body].reshape(3, 3)
    return rotation.T @ (best - data.xpos[body])


@dataclass(frozen=True)
class CurlTable:
    """A robot finger's curl (rad, knuckle→tip direction from open) over its driver range."""

    driver: np.ndarray
    curl: np.ndarray

    def driver_for(self, curl: float) -> float:
        return float(np.interp(curl, self.curl, self.driver))


def measure_curl(model: mujoco.MjModel, hand_map: HandMap, finger: str,
                 samples: int = CURL_SAMPLES) -> CurlTable:
    """Sweep one finger's driver over its range on the hand's own model and measure the curl of
    its knuckle→fingertip direction about the flexion axis (MuJoCo kinematics)."""
    spec = hand_map.hand.fingers[finger]
    k = hand_map.fingers.index(finger)
    data = mujoco.MjData(model)
    joint = model.joint(spec.flexion).id
    tip_joint = model.joint(spec.coupled[-1][0] if spec.coupled else spec.flexion).id
    tip_body = int(model.jnt_bodyid[tip_joint])
    qadr = [model.jnt_qposadr[model.joint(j).id] for j in hand_map.joints]
    drivers = np.linspace(hand_map.driver_lower[k], hand_map.driver_upper[k], samples)
    base = hand_map.drivers_for(np.zeros(len(hand_map.fingers)), 0.0)
    vectors, axis, tip = [], np.zeros(3), np.zeros(3)
    for i, s in enumerate(drivers):
        values = base.copy()
        values[k] = s
        data.qpos[qadr] = hand_map.joint_targets(values)
        mujoco.mj_kinematics(model, data)
        if i == 0:
            axis = data.xaxis[joint].copy()
            tip = _fingertip(model, data, tip_body, data.xanchor[joint])
        tip_world = data.xpos[tip_body] + data.xmat[tip_body].reshape(3, 3) @ tip
        vectors.append(tip_world - data.xanchor[joint])
    v0 = vectors[0]
    curl = np.array([math.atan2(float(axis @ np.cross(v0, v)), float(v0 @ v)) for v in vectors])
    curl *= np.sign(curl[-1]) or 1.0
    if np.any(np.diff(curl) <= 0):
        raise InputError(f"hand finger '{finger}': its fingertip direction does not turn one way "
                         "over the driver's range; use retarget = \"joint\" for this hand")
    return CurlTable(drivers, curl)


class VectorRetargeter(JointRetargeter):
    """Fingertip-direction matching for the fingers (see the module notes); thumb as the joint
    map."""

    mode = "vector"

    def __init__(self, hand_map: HandMap, calibration: HandCalibration, model: mujoco.MjModel):
        super().__init__(hand_map, calibration)
        self.tables: dict[str, CurlTable] = {}
        self.gain: dict[str, float] = {}
        self.lengths: dict[str, np.ndarray] = {}
        for finger in hand_map.fingers:
            if finger == "thumb":
                continue
            table = measure_curl(model, hand_map, finger)
            opened = np.asarray(calibration.open[finger], dtype=float)
            fist = np.asarray(calibration.fist[finger], dtype=float) - opened
            lengths = phalanges(fist.size)
            path = [human_curl(t * fist, lengths) for t in np.linspace(0.0, 1.0, 33)]
            if path[-1] < 0.2 or np.any(np.diff(path) <= 0):
                raise InputError(
                    f"hand calibration: finger '{finger}' does not curl one way from open to "
                    f"fist through the glove's angles (its tip turns {math.degrees(path[-1]):.0f}"
                    "°); use retarget = \"joint\" or recalibrate with a full fist")
            self.tables[finger] = table
            self.gain[finger] = float(table.curl[-1]) / path[-1]
            self.lengths[finger] = lengths

    def drivers(self, fingers: Angles, normalised: tuple[np.ndarray, float] | None = None
                ) -> np.ndarray:
        values = self.map.drivers_for(*(normalised or self.normalised(fingers)))
        for k, finger in enumerate(self.map.fingers):
            table = self.tables.get(finger)
            if table is None:
                continue
            relative = np.asarray(fingers[finger], dtype=float) - self.calibration.open[finger]
            wanted = self.gain[finger] * human_curl(relative, self.lengths[finger])
            values[k] = table.driver_for(min(max(wanted, 0.0), float(table.curl[-1])))
        return values


def make_retargeter(hand: HandSpec, model: mujoco.MjModel, calibration: HandCalibration,
                    prefix: str = "") -> JointRetargeter:
    """The retargeter the hand's spec asks for (`retarget = "joint"` or `"vector"`).

    `model` holds the hand (`acef.robots.model.compile_hand`, or a scene with `prefix`).
    """
    hand_map = HandMap.from_model(hand, model, prefix)
    if hand.retarget == "vector":
        if prefix:
            raise ValueError("vector retargeting measures the hand alone: pass compile_hand()")
        return VectorRetargeter(hand_map, calibration, model)
    return JointRetargeter(hand_map, calibration)
