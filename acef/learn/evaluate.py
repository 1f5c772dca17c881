"""Policy rollouts in simulation: success rates, the paper's partial successes, videos.

A rollout runs the follower's soft controller at the physics rate (1 kHz) and the policy at
the dataset's recording rate (20 Hz), holding each joint target and gripper command until the
next policy tick — the same split as on the real robot, where the policy feeds a joint servo.
The force channels a policy may read are computed from the target being held, as in the
demonstrations (`Instance.force_cue`).
An episode ends at the first tick the task reports success (as robomimic's rollouts do) or at
the horizon.

Stack also reports the paper's partial success ("the robot successfully picked up the block
but could not place it"): cube A was held between the fingers above the lift height at some
tick, and the episode did not end in full success.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from acef.errors import InputError
from acef.learn.sim import Cameras, Instance
from acef.learn.train import ACTPolicy, load_policy, torch_threads
from acef.record.video import VideoWriter
from acef.robots.scene import ROBOT_PREFIX
from acef.sim.tasks.base import Contacts

EVAL_SEED = 100_000  # far from the demonstration seeds (0 … a few hundred)


class Controller(Protocol):
    """What a rollout needs from a policy (ACTPolicy and the baselines below)."""

    rate_hz: float
    camera_keys: tuple[str, ...]
    image_size: tuple[int, int] | None

    def reset(self) -> None: ...

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray: ...

    def split(self, action: np.ndarray) -> dict[str, np.ndarray]: ...


class ConstantPolicy:
    """A baseline that always outputs one action: with the data's mean action it is the
    "zero-action" policy, zero in the normalised space the network predicts in."""

    camera_keys: tuple[str, ...] = ()
    image_size = None

    def __init__(self, like: ACTPolicy, action: np.ndarray | None = None):
        self.rate_hz = like.rate_hz
        self.split = like.split
        self.action = like.stats.action_mean.copy() if action is None else np.asarray(action)

    def reset(self) -> None:
        """Stateless."""

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return self.action.copy()


class RandomPolicy:
    """A baseline drawing every action from N(mean, std) of the training actions."""

    camera_keys: tuple[str, ...] = ()
    image_size = None

    def __init__(self, like: ACTPolicy, seed: int = 0):
        self.rate_hz = like.rate_hz
        self.split = like.split
        self.mean, self.std = like.stats.action_mean, like.stats.action_std
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return self.mean + self.std * self.rng.standard_normal(self.mean.shape)


def _picked(instance: Instance, body: str) -> bool:
    """`body` held between two fingers, above the task's lift height."""
    task, model, data = instance.task, instance.model, instance.data
    index = task.index(model)
    lifted = data.xpos[model.body(body).id][2] > task.table_top + task.lift_height
    return bool(lifted and index.grasped(Contacts.read(model, data), index.geoms_named(body)))


