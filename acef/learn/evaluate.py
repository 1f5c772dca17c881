"""Policy rollouts in simulation: success rates with intervals, failure causes, videos.

A rollout runs the follower's soft controller at the physics rate (1 kHz) and the policy at
the dataset's recording rate (20 Hz), holding each joint target and gripper command until the
next policy tick — the same split as on the real robot, where the policy feeds a joint servo.
The policy sees what its demonstrations stored, through the same functions
(`acef.record.observation`: the state keys, the follower's contact-force estimate, the force
channels of the held command, the cameras rendered from the simulator state at the recorded
size). The estimate comes from the follower's own observer, stepped inside every control step
as in a recording, on the same model error and noise seed (the task seed). An episode ends
at the first tick the task reports success (as robomimic's rollouts do) or at the horizon.

Failures are explained by `acef.assembly.outcome` ("never grasped an object", "grasped, never
lifted", "lifted, not placed", …). The paper's partial success ("the robot successfully picked
up the block but could not place it", reported for Stack) is "lifted, not placed", and like
the paper (Stack: 44.4 % = 4 of 9) it is a rate over the failed episodes.
"""

from __future__ import annotations

import math
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from acef.assembly.outcome import Progress, failure_cause
from acef.errors import InputError
from acef.feedback.spring import FeedbackConfig
from acef.learn.sim import Instance
from acef.learn.train import ACTPolicy, load_policy, torch_threads
from acef.metrics.intervals import wilson
from acef.record.observation import HeldSpeed, Observer, StateRenderer
from acef.record.recorder import SIM_CAMERAS
from acef.record.replay import capture_state
from acef.record.schema import CAMERA_PREFIX
from acef.record.video import VideoWriter
from acef.robots.scene import ROBOT_PREFIX

EVAL_SEED = 100_000  # far from the demonstration seeds (0 … a few hundred)
PARTIAL = "lifted, not placed"  # the paper's partial success, as `acef.assembly.outcome` words it
VIDEO_SIZE = (128, 128)  # for policies without cameras


class Controller(Protocol):
    """What a rollout needs from a policy (ACTPolicy and the baselines below)."""

    rate_hz: float
    camera_keys: tuple[str, ...]
    render_size: tuple[int, int] | None
    velocity_term: str

    def reset(self) -> None: ...

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray: ...

    def split(self, action: np.ndarray) -> dict[str, np.ndarray]: ...


class ConstantPolicy:
    """A baseline that always outputs one action: with the data's mean action it is the
    "zero-action" policy, zero in the normalised space the network predicts in."""

    camera_keys: tuple[str, ...] = ()
    render_size = None

    def __init__(self, like: ACTPolicy, action: np.ndarray | None = None):
        self.rate_hz = like.rate_hz
        self.split = like.split
        self.velocity_term = like.velocity_term
        self.action = like.stats.action_mean.copy() if action is None else np.asarray(action)

    def reset(self) -> None:
        """Stateless."""

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return self.action.copy()


class RandomPolicy:
    """A baseline drawing every action from N(mean, std) of the training actions."""

    camera_keys: tuple[str, ...] = ()
    render_size = None

    def __init__(self, like: ACTPolicy, seed: int = 0):
        self.rate_hz = like.rate_hz
        self.split = like.split
        self.velocity_term = like.velocity_term
        self.mean, self.std = like.stats.action_mean, like.stats.action_std
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return self.mean + self.std * self.rng.standard_normal(self.mean.shape)


def _side_by_side(images: dict[str, np.ndarray]) -> np.ndarray:
    return np.concatenate([images[CAMERA_PREFIX + name] for name in SIM_CAMERAS], axis=1)


