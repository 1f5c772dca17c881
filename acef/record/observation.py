"""What a recording stores and a policy sees of a simulated follower: one function for both.

A demonstration and an evaluation rollout must see the world through the same code, or the
policy is trained on one observation and run on another. `Observer.observe` gives the state
keys of the instant after the last physics step (read from a scratch `MjData`, so the
follower's own data is never touched):

    robot/qpos, robot/qvel     arm joints (rad, rad/s)
    robot/gripper              the gripper actuators' lengths (the fingers' opening)
    ee/pos, ee/quat            TCP pose in the robot's base frame
    force/contact_estimate     the follower's estimate of the contact force at the TCP (N,
                               base frame; `SimFollower.contact_force`: its momentum observer
                               on the spec's model, updated inside every control step, so a
                               rollout that steps the follower as the loop did reads the
                               estimate the operator's cue rendered)
    privileged/object_pose     per free object x, y, z (world) and yaw folded into ±45° (a
                               square box looks the same every 90°): for analysis, never a
                               default policy input

`Observer.tracking_cue` the force channels a policy can have. A policy commands joints at the
recording rate and holds each command until the next, so the cue it can compute (in a rollout
and on a robot alike) is the tracking error of the command it holds, FK(q_held) − TCP, and
the paper's factor of it (with the TCP speed held as the loop's spring holds it). Recordings
store the same: the error of the previous frame's command (zero at an episode's first frame).
Two things it is not, on purpose: the loop's Δee (IK target − TCP, `force/delta_ee`, what the
operator felt) also holds the IK's lag (~0.6 mm median, 1.4 mm max on recorded Lift
demonstrations, against a 2 mm median Δee), which a rollout has no IK to reproduce; and the
error of the frame's own command would hand the policy the action it is to predict.

    force/tracking_error       FK(q_held) − TCP (m; base frame = world axes)
    force/tracking_factor      feedback_factor(|error|, held TCP speed)

and `StateRenderer.images` the camera keys of a stored `sim/state` row, as the recorder's
render process draws them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import mujoco
import numpy as np

from acef.feedback.factor import feedback_factor, velocity_term
from acef.feedback.spring import FeedbackConfig
from acef.record.replay import restore_state
from acef.record.schema import CAMERA_PREFIX, CONTACT_ESTIMATE, OBJECT_POSE
from acef.robots.scene import ROBOT_PREFIX
from acef.sim.follower import SimFollower


def free_objects(model: mujoco.MjModel) -> list[tuple[str, int]]:
    """(body name, qpos address) of the scene's free objects, in model order (not the robot)."""
    out = []
    for j in range(model.njnt):
        if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE):
            name = model.body(int(model.jnt_bodyid[j])).name
            if not name.startswith(ROBOT_PREFIX):
                out.append((name, int(model.jnt_qposadr[j])))
    return out


def folded_yaw(w: float, x: float, y: float, z: float) -> float:
    """Yaw about world z (ZYX Euler) of a wxyz quaternion, folded into [−45°, 45°); the
    quaternion need not be normalised (a free joint's qpos drifts from unit norm)."""
    yaw = math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)
    return (yaw + math.pi / 4) % (math.pi / 2) - math.pi / 4


