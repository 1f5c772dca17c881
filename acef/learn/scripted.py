"""Scripted Lift demonstrations: a waypoint operator on seeded Lift instances, written as an
acef dataset. They stand in for teleoperated data in tests and in the imitation experiment.

The scripted operator picks the cube with IK waypoints (`acef.sim.tasks.script.Driver`): above
the cube with the gripper turned to its yaw, down, close, lift. How it finds the grasp depth is
what `feedback` changes, a deliberately simple model of the paper's observation that operators
"use the collision with the table as an indicator of when to close the gripper":

- with feedback it descends in small steps until the force cue (the paper's factor computed
  from the tracking error Δee and the TCP speed, `Instance.force_cue`) exceeds
  `CONTACT_FACTOR`, backs off a
  few millimetres and closes: the grasp depth is the same in every demonstration;
- without feedback it descends to a visually estimated depth, the true one plus N(0, σ) with
  σ = `DEPTH_NOISE_M`, and hesitates a variable time before closing.

Both operators vary their speeds by ±20 %. Only successful episodes are written (the paper
trained on its successful demonstrations too); the attempt count is reported.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from acef.errors import InputError
from acef.learn.sim import Cameras, Instance, Observer
from acef.record.hdf5 import DatasetWriter
from acef.record.recorder import SIM_CAMERAS
from acef.record.replay import capture_state, state_size
from acef.record.schema import CAMERA_PREFIX, Features, frame_features
from acef.record.session import sim_env_args
from acef.sim.tasks.script import Driver

CONTACT_FACTOR = 0.3  # the cue at which the feedback operator "feels" the table
BACK_OFF_M = 0.006  # how far it rises again before closing
DEPTH_NOISE_M = 0.008  # the no-feedback operator's depth misjudgement (1 σ)
STEP_M = 0.003  # descent increment while feeling for contact
SCHEMA_KEYS = ("robot/qpos", "robot/qvel", "action/q_target", "action/gripper", "ee/target_pos",
               "ee/pos", "ee/quat", "force/delta_ee", "force/factor", "time")


def demo_features(instance: Observer, image_size: tuple[int, int] | None) -> Features:
    """The recorded schema: the teleop frame's robot, action and force keys (no leader or IMU:
    nobody holds one), the gripper opening, the objects' poses, sim state and cameras."""
    spec, model = instance.spec, instance.model
    cams = tuple(SIM_CAMERAS) if image_size else ()
    base = frame_features(len(spec.arm_joints), state_size(model), cams, image_size or (1, 1),
                          joint_names=spec.arm_joints)
    obs = instance.observe()
    features = {k: base[k] for k in SCHEMA_KEYS}
    features["robot/gripper"] = {"dtype": "float64", "shape": obs["robot/gripper"].shape,
                                 "names": None}
    features["object/pose"] = {
        "dtype": "float64", "shape": obs["object/pose"].shape,
        "names": [f"{o}_{a}" for o in instance.objects for a in ("x", "y", "z", "yaw")],
    }
    features.update({k: v for k, v in base.items()
                     if k == "sim/state" or k.startswith(CAMERA_PREFIX)})
    return features


class _Recorder:
    """Captures a frame every `every` physics steps while the driver moves."""

    def __init__(self, instance: Instance, drive: Driver, every: int, cameras: Cameras | None):
        self.instance, self.drive, self.every, self.cameras = instance, drive, every, cameras
        self.gripper = 0.0
        self.frames: list[dict[str, np.ndarray]] = []
        self._steps = 0

    def factor(self) -> float:
        """The force cue the operator feels for the current command."""
        return float(self.instance.force_cue(self.drive.ik.q)["force/factor"][0])

    def __call__(self) -> None:
        self._steps += 1
        if (self._steps - 1) % self.every:
            return
        inst = self.instance
        frame: dict[str, Any] = inst.observe()
        frame.update(inst.force_cue(self.drive.ik.q))
        frame.update({
            "action/q_target": self.drive.ik.q.copy(),
            "action/gripper": np.array([self.gripper]),
            "ee/target_pos": self.drive.target - inst.follower.base,
            "time": np.array([inst.data.time]),
            "sim/state": capture_state(inst.model, inst.data),
        })
        if self.cameras is not None:
            frame.update(self.cameras.render(inst.data))
        self.frames.append(frame)

    def grip(self, closure: float, wait: float) -> None:
        self.gripper = closure
        self.drive.grip(closure, wait)


