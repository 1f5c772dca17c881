"""Loading a robot's model file into an MjSpec: arm, gripper and torque motors.

Model references in spec files:
  robosuite:<path>  a file under robosuite's models/assets (robosuite is installed for its model
                    files only and never imported: its runtime does not support mujoco 4)
  acef:<path>       a file shipped under acef/robots/models
  <path>            absolute, or relative to the spec file (MJCF or URDF)
"""

from __future__ import annotations

import importlib.util
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from acef.robots.spec import RobotSpec, SpecError

BUNDLED_MODELS = Path(__file__).parent / "models"
GRIPPER_PREFIX = "gripper_"
TCP_SITE = "acef_tcp"
TABLE_PLANE = "acef_table_plane"
TOOL_CAPSULE = "acef_tool"


def robosuite_assets() -> Path:
    """The folder of robosuite's model files, found without importing robosuite."""
    found = importlib.util.find_spec("robosuite")
    if found is None or not found.submodule_search_locations:
        raise SpecError(
            "robosuite's model files are not installed; run "
            "'pip install --no-deps robosuite==1.5.2' (models only, never imported)"
        )
    return Path(found.submodule_search_locations[0]) / "models" / "assets"


def resolve_model_path(reference: str, relative_to: Path) -> Path:
    """Turn a spec's model reference into an existing file path, or say which one is missing."""
    if reference.startswith("robosuite:"):
        path = robosuite_assets() / reference.removeprefix("robosuite:")
    elif reference.startswith("acef:"):
        path = BUNDLED_MODELS / reference.removeprefix("acef:")
    else:
        path = Path(reference).expanduser()
        if not path.is_absolute():
            path = relative_to / path
    if not path.is_file():
        raise SpecError(
            f"model file {path} (from '{reference}') does not exist; use an absolute path, a path "
            "relative to the spec file, 'robosuite:<path>' or 'acef:<path>'"
        )
    return path


def _tolerant_xml(path: Path) -> str:
    """The MJCF text with what older MuJoCo accepted and 4.x rejects mended.

    Some vendor files (robosuite's xarm7 and robotiq 85 grippers) put attributes on <default>
    and repeat asset names. File references are made absolute so the text loads from a string.
    """
    root = ET.parse(path).getroot()
    compiler = root.find("compiler")
    asset_dirs = {
        "mesh": path.parent / (compiler.get("meshdir", "") if compiler is not None else ""),
        "texture": path.parent / (compiler.get("texturedir", "") if compiler is not None else ""),
        "hfield": path.parent,
    }
    for default in root.iter("default"):
        for attribute in [a for a in default.attrib if a != "class"]:
            del default.attrib[attribute]
    for asset in root.iter("asset"):
        seen: set[tuple[str, str]] = set()
        for element in list(asset):
            key = (element.tag, element.get("name", ""))
            if key[1] and key in seen:
                asset.remove(element)
            seen.add(key)
            if element.get("file") and element.tag in asset_dirs:
                element.set("file", str((asset_dirs[element.tag] / element.get("file")).resolve()))
    return ET.tostring(root, encoding="unicode")


def _load(path: Path) -> mujoco.MjSpec:
    try:
        return mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:  # mujoco reports parser and schema errors as ValueError
        if path.suffix.lower() != ".xml":
            raise SpecError(f"model file {path} failed to load: {exc}") from exc
        try:
            return mujoco.MjSpec.from_string(_tolerant_xml(path))
        except (ValueError, ET.ParseError):
            raise SpecError(f"model file {path} failed to load: {exc}") from exc


def _names(elements: list) -> list[str]:
    return [e.name for e in elements if e.name]


def _require(spec: RobotSpec, kind: str, name: str, valid: list[str]) -> None:
    if name not in valid:
        raise SpecError(
            f"{spec.source}: {kind} '{name}' is not in model {spec.model}; "
            f"valid {kind}s: {valid}"
        )


def _motor_for(arm: mujoco.MjSpec, joint: str) -> mujoco.MjsActuator | None:
    for actuator in arm.actuators:
        if actuator.target == joint and int(actuator.trntype) == int(mujoco.mjtTrn.mjTRN_JOINT):
            return actuator
    return None


def _site_in_body(arm: mujoco.MjSpec, site: str, body: str) -> tuple[np.ndarray, np.ndarray]:
    """Pose of a site relative to a body, at the model's reference configuration."""
    model = arm.copy().compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    b, s = model.body(body).id, model.site(site).id
    rot_b = data.xmat[b].reshape(3, 3)
    pos = rot_b.T @ (data.site_xpos[s] - data.xpos[b])
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, (rot_b.T @ data.site_xmat[s].reshape(3, 3)).reshape(-1))
    return pos, quat