class Observer:
    """The state keys of a follower's scene (see the module docstring)."""

    def __init__(self, follower: SimFollower):
        self.follower = follower
        self.model = follower.model
        self.objects = free_objects(follower.model)
        self._scratch = mujoco.MjData(follower.model)
        self._quat = np.empty(4)

    @property
    def object_names(self) -> list[str]:
        return [name for name, _ in self.objects]

    @property
    def gripper_size(self) -> int:
        return int(self.follower.index.gripper_actuators.size)

    def observe(self) -> dict[str, np.ndarray]:
        f, model, scratch = self.follower, self.model, self._scratch
        data = f.data
        scratch.qpos[:] = data.qpos
        scratch.mocap_pos[:] = data.mocap_pos
        scratch.mocap_quat[:] = data.mocap_quat
        # positions, tendons and transmissions: what a gripper's actuator length depends on
        mujoco.mj_kinematics(model, scratch)
        mujoco.mj_comPos(model, scratch)
        mujoco.mj_tendon(model, scratch)
        mujoco.mj_transmission(model, scratch)
        site = f.index.tcp_site
        mujoco.mju_mat2Quat(self._quat, scratch.site_xmat[site])
        frame = {
            "robot/qpos": f.q,
            "robot/qvel": f.qd,
            "ee/pos": scratch.site_xpos[site] - f.base,
            "ee/quat": self._quat.copy(),
            CONTACT_ESTIMATE: f.contact_force(),
        }
        if self.gripper_size:
            frame["robot/gripper"] = scratch.actuator_length[f.index.gripper_actuators].copy()
        if self.objects:
            qpos = data.qpos
            frame[OBJECT_POSE] = np.array([
                value for _, a in self.objects
                for value in (qpos[a], qpos[a + 1], qpos[a + 2],
                              folded_yaw(qpos[a + 3], qpos[a + 4], qpos[a + 5], qpos[a + 6]))])
        return frame

    def tracking_cue(self, q_target: np.ndarray, held_speed: float,
                     config: FeedbackConfig) -> dict[str, np.ndarray]:
        """`force/tracking_error` and `force/tracking_factor` for the joint command
        `q_target` (see the module docstring), after the last physics step."""
        f, model, scratch = self.follower, self.model, self._scratch
        site = f.index.tcp_site
        scratch.qpos[:] = f.data.qpos
        mujoco.mj_kinematics(model, scratch)
        tcp = scratch.site_xpos[site].copy()
        scratch.qpos[f.index.qpos] = q_target
        mujoco.mj_kinematics(model, scratch)
        error = scratch.site_xpos[site] - tcp
        factor = feedback_factor(float(np.linalg.norm(error)), held_speed, config.alpha,
                                 config.v_ref, velocity_term(config.velocity_term))
        return {"force/tracking_error": error, "force/tracking_factor": np.array([factor])}


class HeldSpeed:
    """The TCP speed through the decaying peak detector of `VirtualSpring` (the factor's
    speed), for rollouts, where no spring runs: `update` every control step."""

    def __init__(self, config: FeedbackConfig):
        self.hold_s = config.speed_hold_s
        self.value = 0.0

    def update(self, speed: float, dt: float) -> float:
        decay = math.exp(-dt / self.hold_s) if self.hold_s > 0 else 0.0
        self.value = max(speed, self.value * decay)
        return self.value


def camera_option() -> mujoco.MjvOption:
    """What a recorded or policy camera draws: no sites. The robot files' sites are markers
    (robosuite's grip-site cylinder is a 10 m green line through the gripper; robosuite hides
    it in its own cameras), not part of the scene a policy should learn from."""
    option = mujoco.MjvOption()
    option.sitegroup[:] = 0
    return option


class StateRenderer:
    """Offscreen images of stored states: restore a `sim/state` row, render each camera.

    The recorder's render process and policy rollouts both draw through it, so a policy sees
    what its demonstrations stored. MuJoCo picks its GL backend when it is imported: set
    MUJOCO_GL (egl or osmesa here) before the first `import mujoco` of the process.
    """

    def __init__(self, xml_or_model: str | mujoco.MjModel, cameras: Mapping[str, str],
                 size: tuple[int, int]):
        self.model = (mujoco.MjModel.from_xml_string(xml_or_model)
                      if isinstance(xml_or_model, str) else xml_or_model)
        self.data = mujoco.MjData(self.model)
        self.cameras = dict(cameras)
        self.renderer: mujoco.Renderer | None = None
        self.option = camera_option()
        if self.cameras:
            for name in self.cameras.values():
                self.model.camera(name)  # a clear KeyError now rather than at the first frame
            self.renderer = mujoco.Renderer(self.model, *size)
            flags = self.renderer.scene.flags
            for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION,
                         mujoco.mjtRndFlag.mjRND_SKYBOX):
                flags[flag] = 0  # software GL: these triple the cost of a small frame

    def images(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """`camera/<name>` → (H, W, 3) uint8 of state row `state`."""
        if self.renderer is None:
            return {}
        restore_state(self.model, self.data, state)
        out = {}
        for key, camera in self.cameras.items():
            self.renderer.update_scene(self.data, camera=camera, scene_option=self.option)
            out[CAMERA_PREFIX + key] = self.renderer.render()
        return out

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None
