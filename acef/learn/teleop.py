"""Teleoperated demonstrations: the simulated task operators of `acef.sim.builder` drive
the follower through the leader, the wrist IMU and the trigger, as the paper's people did,
and the episodes are recorded as an acef dataset the policy can train on.

With feedback on the operator follows the "force" strategy (it feels the handle force), with
feedback off the "vision" strategy (it relies on its noisy view of the scene); the trial is
`run_trial`'s, ending at the task's success, when the operator stops, or at `max_seconds`.

Frames are taken every 1/`rate_hz` s of simulated time, after the tick's physics step, with
`Observer.observe` — the function evaluation rollouts read — so training and evaluation see
the same keys. The action is the tick's joint target and trigger closure; the force channels
are `Observer.force_cue` of that target (FK of the command minus the TCP, as in rollouts),
not the loop's own Δee (IK target minus TCP), which a policy commanding joints cannot have.

Every attempt counts towards the collection success rate and time; only successful episodes
are written (the paper trained on its successful demonstrations).
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from acef.errors import InputError
from acef.feedback.spring import FeedbackConfig
from acef.learn.scripted import demo_features
from acef.learn.sim import Cameras, Observer
from acef.record.hdf5 import DatasetWriter
from acef.record.recorder import SIM_CAMERAS
from acef.record.replay import capture_state
from acef.record.session import sim_env_args
from acef.sim.builder import SimTeleop, TaskOperator, build_sim_teleop
from acef.sim.trial import run_trial
from acef.teleop.loop import TeleopLoop

MAX_SECONDS = 40.0  # simulated cap per attempt, as `acef.experiments.collection`
TASKS = ("lift", "stack", "wipe")  # the tasks with operator behaviours for both strategies


def strategy_for(feedback: bool) -> str:
    """The simulated operator of a feedback arm: "force" with feedback, "vision" without."""
    return "force" if feedback else "vision"


def attempt_seed(seed: int, i: int) -> int:
    """Attempt i's seed, that of `acef.experiments.task_tables.trial_seed` (same instances)."""
    return seed * 1000 + i


class _RecordingLoop:
    """The system's loop, recording a frame every `every` ticks; everything else delegated."""

    def __init__(self, loop: TeleopLoop, observer: Observer, every: int,
                 cameras: Cameras | None):
        self._loop, self._observer, self._every, self._cameras = loop, observer, every, cameras
        self._ticks = 0
        self.frames: list[dict[str, np.ndarray]] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self._loop, name)

    def tick(self) -> Any:
        tick = self._loop.tick()
        self._ticks += 1
        if (self._ticks - 1) % self._every == 0:
            obs = self._observer
            q_target = np.array(tick.q_target, dtype=float)
            frame: dict[str, np.ndarray] = obs.observe()
            frame.update(obs.force_cue(q_target))
            frame.update({
                "action/q_target": q_target,
                "action/gripper": np.array([tick.gripper], dtype=float),
                "ee/target_pos": np.array(tick.ee_target, dtype=float),
                "time": np.array([tick.time]),
                "sim/state": capture_state(obs.model, obs.data),
            })
            if self._cameras is not None:
                frame.update(self._cameras.render(obs.data))
            self.frames.append(frame)
        return tick


def record_trial(system: SimTeleop, max_seconds: float = MAX_SECONDS, rate_hz: float = 20.0,
                 image_size: tuple[int, int] | None = None
                 ) -> tuple[dict[str, Any], list[dict[str, np.ndarray]]]:
    """`run_trial` on `system`, recording its frames at `rate_hz`; (metrics, frames)."""
    observer = Observer(system.follower)
    every = max(1, round(1.0 / (rate_hz * system.loop.dt)))
    cameras = Cameras(system.follower.model, image_size) if image_size else None
    recording = _RecordingLoop(system.loop, observer, every, cameras)
    try:
        metrics = run_trial(replace(system, loop=recording), max_seconds)  # type: ignore[arg-type]
    finally:
        if cameras is not None:
            cameras.close()
    return metrics, recording.frames


def teleop_demos(
    task: str,
    n: int,
    out_dir: str | Path,
    feedback: bool = True,
    seed: int = 0,
    robot: str = "panda",
    rate_hz: float = 20.0,
    max_seconds: float = MAX_SECONDS,
    image_size: tuple[int, int] | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """`n` teleoperated attempts at `task`; the successful ones written to `out_dir`.

    Attempt i uses seed `attempt_seed(seed, i)` for `build_sim_teleop` (task instance and
    operator noise). Returns the attempts, successes (`demos`), `success_rate`, the simulated
    durations of all attempts (`times_s`) and of the successful ones (`demo_times_s`), and
    `path` (None when nothing succeeded: no dataset is written). Images (both cameras) only
    with `image_size`, which needs MUJOCO_GL set.
    """
    if n < 1:
        raise InputError(f"n must be >= 1, got {n}")
    started = time.perf_counter()
    strategy = strategy_for(feedback)
    label = f"teleop {task} ({strategy}, {'feedback' if feedback else 'no feedback'})"
    writer: DatasetWriter | None = None
    times, demo_times, seeds, frames = [], [], [], 0
    try:
        for i in range(n):
            trial = attempt_seed(seed, i)
            system = build_sim_teleop(robot, TaskOperator(strategy), task,
                                      feedback=FeedbackConfig(enabled=feedback), seed=trial,
                                      portable=True)
            metrics, episode = record_trial(system, max_seconds, rate_hz, image_size)
            times.append(float(metrics["time_s"]))
            if metrics["success"]:
                follower = system.follower
                if writer is None:
                    env_args = sim_env_args(follower.spec, task, rate_hz, image_size or (0, 0),
                                            SIM_CAMERAS if image_size else {}, follower.dt)
                    writer = DatasetWriter(out_dir, env_args, system.model_xml,
                                           demo_features(Observer(follower), image_size))
                writer.begin_episode({"robot": robot, "task": task, "seed": trial,
                                      "feedback": feedback, "operator": f"simulated/{strategy}"},
                                     model_xml=system.model_xml)
                for frame in episode:
                    writer.add_frame(frame)
                writer.end_episode(True, {"task_metrics": _scalars(metrics)})
                seeds.append(trial)
                demo_times.append(float(metrics["time_s"]))
                frames += len(episode)
            if progress:
                print(f"{label}: {i + 1}/{n} attempts, {len(seeds)} successes, "
                      f"{time.perf_counter() - started:.1f} s", file=sys.stderr, flush=True)
    finally:
        if writer is not None:
            writer.close()
    return {"path": str(out_dir) if seeds else None, "task": task, "feedback": feedback,
            "strategy": strategy, "attempts": n, "demos": len(seeds),
            "success_rate": len(seeds) / n, "times_s": times, "demo_times_s": demo_times,
            "frames": frames, "seeds": seeds, "wall_seconds": time.perf_counter() - started}


def _scalars(metrics: dict[str, Any]) -> dict[str, Any]:
    """The trial's numeric and boolean metrics (the operator's notes are left out)."""
    return {k: (v.item() if isinstance(v, np.generic) else v) for k, v in metrics.items()
            if isinstance(v, bool | int | float | str | np.generic)}
