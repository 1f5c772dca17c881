"""A follower's simulation scene: the robot on a mount beside a table, lights and two cameras.

The layout follows robosuite's table arena (table top 0.8 m, robot base 0.56 m behind the table
centre) so that task definitions taken from robosuite keep their numbers.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from acef.robots.model import GRIPPER_PREFIX, TCP_SITE, build_arm, resolve_model_path
from acef.robots.spec import RobotSpec

AGENTVIEW = "agentview"
WRIST = "wrist"
TABLE = "table"
ROBOT_PREFIX = "robot/"


@dataclass(frozen=True)
class TableLayout:
    """Where things stand, in the world frame (m). Table centre at the origin."""

    table_size: tuple[float, float, float] = (0.8, 0.8, 0.05)
    table_height: float = 0.8
    table_friction: tuple[float, float, float] = (1.0, 0.005, 0.0001)
    robot_base: tuple[float, float, float] = (-0.56, 0.0, 0.912)
    timestep: float = 0.001

    @property
    def table_top(self) -> float:
        return self.table_height

    @property
    def table_top_in_base(self) -> float:
        """The table top's height in the robot's base frame (where targets live)."""
        return self.table_height - self.robot_base[2]


def _add_table(world: mujoco.MjsBody, layout: TableLayout) -> None:
    sx, sy, sz = (s / 2 for s in layout.table_size)
    table = world.add_body(name=TABLE, pos=[0, 0, layout.table_height - sz])
    table.add_geom(
        name=TABLE,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[sx, sy, sz],
        friction=layout.table_friction,
        rgba=[0.55, 0.45, 0.35, 1],
    )
    leg_height = (layout.table_height - 2 * sz) / 2
    for i, (x, y) in enumerate([(1, 1), (1, -1), (-1, 1), (-1, -1)]):
        table.add_geom(
            name=f"table_leg{i}",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[0.025, leg_height, 0],
            pos=[x * (sx - 0.1), y * (sy - 0.1), -sz - leg_height],
            contype=0,
            conaffinity=0,
            rgba=[0.3, 0.3, 0.3, 1],
        )


def _add_mount(world: mujoco.MjsBody, layout: TableLayout) -> None:
    x, y, z = layout.robot_base
    world.add_geom(
        name="mount",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.18, z / 2, 0],
        pos=[x - 0.02, y, z / 2],
        contype=0,
        conaffinity=0,
        rgba=[0.2, 0.2, 0.2, 1],
    )


def _add_wrist_camera(arm: mujoco.MjSpec, spec: RobotSpec) -> None:
    """A camera behind the TCP looking along the tool axis (the TCP's +z)."""
    tcp = arm.site(TCP_SITE)
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, np.asarray(tcp.quat, dtype=float))
    rot = rot.reshape(3, 3)
    # A MuJoCo camera looks along its -z: flip the TCP frame about its x axis.
    cam_rot = rot @ np.diag([1.0, -1.0, -1.0])
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, cam_rot.reshape(-1))
    pos = np.asarray(tcp.pos) - rot[:, 2] * 0.12 + rot[:, 0] * 0.06
    arm.body(spec.ee_frame).add_camera(name=WRIST, pos=pos, quat=quat, fovy=75)


def build_scene(spec: RobotSpec, layout: TableLayout | None = None) -> mujoco.MjSpec:
    """The scene as an MjSpec, so tasks can add their objects before compiling."""
    layout = layout or TableLayout()
    scene = mujoco.MjSpec()
    scene.modelname = f"acef_{spec.name}"
    scene.compiler.degree = False
    scene.option.timestep = layout.timestep
    scene.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    scene.visual.global_.offwidth = 640
    scene.visual.global_.offheight = 480
    world = scene.worldbody
    world.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1], rgba=[0.8, 0.8, 0.8, 1]
    )
    world.add_light(name="key", pos=[0.5, -0.5, 3.0], dir=[-0.2, 0.2, -1.0], castshadow=False)
    world.add_light(name="fill", pos=[-1.0, 1.0, 2.5], dir=[0.4, -0.4, -1.0], castshadow=False)
    world.add_camera(
        name=AGENTVIEW, pos=[0.5, 0.0, 1.35], quat=[0.653, 0.271, 0.271, 0.653], fovy=45
    )
    _add_table(world, layout)
    _add_mount(world, layout)
    arm = build_arm(spec, with_gripper=True)
    _disable_self_collision(arm)
    _add_wrist_camera(arm, spec)
    mount_top = world.add_frame(pos=list(layout.robot_base))
    mount_top.attach_body(arm.body(_root_body(arm)), ROBOT_PREFIX, "")
    return scene


def _disable_self_collision(arm: mujoco.MjSpec) -> None:
    """Robot geoms touch the world but not each other (vendor grippers overlap at rest).

    contype 2 / conaffinity 1 against the world's default 1 / 1: robot-robot pairs fail MuJoCo's
    bitmask test both ways, robot-world pairs pass it.
    """
    for geom in arm.geoms:
        if geom.contype or geom.conaffinity:
            geom.contype, geom.conaffinity = 2, 1


def _root_body(arm: mujoco.MjSpec) -> str:
    """The arm's top body (its base), the one attached to the mount."""
    return arm.worldbody.first_body().name


def compile_scene(spec: RobotSpec, layout: TableLayout | None = None) -> mujoco.MjModel:
    return build_scene(spec, layout).compile()


def _asset_dirs(model_file: Path) -> dict[str, Path]:
    """Where a model file's relative mesh / texture / hfield references are resolved from."""
    root = ET.parse(model_file).getroot()
    compiler = root.find("compiler")

    def get(attr: str) -> str:
        return compiler.get(attr, "") if compiler is not None else ""

    return {"mesh": model_file.parent / get("meshdir"),
            "texture": model_file.parent / get("texturedir"), "hfield": model_file.parent}


def portable_scene_xml(spec: RobotSpec, scene: mujoco.MjSpec) -> str:
    """The scene as MJCF text that compiles anywhere on this install (asset paths absolute).

    `MjSpec.to_xml` keeps the file references of attached models relative to *their* files,
    so the text alone does not compile. The robot's and gripper's model files say where those
    references point. Note that the XML writer rounds some numbers (quaternions to 6 digits):
    simulate the model compiled from this text, as `record_sim` does, so that the stored
    model is exactly the one that produced the stored states.
    """
    scene = scene.copy()
    robot_dirs = _asset_dirs(resolve_model_path(spec.model, spec.source.parent))
    tool = spec.end_effector
    gripper_dirs = (_asset_dirs(resolve_model_path(tool.model, spec.source.parent))
                    if tool is not None else None)
    base = Path(scene.modelfiledir or ".")
    scene_dirs = {"mesh": base / scene.meshdir, "texture": base / scene.texturedir,
                  "hfield": base}
    kinds = (("mesh", scene.meshes), ("texture", scene.textures), ("hfield", scene.hfields))
    for kind, elements in kinds:
        for element in elements:
            if not element.file or Path(element.file).is_absolute():
                continue
            candidates = [robot_dirs, scene_dirs]
            if gripper_dirs is not None:
                first = element.name.startswith(ROBOT_PREFIX + GRIPPER_PREFIX)
                candidates.insert(0 if first else 1, gripper_dirs)
            found = [d[kind] / element.file for d in candidates
                     if (d[kind] / element.file).is_file()]
            if not found:
                raise FileNotFoundError(f"{kind} '{element.name}': file '{element.file}' not "
                                        "found beside the robot, gripper or scene model files")
            element.file = str(found[0].resolve())
    return scene.to_xml()