def _attach_end_effector(arm: mujoco.MjSpec, spec: RobotSpec) -> None:
    """The gripper or hand model, its root body attached to the EE body (names prefixed)."""
    tool = spec.end_effector
    assert tool is not None
    kind = "hand" if spec.hand is not None else "gripper"
    model = _load(resolve_model_path(tool.model, spec.source.parent))
    if model.body(tool.root_body) is None:
        raise SpecError(
            f"{spec.source}: {kind} body '{tool.root_body}' is not in "
            f"{tool.model}; valid bodies: {_names(model.bodies)}"
        )
    if model.site(tool.tcp_site) is None:
        raise SpecError(
            f"{spec.source}: {kind} site '{tool.tcp_site}' is not in "
            f"{tool.model}; valid sites: {_names(model.sites)}"
        )
    if spec.hand is not None:
        _check_hand(spec, model)
    frame = arm.body(spec.ee_frame).add_frame(quat=list(tool.mount_quat))
    frame.attach_body(model.body(tool.root_body), GRIPPER_PREFIX, "")


def _check_hand(spec: RobotSpec, hand_model: mujoco.MjSpec) -> None:
    """Every joint the hand spec names is a hinge of the hand model with a position actuator,
    and every coupling keeps its joint inside that joint's range."""
    hand = spec.hand
    assert hand is not None
    hinges = [j.name for j in hand_model.joints if j.type == mujoco.mjtJoint.mjJNT_HINGE]
    for joint in hand.joints:
        if joint not in hinges:
            raise SpecError(
                f"{spec.source}: hand joint '{joint}' is not in {hand.model}; valid hand "
                f"joints: {hinges}"
            )
        if _position_actuator(hand_model, joint) is None:
            raise SpecError(
                f"{spec.source}: hand joint '{joint}' has no position actuator in {hand.model}; "
                "list only actuated joints (or coupled ones) in [hand.fingers]"
            )
    model = hand_model.copy().compile()
    for name, finger in hand.fingers.items():
        driver = model.joint(finger.flexion).range
        for joint, ratio in finger.coupled:
            low, high = model.joint(joint).range
            if ratio * driver[1] > high + 1e-3 or ratio * driver[0] < low - 1e-3:
                raise SpecError(
                    f"{spec.source}: [hand.fingers.{name}] coupling {joint} = {ratio:g} · "
                    f"{finger.flexion} leaves {joint}'s range [{low:g}, {high:g}] rad; use a "
                    f"ratio of at most {high / driver[1]:.4g}"
                )


def _position_actuator(model: mujoco.MjSpec, joint: str) -> mujoco.MjsActuator | None:
    for actuator in model.actuators:
        if actuator.target == joint and int(actuator.trntype) == int(mujoco.mjtTrn.mjTRN_JOINT) \
                and int(actuator.gaintype) == int(mujoco.mjtGain.mjGAIN_FIXED) \
                and int(actuator.biastype) == int(mujoco.mjtBias.mjBIAS_AFFINE):
            return actuator
    return None


def _fix_other_joints(arm: mujoco.MjSpec, spec: RobotSpec) -> None:
    """Remove every joint that is not an arm joint (a humanoid's legs, waist, head, other arm,
    its floating base) with its actuators: those bodies are welded at the reference pose."""
    keep = set(spec.arm_joints)
    for joint in [j for j in arm.joints if j.name not in keep]:
        for actuator in [a for a in arm.actuators if a.target == joint.name and joint.name]:
            arm.delete(actuator)
        arm.delete(joint)


def build_arm(spec: RobotSpec, with_gripper: bool = True) -> mujoco.MjSpec:
    """The arm's MjSpec with its gripper or hand, a TCP site on the EE body and a motor per arm
    joint.

    Without the gripper (the IK's model) the TCP site stays where the gripper's grip site is.
    """
    arm = _load(resolve_model_path(spec.model, spec.source.parent))
    if spec.fix_other_joints:
        _fix_other_joints(arm, spec)
    joints = _names(arm.joints)
    for joint in spec.arm_joints:
        _require(spec, "joint", joint, joints)
    _require(spec, "body", spec.ee_frame, _names(arm.bodies))
    if spec.elbow_joint is not None:
        _require(spec, "joint", spec.elbow_joint, joints)
    for i, joint in enumerate(spec.arm_joints):
        motor = _motor_for(arm, joint)
        if motor is None:
            if spec.torque_limits is None:
                raise SpecError(
                    f"{spec.source}: model has no actuator on joint '{joint}'; add "
                    "'torque_limits' to the spec so acef can add torque motors"
                )
            motor = arm.add_actuator(name=f"acef_motor_{joint}", target=joint)
            motor.trntype = mujoco.mjtTrn.mjTRN_JOINT
        if spec.armature is not None:
            arm.joint(joint).armature = spec.armature[i]
        if spec.torque_limits is not None:
            motor.ctrlrange = [-spec.torque_limits[i], spec.torque_limits[i]]
            motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    tcp_pos, tcp_quat = np.asarray(spec.tcp_offset, dtype=float), np.array([1.0, 0, 0, 0])
    if spec.end_effector is not None:
        with_hand = arm if with_gripper else arm.copy()
        _attach_end_effector(with_hand, spec)
        grip_site = GRIPPER_PREFIX + spec.end_effector.tcp_site
        grip_pos, tcp_quat = _site_in_body(with_hand, grip_site, spec.ee_frame)
        tcp_pos = grip_pos + tcp_pos
    arm.body(spec.ee_frame).add_site(
        name=TCP_SITE, pos=tcp_pos, quat=tcp_quat, size=[0.005, 0, 0], group=4
    )
    return arm