def scripted_lift(instance: Instance, rng: np.random.Generator, feedback: bool,
                  rate_hz: float = 20.0, cameras: Cameras | None = None
                  ) -> list[dict[str, np.ndarray]]:
    """Run one scripted pick on `instance`; returns its frames (success is the task's)."""
    drive = Driver(instance.follower, instance.task)
    rec = _Recorder(instance, drive, max(1, round(1.0 / (rate_hz * instance.follower.dt))),
                    cameras)
    drive.on_step = rec
    pace = rng.uniform(0.8, 1.2)
    pose = instance.object_pose()
    cube, yaw = pose[:3], pose[3]
    drive.move(cube + [0, 0, 0.1], yaw=yaw, speed=0.5 * pace, settle=rng.uniform(0.05, 0.2))
    if feedback:
        z, floor = cube[2] + 0.015, instance.task.table_top - 0.01
        drive.move([cube[0], cube[1], z], speed=0.25 * pace, settle=0.05)
        while z > floor and rec.factor() < CONTACT_FACTOR:
            z -= STEP_M
            drive.move([cube[0], cube[1], z], speed=0.05, settle=0.0)
        drive.move(drive.tcp() + [0, 0, BACK_OFF_M], speed=0.05, settle=0.05)
    else:
        depth = cube[2] + rng.normal(0.0, DEPTH_NOISE_M)
        drive.move([cube[0], cube[1], depth], speed=0.25 * pace, settle=rng.uniform(0.1, 0.5))
    rec.grip(1.0, 0.3)
    drive.move(drive.target + [0, 0, 0.12], speed=0.3 * pace, settle=0.3)
    return rec.frames


def _progress(label: str, done: int, total: int, tries: int, started: float) -> None:
    print(f"{label}: {done}/{total} demos ({tries} attempts), {time.perf_counter() - started:.1f}"
          " s", file=sys.stderr, flush=True)


def scripted_lift_demos(
    n: int,
    out_dir: str | Path,
    seed: int = 0,
    image_size: tuple[int, int] | None = None,
    feedback: bool = True,
    robot: str = "panda",
    rate_hz: float = 20.0,
    max_attempts: int | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Write `n` successful scripted Lift demonstrations to the dataset at `out_dir`.

    Attempt j uses task seed `seed + j` (so the instances are those of `evaluate(seed=...)`:
    keep evaluation seeds away from [seed, seed + attempts)). Images (both cameras) are
    rendered only when `image_size` (height, width) is given; that needs MUJOCO_GL set.
    """
    if n < 1:
        raise InputError(f"n must be >= 1, got {n}")
    limit = max_attempts if max_attempts is not None else 3 * n + 5
    started = time.perf_counter()
    writer: DatasetWriter | None = None
    seeds, frames, attempts = [], 0, 0
    label = f"scripted lift ({'feedback' if feedback else 'no feedback'})"
    try:
        while len(seeds) < n and attempts < limit:
            task_seed = seed + attempts
            attempts += 1
            instance = Instance("lift", task_seed, robot)
            cameras = Cameras(instance.model, image_size) if image_size else None
            try:
                rng = np.random.default_rng([task_seed, int(feedback)])
                episode = scripted_lift(instance, rng, feedback, rate_hz, cameras)
            finally:
                if cameras is not None:
                    cameras.close()
            if not instance.task.success(instance.model, instance.data):
                continue
            if writer is None:
                env_args = sim_env_args(instance.spec, "lift", rate_hz, image_size or (0, 0),
                                        SIM_CAMERAS if image_size else {}, instance.follower.dt)
                writer = DatasetWriter(out_dir, env_args, instance.model_xml,
                                       demo_features(instance, image_size))
            writer.begin_episode({"robot": robot, "task": "lift", "seed": task_seed,
                                  "feedback": feedback, "operator": "scripted"},
                                 model_xml=instance.model_xml)
            for frame in episode:
                writer.add_frame(frame)
            writer.end_episode(True, {"task_metrics": instance.task.metrics()})
            seeds.append(task_seed)
            frames += len(episode)
            if progress:
                _progress(label, len(seeds), n, attempts, started)
    finally:
        if writer is not None:
            writer.close()
    if len(seeds) < n:
        raise RuntimeError(f"{label}: only {len(seeds)} of {n} demos succeeded in {attempts} "
                           "attempts")
    return {"path": str(out_dir), "demos": len(seeds), "attempts": attempts,
            "success_rate": len(seeds) / attempts, "frames": frames, "seeds": seeds,
            "feedback": feedback, "wall_seconds": time.perf_counter() - started}
