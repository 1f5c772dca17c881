"""The recorded frame as explicit feature dictionaries, LeRobot style: {key: {dtype, shape, names}}.

One schema is the contract between the teleop loop (which fills a frame per record tick), the
HDF5 writer (which checks every frame against it) and the LeRobot export (which maps keys to
policy-facing columns). Keys use `/` to group; units follow `acef.teleop.interfaces` (m, rad, N,
N·m, quaternions wxyz). Numeric features are float64 so that the HDF5 copy is exact; the LeRobot
export casts to float32 where policies expect it.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

Features = dict[str, dict[str, Any]]

XYZ = ["x", "y", "z"]
WXYZ = ["w", "x", "y", "z"]
LEADER_JOINTS = ["j1", "j2", "j3"]
STATE_KEY = "sim/state"
CAMERA_PREFIX = "camera/"
ACTION_PREFIX = "action/"
PRIVILEGED_PREFIX = "privileged/"  # simulator truth for analysis: never a default policy input
OBJECT_POSE = PRIVILEGED_PREFIX + "object_pose"
CONTACT_ESTIMATE = "force/contact_estimate"  # the follower's own estimate, N, robot base frame
RENDERED_FORCE = "force/rendered"  # the cue's force at the leader's tip, N, leader frame
POSE_AXES = ("x", "y", "z", "yaw")

# What a policy may read, by group, and the frame keys each group needs ("qpos" is ACT's qpos:
# the arm joints and the gripper's opening). `acef.learn.inputs` chooses among them.
POLICY_INPUTS: dict[str, tuple[str, ...]] = {
    "qpos": ("robot/qpos", "robot/gripper"),
    "cameras": ("camera/agentview", "camera/wrist"),
    "force": ("force/tracking_error", "force/tracking_factor"),
    "contact": (CONTACT_ESTIMATE,),
    "privileged": (OBJECT_POSE,),
}


# the paper's inputs; "force" joins when feedback was on. "contact" (the follower's contact
# estimate) is its own group, never a default: the paper's policies did not read it, and a
# dataset recorded before it existed keeps its default inputs (its "contact" is missing)
DEFAULT_INPUTS = ("qpos", "cameras")


def input_groups(features: Mapping[str, Any], feedback_on: bool) -> dict[str, dict[str, Any]]:
    """Each policy input group of `POLICY_INPUTS`: its keys, those the schema lacks, and
    whether a policy uses it by default on data recorded with `feedback_on` (all episodes)."""
    out = {}
    for group, keys in POLICY_INPUTS.items():
        missing = [k for k in keys if k not in features]
        default = group in DEFAULT_INPUTS or (group == "force" and feedback_on)
        out[group] = {"keys": list(keys), "missing": missing, "default": default}
    return out


def _vec(names: Sequence[str], dtype: str = "float64") -> dict[str, Any]:
    return {"dtype": dtype, "shape": (len(names),), "names": list(names)}


def frame_features(
    dof: int,
    state_size: int,
    cameras: Sequence[str] = ("agentview", "wrist"),
    image_size: tuple[int, int] = (128, 128),
    joint_names: Sequence[str] | None = None,
    gripper: int = 0,
    objects: Sequence[str] = (),
    hand_joints: Sequence[str] = (),
    fingers: Sequence[str] = (),
) -> Features:
    """The features of one teleop frame for a `dof`-joint follower.

    `gripper` is the number of gripper actuators (`robot/gripper`: their lengths, the fingers'
    opening); `objects` names the task's free objects (`privileged/object_pose`: x, y, z and
    yaw of each, world frame). A dexterous hand adds its joint angles (`robot/hand_qpos`), its
    joint targets (`action/hand`), both named per joint, and the contact force on each finger
    (`force/fingers`, N, named per finger).

    Every frame holds the follower's contact-force estimate (`force/contact_estimate`, N,
    robot base frame: what the observer cue renders, and a policy input of its own) and the
    force the cue rendered at the leader's tip (`force/rendered`, N, leader frame), whichever
    cue mode ran (the episode's `cue` attribute says which).

    `state_size` is `mj_stateSize(model, mjSTATE_INTEGRATION)` of the scene being recorded
    (see `acef.record.replay.state_size`); pass 0 to record without simulator state (real
    robot). `image_size` is (height, width).
    """
    if dof <= 0:
        raise ValueError(f"dof must be positive, got {dof}")
    joints = list(joint_names) if joint_names is not None else [f"q{i}" for i in range(dof)]
    if len(joints) != dof:
        raise ValueError(f"{len(joints)} joint names for {dof} joints")
    height, width = image_size
    features: Features = {
        "robot/qpos": _vec(joints),
        "robot/qvel": _vec(joints),
        **({"robot/gripper": _vec([f"actuator{i}" for i in range(gripper)])} if gripper else {}),
        "action/q_target": _vec(joints),
        "action/gripper": _vec(["closure"]),
        "ee/target_pos": _vec(XYZ),
        "ee/target_quat": _vec(WXYZ),
        "ee/pos": _vec(XYZ),
        "ee/quat": _vec(WXYZ),
        "force/delta_ee": _vec(XYZ),
        "force/factor": _vec(["factor"]),
        "force/leader_torque": _vec(LEADER_JOINTS),
        "force/virtual_target": _vec(XYZ),
        "force/tracking_error": _vec(XYZ),
        "force/tracking_factor": _vec(["factor"]),
        CONTACT_ESTIMATE: _vec(XYZ),
        RENDERED_FORCE: _vec(XYZ),
        "leader/q": _vec(LEADER_JOINTS),
        "imu/quat": _vec(WXYZ),
        "time": _vec(["t"]),
    }
    if objects:
        features[OBJECT_POSE] = _vec([f"{name}_{axis}" for name in objects for axis in POSE_AXES])
    if hand_joints:
        features["robot/hand_qpos"] = _vec(hand_joints)
        features["action/hand"] = _vec(hand_joints)
        features["force/fingers"] = _vec(fingers)
    if state_size > 0:
        features[STATE_KEY] = {
            "dtype": "float64",
            "shape": (state_size,),
            "names": None,  # layout of mjSTATE_INTEGRATION; depends on the model
        }
    for name in cameras:
        features[CAMERA_PREFIX + name] = {
            "dtype": "uint8",
            "shape": (height, width, 3),
            "names": ["height", "width", "channels"],
        }
    return features


def is_image(feature: Mapping[str, Any]) -> bool:
    """Images are uint8 (H, W, 3): stored compressed in HDF5 and as video in LeRobot."""
    return feature["dtype"] == "uint8" and len(feature["shape"]) == 3


def action_keys(features: Mapping[str, Any]) -> list[str]:
    """The keys concatenated (in schema order) into robomimic `actions` and LeRobot `action`."""
    return [k for k in features if k.startswith(ACTION_PREFIX)]


def features_to_json(features: Mapping[str, Mapping[str, Any]]) -> str:
    """Serialise for an HDF5 attribute (shapes become lists)."""
    return json.dumps(
        {k: {"dtype": f["dtype"], "shape": list(f["shape"]), "names": f["names"]}
         for k, f in features.items()}
    )


def features_from_json(text: str) -> Features:
    """Inverse of `features_to_json` (shapes back to tuples, order kept)."""
    raw = json.loads(text)
    return {k: {"dtype": f["dtype"], "shape": tuple(f["shape"]), "names": f["names"]}
            for k, f in raw.items()}


def infer_features(frame: Mapping[str, Any]) -> Features:
    """A schema from one example frame, for callers that do not build one explicitly."""
    features: Features = {}
    for key, value in frame.items():
        arr = np.asarray(value)
        if arr.ndim == 0:
            arr = arr.reshape(1)
        dtype = "uint8" if arr.dtype == np.uint8 else "float64"
        features[key] = {"dtype": dtype, "shape": arr.shape, "names": None}
    return features


def check_frame(features: Mapping[str, Mapping[str, Any]], frame: Mapping[str, Any]
                ) -> dict[str, np.ndarray]:
    """Return the frame as arrays of the schema's dtype and shape, or raise ValueError.

    Exactly the schema's keys are accepted: a missing or extra key is a bug in the caller, and
    finding it at the first frame beats finding it at training time. Numbers may be Python
    floats or 0-d arrays for shape-(1,) features; images must already be uint8.
    """
    missing = [k for k in features if k not in frame]
    extra = [k for k in frame if k not in features]
    if missing or extra:
        raise ValueError(f"frame keys differ from the schema: missing {missing}, extra {extra}")
    out: dict[str, np.ndarray] = {}
    for key, feature in features.items():
        value = np.asarray(frame[key])
        shape = tuple(feature["shape"])
        if value.shape != shape:
            if value.size == 1 and shape == (1,):
                value = value.reshape(1)
            else:
                raise ValueError(f"{key}: shape {value.shape}, schema says {shape}")
        if feature["dtype"] == "uint8":
            if value.dtype != np.uint8:
                raise ValueError(f"{key}: images must be uint8, got {value.dtype}")
        elif not (np.issubdtype(value.dtype, np.number) or value.dtype == np.bool_):
            raise ValueError(f"{key}: expected numbers, got {value.dtype}")
        # a copy: the loop may reuse its buffers for the next tick
        out[key] = np.array(value, dtype=feature["dtype"], order="C", copy=True)
    return out