def rollout(policy: Controller, task: str, seed: int, robot: str = "panda",
            horizon_s: float = 8.0, video: str | Path | None = None) -> dict[str, Any]:
    """One episode of `policy` on task seed `seed`; optionally an mp4 of both cameras."""
    inst = Instance(task, seed, robot)
    f, model, data = inst.follower, inst.model, inst.data
    observer = Observer(f)
    feedback = FeedbackConfig(velocity_term=policy.velocity_term)
    held = HeldSpeed(feedback)
    progress = Progress(inst.task, model)
    cams = (StateRenderer(model, SIM_CAMERAS, policy.render_size)
            if policy.camera_keys and policy.render_size else None)
    film = cams or (StateRenderer(model, SIM_CAMERAS, VIDEO_SIZE) if video else None)
    writer = None
    if video and film is not None:
        height, width = film.renderer.height, film.renderer.width  # type: ignore[union-attr]
        writer = VideoWriter(video, round(policy.rate_hz), width * len(SIM_CAMERAS), height)
    joints = [model.joint(ROBOT_PREFIX + j).id for j in inst.spec.arm_joints]
    limited = model.jnt_limited[joints].astype(bool)
    low = np.where(limited, model.jnt_range[joints, 0], -np.inf)
    high = np.where(limited, model.jnt_range[joints, 1], np.inf)
    every = max(1, round(1.0 / (policy.rate_hz * f.dt)))
    zero = np.zeros(len(inst.spec.arm_joints))
    policy.reset()
    q = f.q
    success, ticks = False, 0
    try:
        while ticks < round(horizon_s * policy.rate_hz):
            ticks += 1
            obs = observer.observe()
            obs.update(observer.tracking_cue(q, held.value, feedback))
            if film is not None:
                images = film.images(capture_state(model, data))
                if cams is not None:
                    obs.update(images)
                if writer is not None:
                    writer.write(_side_by_side(images))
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
                inst.task.step_metrics(model, data)
                held.update(float(np.linalg.norm(f.tcp_velocity())), f.dt)
            progress.update(data)
            if inst.task.success(model, data):
                success = True
                break
    finally:
        for closable in (film, writer):
            if closable is not None:
                closable.close()
    inst.task.finish(model, data)
    metrics = inst.task.metrics()
    cause = failure_cause(success, progress, metrics)
    out: dict[str, Any] = {"seed": seed, "success": success, "failure": cause, "ticks": ticks,
                           "time_s": ticks / policy.rate_hz,
                           "metrics": {k: v for k, v in metrics.items()
                                       if isinstance(v, bool | int | float | str)}}
    if video:
        out["video"] = str(video)
    return out


def summarise(results: list[dict[str, Any]]) -> dict[str, Any]:
    """Success with its Wilson interval, failure causes, and the paper's partial success:
    "lifted, not placed" among the failed episodes (Wilson over the failures)."""
    n = len(results)
    wins = sum(bool(r["success"]) for r in results)
    failed = [r for r in results if not r["success"]]
    partial = sum(r["failure"] == PARTIAL for r in failed)
    return {
        "episodes": n, "successes": wins, "success_rate": wins / n if n else None,
        "success": wilson(wins, n).to_dict(),
        "failures": dict(Counter(str(r["failure"]) for r in failed).most_common()),
        "partial_successes": partial,
        "partial_rate": partial / len(failed) if failed else None,
        "partial": wilson(partial, len(failed)).to_dict(),
    }


def evaluate_policy(policy: Controller, task: str = "lift", episodes: int = 10,
                    robot: str = "panda", seed: int = EVAL_SEED, horizon_s: float = 8.0,
                    videos: str | Path | None = None, n_videos: int = 3,
                    progress: bool = True, label: str = "eval", threads: int | None = 1
                    ) -> dict[str, Any]:
    """`episodes` rollouts on task seeds seed, seed+1, …; videos of the first `n_videos`.

    `threads`: torch's thread count during the rollouts (one query of batch 1 per tick).
    """
    if episodes < 1:
        raise InputError(f"episodes must be >= 1, got {episodes}")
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
    return {
        "task": task, "robot": robot, "seeds": [seed, seed + episodes - 1],
        **summarise(results), "horizon_s": horizon_s,
        "videos": sorted(r["video"] for r in results if "video" in r),
        "wall_seconds": time.perf_counter() - started, "per_episode": results,
    }


def evaluate(ckpt: str | Path, episodes: int = 10, task: str | None = None,
             robot: str | None = None, seed: int = EVAL_SEED, horizon_s: float | None = None,
             videos: str | Path | None = "auto", n_videos: int = 3,
             progress: bool = True, threads: int | None = 1) -> dict[str, Any]:
    """Roll the checkpoint's policy out on the task and robot of its dataset.

    A `task` or `robot` other than the training ones is refused. The horizon defaults to
    twice the longest demonstration; `videos="auto"` writes the first `n_videos` rollouts
    (both cameras) to `<ckpt>_videos/`, None writes none.
    """
    if episodes < 1:
        raise InputError(f"episodes must be at least 1, got {episodes}")
    if horizon_s is not None and not (math.isfinite(horizon_s) and horizon_s > 0):
        raise InputError(f"the horizon must be a number of seconds above 0, got {horizon_s}")
    policy = load_policy(ckpt)
    for what, given, trained in (("task", task, policy.task), ("robot", robot, policy.robot)):
        if given is not None and given != trained:
            raise InputError(
                f"{ckpt} was trained on task '{policy.task}' with robot '{policy.robot}' "
                f"(dataset {policy.dataset}), not {what} '{given}'; evaluate it there (leave "
                f"out --{what}) or train on a dataset of {what} '{given}'")
    folder = (Path(ckpt).with_name(f"{Path(ckpt).stem}_videos") if videos == "auto"
              else videos)
    horizon = horizon_s if horizon_s is not None else 2.0 * policy.max_demo_s
    out = evaluate_policy(policy, policy.task, episodes, policy.robot, seed, horizon, folder,
                          n_videos, progress, threads=threads)
    out["ckpt"] = str(ckpt)
    out["train_steps"] = policy.step
    return out