def rollout(policy: Controller, task: str, seed: int, robot: str = "panda",
            horizon_s: float = 8.0, video: str | Path | None = None,
            video_size: tuple[int, int] = (128, 128)) -> dict[str, Any]:
    """One episode of `policy` on task seed `seed`; optionally an agentview mp4 at `video`."""
    inst = Instance(task, seed, robot)
    f = inst.follower
    cams = (Cameras(inst.model, policy.image_size)
            if policy.camera_keys and policy.image_size else None)
    recorder = Cameras(inst.model, video_size, {"agentview": "agentview"}) if video else None
    writer = (VideoWriter(video, round(policy.rate_hz), video_size[1], video_size[0])
              if video else None)
    joints = [inst.model.joint(ROBOT_PREFIX + j).id for j in inst.spec.arm_joints]
    limited = inst.model.jnt_limited[joints].astype(bool)
    low = np.where(limited, inst.model.jnt_range[joints, 0], -np.inf)
    high = np.where(limited, inst.model.jnt_range[joints, 1], np.inf)
    every = max(1, round(1.0 / (policy.rate_hz * f.dt)))
    zero = np.zeros(len(inst.spec.arm_joints))
    policy.reset()
    q = f.q
    success, picked, ticks = False, False, 0
    try:
        while ticks < round(horizon_s * policy.rate_hz):
            ticks += 1
            obs = {**inst.observe(), **inst.force_cue(q)}
            if cams is not None:
                obs.update(cams.render(inst.data))
            if recorder is not None and writer is not None:
                writer.write(recorder.render(inst.data)["camera/agentview"])
            action = policy.split(policy.act(obs))
            if action["action/q_target"].shape != low.shape:
                raise InputError(f"the policy commands {action['action/q_target'].size} joints,"
                                 f" {robot} has {low.size}: evaluate on the training robot")
            q = np.clip(action["action/q_target"], low, high)
            if not np.all(np.isfinite(q)):
                raise FloatingPointError(f"policy gave a non-finite joint target {q}")
            if "action/gripper" in action:
                f.set_gripper(float(action["action/gripper"][0]))
            for _ in range(every):
                f.step(q, zero)
                inst.task.step_metrics(inst.model, inst.data)
            if task == "stack":
                picked = picked or _picked(inst, "cubeA")
            if inst.task.success(inst.model, inst.data):
                success = True
                break
    finally:
        for closable in (cams, recorder, writer):
            if closable is not None:
                closable.close()
    out: dict[str, Any] = {"seed": seed, "success": success, "ticks": ticks,
                           "time_s": ticks / policy.rate_hz, "metrics": inst.task.metrics()}
    if task == "stack":
        out["partial"] = picked and not success
    if video:
        out["video"] = str(video)
    return out


def evaluate_policy(policy: Controller, task: str = "lift", episodes: int = 10,
                    robot: str = "panda", seed: int = EVAL_SEED, horizon_s: float = 8.0,
                    videos: str | Path | None = None, n_videos: int = 3,
                    progress: bool = True, label: str = "eval", threads: int | None = 1
                    ) -> dict[str, Any]:
    """`episodes` rollouts on task seeds seed, seed+1, …; videos of the first `n_videos`.

    `threads`: torch's thread count during the rollouts (one query of batch 1 per tick).
    """
    started = time.perf_counter()
    results = []
    for k in range(episodes):
        video = (Path(videos) / f"{task}_seed{seed + k}.mp4"
                 if videos is not None and k < n_videos else None)
        with torch_threads(threads):
            results.append(rollout(policy, task, seed + k, robot, horizon_s, video))
        if progress:
            wins = sum(r["success"] for r in results)
            print(f"{label} {task}: {k + 1}/{episodes} episodes, {wins} successes, "
                  f"{time.perf_counter() - started:.1f} s", file=sys.stderr, flush=True)
    successes = sum(r["success"] for r in results)
    out: dict[str, Any] = {
        "task": task, "robot": robot, "episodes": episodes, "seeds": [seed, seed + episodes - 1],
        "successes": successes, "success_rate": successes / episodes,
        "horizon_s": horizon_s, "wall_seconds": time.perf_counter() - started,
        "per_episode": results,
    }
    if task == "stack":
        partial = sum(r["partial"] for r in results)
        out["partial_successes"] = partial
        out["partial_rate"] = partial / episodes
    return out


def evaluate(ckpt: str | Path, task: str = "lift", episodes: int = 10, robot: str = "panda",
             seed: int = EVAL_SEED, horizon_s: float | None = None,
             videos: str | Path | None = None, n_videos: int = 3,
             progress: bool = True, threads: int | None = 1) -> dict[str, Any]:
    """Roll the checkpoint's policy out; the horizon defaults to twice the longest demo."""
    policy = load_policy(ckpt)
    horizon = horizon_s if horizon_s is not None else 2.0 * policy.max_demo_s
    out = evaluate_policy(policy, task, episodes, robot, seed, horizon, videos, n_videos,
                          progress, threads=threads)
    out["ckpt"] = str(ckpt)
    out["train_steps"] = policy.step
    return out
