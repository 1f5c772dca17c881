"""What demonstration scripts and policy rollouts share: a seeded task instance and its frame.

A demonstration and an evaluation rollout must see the world through the same function, or the
policy is trained on one observation and run on another. `Instance` builds the scene of task
seed `s` exactly as the task tests do (build and reset from one `default_rng(s)`), and
`Observer.observe` (of an `Instance`, or of any follower, a teleoperated one included)
returns the low-dimensional keys a policy may read:

    robot/qpos, robot/qvel   arm joints (rad, rad/s)
    robot/gripper            the gripper actuators' joint positions (the fingers' opening)
    object/pose              per free object: world x, y, z and yaw folded into ±45°
                             (a square box looks the same every 90°; LeRobot calls such a
                             vector `observation.environment_state`)
    ee/pos, ee/quat          TCP pose in the robot's base frame

and `force_cue` the force channels (`force/delta_ee`, `force/factor`) for a joint target.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from acef.feedback.factor import feedback_factor, velocity_term
from acef.feedback.spring import FeedbackConfig
from acef.record.recorder import SIM_CAMERAS
from acef.record.schema import CAMERA_PREFIX
from acef.robots.registry import get_spec
from acef.robots.scene import ROBOT_PREFIX, TableLayout, build_scene, portable_scene_xml
from acef.sim.follower import SimFollower
from acef.sim.tasks import make_task
from acef.sim.tasks.base import TaskBase


def free_bodies(model: mujoco.MjModel) -> list[str]:
    """Names of the task's free-floating objects, in model order (the robot has none)."""
    out = []
    for j in range(model.njnt):
        if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE):
            name = model.body(int(model.jnt_bodyid[j])).name
            if not name.startswith(ROBOT_PREFIX):
                out.append(name)
    return out


def folded_yaw(quat_wxyz: np.ndarray) -> float:
    """Yaw about world z folded into [−45°, 45°): the grasp angle of a square box."""
    yaw = Rotation.from_quat(np.roll(quat_wxyz, -1)).as_euler("zyx")[0]
    return float((yaw + np.pi / 4) % (np.pi / 2) - np.pi / 4)


class Observer:
    """The policy's view of a follower: `observe` and `force_cue` (see the module docstring).

    The one observation function of demonstrations (scripted or teleoperated) and rollouts:
    anything that holds a `SimFollower` with a task scene built in it can be observed.
    """

    def __init__(self, follower: SimFollower):
        self.follower = follower
        self.spec = follower.spec
        self.objects = free_bodies(follower.model)
        self._quat = np.empty(4)
        self._scratch = mujoco.MjData(follower.model)

    @property
    def model(self) -> mujoco.MjModel:
        return self.follower.model

    @property
    def data(self) -> mujoco.MjData:
        return self.follower.data

    def object_pose(self) -> np.ndarray:
        model, data = self.model, self.data
        rows = [[*data.xpos[model.body(name).id], folded_yaw(data.xquat[model.body(name).id])]
                for name in self.objects]
        return np.asarray(rows, dtype=float).reshape(-1)

    def observe(self) -> dict[str, np.ndarray]:
        f = self.follower
        mujoco.mju_mat2Quat(self._quat, self.data.site_xmat[f.index.tcp_site])
        return {
            "robot/qpos": f.q,
            "robot/qvel": f.qd,
            "robot/gripper": self.data.actuator_length[f.index.gripper_actuators].copy(),
            "object/pose": self.object_pose(),
            "ee/pos": f.tcp_position().copy(),
            "ee/quat": self._quat.copy(),
        }

    def force_cue(self, q_target: np.ndarray, config: FeedbackConfig | None = None
                  ) -> dict[str, np.ndarray]:
        """Δee = FK(q_target) − TCP (base frame = world axes) and the paper's factor.

        In teleoperation Δee is the IK target minus the TCP; for a joint-space command (a
        script's IK output, a policy's action) the commanded TCP is FK of the command, so
        demonstrations and rollouts compute the cue the same way.
        """
        cfg = config or FeedbackConfig()
        f, scratch = self.follower, self._scratch
        scratch.qpos[:] = self.data.qpos
        scratch.qpos[f.index.qpos] = q_target
        mujoco.mj_kinematics(self.model, scratch)
        delta = scratch.site_xpos[f.index.tcp_site] - self.data.site_xpos[f.index.tcp_site]
        speed = float(np.linalg.norm(f.tcp_velocity()))
        factor = feedback_factor(float(np.linalg.norm(delta)), speed, cfg.alpha, cfg.v_ref,
                                 velocity_term(cfg.velocity_term))
        return {"force/delta_ee": delta, "force/factor": np.array([factor])}


class Instance(Observer):
    """Task seed `seed` on robot `robot`: the follower, the task, and the model's text.

    The follower simulates the model compiled from the stored (portable) XML, so a recorded
    `sim/state` replays exactly on the model saved with the dataset.
    """

    def __init__(self, task: str, seed: int, robot: str = "panda",
                 layout: TableLayout | None = None):
        spec = get_spec(robot)
        self.seed = seed
        self.task: TaskBase = make_task(task)
        rng = np.random.default_rng(seed)
        scene = build_scene(spec, layout)
        self.task.build(scene, rng)
        self.model_xml = portable_scene_xml(spec, scene)
        super().__init__(SimFollower(spec, layout,
                                     scene=mujoco.MjSpec.from_string(self.model_xml)))
        self.task.reset(self.model, self.data, rng)


class Cameras:
    """In-process offscreen rendering of the scene's cameras (`camera/<name>` keys).

    MuJoCo picks its GL backend when it is imported, so MUJOCO_GL (egl or osmesa here) must be
    set in the environment before the first `import mujoco`.
    """

    def __init__(self, model: mujoco.MjModel, size: tuple[int, int],
                 cameras: dict[str, str] | None = None):
        self.cameras = dict(SIM_CAMERAS if cameras is None else cameras)
        try:
            self.renderer = mujoco.Renderer(model, *size)
        except Exception as exc:
            raise RuntimeError(
                f"offscreen rendering failed (MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}): set "
                "MUJOCO_GL=egl (or osmesa) before Python starts") from exc
        flags = self.renderer.scene.flags
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION,
                     mujoco.mjtRndFlag.mjRND_SKYBOX):
            flags[flag] = 0  # software GL: these triple the cost of a small frame

    def render(self, data: mujoco.MjData) -> dict[str, np.ndarray]:
        out = {}
        for key, camera in self.cameras.items():
            self.renderer.update_scene(data, camera=camera)
            out[CAMERA_PREFIX + key] = self.renderer.render().copy()
        return out

    def close(self) -> None:
        self.renderer.close()