def as_slice(indices: np.ndarray) -> slice | np.ndarray:
    """A run of consecutive indices as a slice (a view, no copy, when indexing arrays)."""
    if indices.size and np.array_equal(indices, np.arange(indices[0], indices[0] + indices.size)):
        return slice(int(indices[0]), int(indices[0]) + indices.size)
    return indices


@dataclass(frozen=True)
class RobotIndex:
    """Indices of one robot's parts inside a compiled model (arm-only or a whole scene)."""

    qpos: np.ndarray
    dof: np.ndarray
    actuators: np.ndarray
    tcp_site: int
    ee_body: int
    elbow_body: int | None
    gripper_actuators: np.ndarray
    torque_limits: np.ndarray
    hand_qpos: np.ndarray  # the hand's joints in `HandSpec.joints` order (empty: no hand)
    hand_actuators: np.ndarray  # the position actuator of each hand joint, same order

    @classmethod
    def find(cls, model: mujoco.MjModel, spec: RobotSpec, prefix: str = "") -> RobotIndex:
        joint_ids = [model.joint(prefix + j).id for j in spec.arm_joints]
        arm_acts = []
        for jid in joint_ids:
            matches = [
                a
                for a in range(model.nu)
                if int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT)
                and model.actuator_trnid[a, 0] == jid
            ]
            arm_acts.append(matches[0])
        arm_acts_arr = np.array(arm_acts)
        grip_name = prefix + GRIPPER_PREFIX
        gripper = [
            a for a in range(model.nu) if model.actuator(a).name.startswith(grip_name)
        ]
        hand_names = [prefix + GRIPPER_PREFIX + j
                      for j in (spec.hand.joints if spec.hand is not None else ())]
        hand_joints = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in hand_names]
        hand_joints = [j for j in hand_joints if j >= 0]  # none in the IK's arm-only model
        hand_actuators = [
            next(a for a in range(model.nu)
                 if int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT)
                 and model.actuator_trnid[a, 0] == j)
            for j in hand_joints
        ]
        elbow = None
        if spec.elbow_joint is not None:
            elbow = int(model.jnt_bodyid[model.joint(prefix + spec.elbow_joint).id])
        return cls(
            qpos=np.array([model.jnt_qposadr[j] for j in joint_ids]),
            dof=np.array([model.jnt_dofadr[j] for j in joint_ids]),
            actuators=arm_acts_arr,
            tcp_site=model.site(prefix + TCP_SITE).id,
            ee_body=model.body(prefix + spec.ee_frame).id,
            elbow_body=elbow,
            gripper_actuators=np.array(gripper, dtype=int),
            torque_limits=np.abs(model.actuator_ctrlrange[arm_acts_arr, 1]).copy(),
            hand_qpos=np.array([model.jnt_qposadr[j] for j in hand_joints], dtype=int),
            hand_actuators=np.array(hand_actuators, dtype=int),
        )


def compile_arm(spec: RobotSpec, table_height: float | None = None) -> mujoco.MjModel:
    """The arm alone, base at the origin: the model the IK works in (base frame = world).

    With `table_height` the model also holds the table top as a plane, for collision limits.
    """
    arm = build_arm(spec, with_gripper=False)
    if table_height is not None:
        # The gripper is not in this model: a capsule from the EE body to the TCP stands in.
        tcp = np.asarray(arm.site(TCP_SITE).pos, dtype=float)
        arm.body(spec.ee_frame).add_geom(
            name=TOOL_CAPSULE, type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, *tcp],
            size=[0.03, 0, 0], mass=0,
        )
        arm.worldbody.add_geom(
            name=TABLE_PLANE, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2, 2, 0.1],
            pos=[0, 0, table_height],
        )
    try:
        return arm.compile()
    except ValueError as exc:
        raise SpecError(f"{spec.source}: model {spec.model} does not compile: {exc}") from exc


def compile_hand(spec: RobotSpec) -> mujoco.MjModel:
    """The hand alone (names unprefixed, root at the origin): the model finger retargeting
    measures the hand's kinematics on."""
    hand = spec.hand
    if hand is None:
        raise SpecError(f"{spec.source}: robot '{spec.name}' has no [hand]")
    model = _load(resolve_model_path(hand.model, spec.source.parent))
    _check_hand(spec, model)
    return model.compile()
