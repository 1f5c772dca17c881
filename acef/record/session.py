"""Recording sessions: the teleop loop ticking with a `Recorder` attached, and `record_sim`.

`RecordingSession.tick()` is `TeleopLoop.tick()` plus, while an episode is open and every
1/rate_hz s of sim time, one numeric frame handed to the recorder (images are rendered by its
process). Episodes are opened and closed by the caller: `record_sim` for simulated operators
(by default one that solves the task through the leader, the IMU and the trigger, as a
person would), or `run_with_signals` for a person at the leader arm:

    SIGUSR1   start an episode / stop it and commit it (success: the task's verdict when
              recording a task, else True)
    SIGUSR2   discard the open episode
    SIGINT, SIGTERM   stop the session (an open episode is discarded, committed ones are kept)

e.g. `kill -USR1 <pid>` from a foot pedal script or another terminal. The handlers only queue
the request; the loop applies it between ticks, so a signal never interrupts a frame.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import time
from collections import Counter, deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import mujoco
import numpy as np

from acef.assembly.builder import (
    Plan,
    RobotWaypoints,
    ScriptedPlan,
    SimTeleop,
    TaskOperator,
    build_sim_teleop,
)
from acef.assembly.cue import touch_clearance
from acef.assembly.demo import NOMINAL_SECONDS, demo_plan
from acef.assembly.outcome import Progress, failure_cause
from acef.assembly.trial import run_trial
from acef.errors import InputError
from acef.feedback.modes import Cue
from acef.feedback.spring import FeedbackConfig, VirtualSpring
from acef.metrics.intervals import wilson
from acef.operator.strategies import SENSES, STRATEGIES
from acef.record.observation import Observer
from acef.record.recorder import SIM_CAMERAS, OnFull, RateGate, Recorder
from acef.record.replay import capture_state, state_size
from acef.record.schema import RENDERED_FORCE, STATE_KEY, Features, frame_features
from acef.robots.registry import get_spec
from acef.robots.scene import TableLayout, build_scene, portable_scene_xml
from acef.robots.spec import RobotSpec
from acef.sim.contact import FingerForces
from acef.sim.follower import SimFollower, substeps_for
from acef.sim.tasks import TaskBase, make_task
from acef.teleop.interfaces import OrientationSource
from acef.teleop.loop import TeleopLoop, Tick
from acef.view.web import LOOPBACK

# A task from the task suite may carry a plan for the scripted operator under this name:
# `operator_plan(home, table, rng) -> RobotWaypoints` (robot frame, as `demo_plan`'s plan).
# Tasks without one are recorded with the seeded demo plan.
TASK_PLAN_ATTR = "operator_plan"
OPERATORS = (*SENSES, "script")  # a task operator's senses, or the scripted plan
MAX_SECONDS = 40.0  # simulated cap on a task operator's episode (as the collection experiment)


class LatchedImu:
    """Passes the loop's IMU through and keeps the last reading, for `imu/quat`.

    Reading the IMU a second time would not give the value the loop used (and would consume
    the simulated IMU's noise stream, changing the run).
    """

    def __init__(self, source: OrientationSource):
        self.source = source
        self.last = np.array([1.0, 0.0, 0.0, 0.0])

    def orientation(self) -> np.ndarray:
        self.last = self.source.orientation()
        return self.last


def hand_features(spec: RobotSpec) -> dict[str, tuple[str, ...]]:
    """`frame_features`' hand arguments for `spec` (none without a dexterous hand)."""
    if spec.hand is None:
        return {}
    return {"hand_joints": spec.hand.joints, "fingers": tuple(spec.hand.fingers)}


def sim_features(follower: SimFollower, cameras: Mapping[str, str],
                 image_size: tuple[int, int]) -> Features:
    """The schema of `SimFrames` for this follower's scene (its gripper, hand and objects)."""
    observer = Observer(follower)
    spec = follower.spec
    return frame_features(len(spec.arm_joints), state_size(follower.model), tuple(cameras),
                          image_size, joint_names=spec.arm_joints,
                          gripper=observer.gripper_size, objects=observer.object_names,
                          **hand_features(spec))


class SimFrames:
    """The numeric frame of a tick: the loop's values plus the follower's state.

    The follower's keys (`robot/*`, `ee/*`, `privileged/object_pose`, `force/tracking_*`,
    `force/contact_estimate`) are `Observer`'s, the functions policy rollouts read, and like
    `sim/state` describe the instant after the tick's physics step, the state that is stored
    and rendered. (`Tick.ee` is read before the step integrates, one physics step earlier: it
    is what Δee was computed from.) The contact estimate is the one the tick's cue read, and
    `force/rendered` what the cue made of it (or of Δee, in paper mode) at the leader's tip.
    `episode_attrs` says which cue ran and where the estimate came from.
    """

    def __init__(self, follower: SimFollower, imu: LatchedImu,
                 cue: Cue | None = None, with_state: bool = True):
        self.follower = follower
        self.imu = imu
        self.spring = cue if isinstance(cue, VirtualSpring) else None
        self.with_state = with_state
        self.observer = Observer(follower)
        self._last_target: np.ndarray | None = None
        self._feedback = cue.config if cue is not None else FeedbackConfig()
        self._cue_mode = cue.config.mode if cue is not None else None
        hand = follower.spec.hand
        self.fingers = FingerForces(follower.model, hand) if hand is not None else None

    def reset(self) -> None:
        """A new episode: its first tracking cue is that of holding still (zero)."""
        self._last_target = None

    def episode_attrs(self) -> dict[str, str]:
        """What every episode records of the cue: its mode (`cue`, when a cue ran) and the
        source of the contact estimate (`contact_source`)."""
        attrs = {"contact_source": self.follower.contact_source}
        if self._cue_mode is not None:
            attrs["cue"] = self._cue_mode
        return attrs

    def __call__(self, tick: Tick) -> dict[str, np.ndarray]:
        fb = tick.feedback
        frame = self.observer.observe()
        q_target = np.array(tick.q_target, dtype=float)
        # the cue of the previous frame's command, as a policy at this rate holds its last
        # action: this frame's own target (the action to be learnt) must not leak into it
        held = frame["robot/qpos"] if self._last_target is None else self._last_target
        # the factor's speed as the paper's spring holds it (otherwise: the TCP's)
        speed = (self.spring.held_speed if self.spring is not None
                 else float(np.linalg.norm(self.follower.tcp_velocity())))
        frame.update(self.observer.tracking_cue(held, speed, self._feedback))
        self._last_target = q_target
        frame.update({
            "action/q_target": q_target,
            "action/gripper": np.array([tick.gripper], dtype=float),
            "ee/target_pos": np.array(tick.ee_target, dtype=float),
            "ee/target_quat": np.array(tick.ee_quat_target, dtype=float),
            "force/delta_ee": np.array(fb.delta_ee, dtype=float),
            "force/factor": np.array([fb.factor], dtype=float),
            "force/leader_torque": np.array(tick.leader_torque, dtype=float),
            "force/virtual_target": np.array(fb.virtual_target, dtype=float),
            RENDERED_FORCE: np.array(fb.force, dtype=float),
            "leader/q": np.array(tick.leader_q, dtype=float),
            "imu/quat": np.array(self.imu.last, dtype=float),
            "time": np.array([tick.time]),
        })
        f = self.follower
        if self.fingers is not None:
            assert f.hand_map is not None
            frame["robot/hand_qpos"] = f.hand_q
            frame["action/hand"] = (np.array(tick.hand, dtype=float) if tick.hand is not None
                                    else f.hand_map.closure(tick.gripper))
            frame["force/fingers"] = self.fingers.read(f.data)
        if self.with_state:
            frame[STATE_KEY] = capture_state(self.follower.model, self.follower.data)
        return frame


class TaskJudge:
    """A task graded while a person records it: its objects redrawn before every episode
    (seeded by the episode number), its metrics stepped every tick, success and failure cause
    read when the person ends the episode."""

    def __init__(self, task: TaskBase, follower: SimFollower, seed: int = 0):
        self.task, self.follower, self.seed = task, follower, seed
        self.progress = Progress(task, follower.model)
        self._t0 = 0.0

    def reset(self, episode: int) -> None:
        """Redraw the scene for episode `episode` (between episodes)."""
        f = self.follower
        self.task.reset(f.model, f.data, np.random.default_rng([self.seed, episode]))

    def begin(self) -> None:
        self.progress = Progress(self.task, self.follower.model)
        self._t0 = float(self.follower.data.time)

    def step(self) -> None:
        self.task.step_metrics(self.follower.model, self.follower.data)
        self.progress.update(self.follower.data)

    def outcome(self) -> tuple[bool, dict[str, Any]]:
        model, data = self.follower.model, self.follower.data
        self.task.finish(model, data)
        metrics = self.task.metrics()
        success = bool(self.task.success(model, data))
        cause = failure_cause(success, self.progress, metrics, "operator stopped")
        return success, {"task_metrics": _scalars(metrics), "failure": cause or "",
                         "time_s": float(data.time) - self._t0}


class RecordingSession:
    """Ticks a loop; while an episode is open, every 1/rate_hz s of sim time one frame is
    built by `frames` and queued on `recorder`. `on_frame` (optional) sees each queued frame,
    e.g. for a live plot; `judge` (optional) grades a task every tick. The loop's telemetry
    covers its ticks; the recorder's own time per frame is in `recorder.stats`.
    """

    def __init__(
        self,
        loop: TeleopLoop,
        frames: Callable[[Tick], dict[str, np.ndarray]],
        recorder: Recorder,
        rate_hz: float = 20.0,
        on_frame: Callable[[dict[str, np.ndarray]], None] | None = None,
        judge: TaskJudge | None = None,
    ):
        self.loop = loop
        self.frames = frames
        self.recorder = recorder
        self.gate = RateGate(rate_hz)
        self.on_frame = on_frame
        self.judge = judge

    @property
    def recording(self) -> bool:
        return self.recorder.recording

    def begin_episode(self, attrs: Mapping[str, Any] | None = None,
                      model_xml: str | None = None) -> None:
        self.gate.reset()
        if isinstance(self.frames, SimFrames):
            self.frames.reset()
            attrs = {**self.frames.episode_attrs(), **(attrs or {})}
        self.recorder.begin_episode(attrs, model_xml)

    def end_episode(self, success: bool, extra_attrs: Mapping[str, Any] | None = None) -> None:
        self.recorder.end_episode(success, extra_attrs)

    def discard_episode(self) -> None:
        self.recorder.discard_episode()

    def tick(self) -> Tick:
        tick = self.loop.tick()
        if self.judge is not None:
            self.judge.step()
        if self.recorder.recording and self.gate.due(tick.time):
            frame = self.frames(tick)
            if self.recorder.add(frame) and self.on_frame is not None:
                self.on_frame(frame)
        return tick


class EpisodeSignals:
    """SIGUSR1 = start/stop episode, SIGUSR2 = discard, SIGINT/SIGTERM = stop the session.

    Handlers only append to a queue (signal-safe); `pop` hands the requests to the loop.
    Install from the main thread (a Python rule for signal handlers).
    """

    EVENTS: ClassVar[dict[int, str]] = {signal.SIGUSR1: "toggle", signal.SIGUSR2: "discard",
              signal.SIGINT: "stop", signal.SIGTERM: "stop"}

    def __init__(self) -> None:
        self._pending: deque[str] = deque()
        self._previous: dict[int, Any] = {}

    def _handle(self, signum: int, _frame: object) -> None:
        self._pending.append(self.EVENTS[signal.Signals(signum)])

    def __enter__(self) -> EpisodeSignals:
        for signum in self.EVENTS:
            self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()

    def pop(self) -> list[str]:
        events = []
        while self._pending:
            events.append(self._pending.popleft())
        return events


def run_with_signals(
    session: RecordingSession,
    episode_attrs: Callable[[int], Mapping[str, Any]],
    on_event: Callable[[str, Any], None] | None = None,
    max_ticks: int | None = None,
    controls: Sequence[Any] = (),
    on_tick: Callable[[Tick], None] | None = None,
    before_begin: Callable[[], None] | None = None,
) -> list[Any]:
    """Tick until SIGINT/SIGTERM, a "stop" request (or `max_ticks`), with episodes under the
    control of signals and of `controls` (each with `pop() -> list[str]` of
    `acef.inputs.events` names: a keyboard, a SpaceMouse, the leader's trigger).

    `episode_attrs(k)` gives the attributes of the k-th episode started; `before_begin()`
    (optional) runs before each start, e.g. to put the scene back. With a `judge` on the
    session the task's objects are redrawn before each start, and an episode stopped by
    "toggle" takes the task's success and failure cause; a person's own verdict ("success",
    "failure") is kept as given, with the task's cause when the task failed too.
    `on_event(name, x)` is told "ready" (None) once the handlers are installed (a signal sent
    earlier kills the process: SIGUSR1's default action), then "begin" (k), "end" (k, saved a
    success), "failure" (k, saved a failure), "discard" (k) and "committed" (`EpisodeResult`)
    as they happen. `on_tick` sees every tick (a live view). Returns every `EpisodeResult`
    (the recorder is closed on the way out).
    """
    notify = on_event or (lambda name, value: None)
    judge = session.judge
    results, started, ticks = [], 0, 0
    try:
        with EpisodeSignals() as signals:
            notify("ready", None)  # the handlers are in place: signals may be sent
            while max_ticks is None or ticks < max_ticks:
                events = signals.pop() + [e for source in controls for e in source.pop()]
                if "stop" in events:
                    break
                for event in events:
                    if event in ("toggle", "start") and not session.recording:
                        if before_begin is not None:
                            before_begin()
                        if judge is not None:
                            judge.reset(started)
                        session.begin_episode(episode_attrs(started))
                        if judge is not None:
                            judge.begin()
                        notify("begin", started)
                        started += 1
                    elif event in ("toggle", "success", "failure") and session.recording:
                        success = event != "failure"
                        extra = {} if success else {"failure": "operator said failure"}
                        if judge is not None:
                            verdict, extra = judge.outcome()
                            success = verdict if event == "toggle" else success
                            if not success and not extra["failure"]:
                                extra["failure"] = "operator said failure"
                            if success:
                                extra["failure"] = ""
                        session.end_episode(success, extra)
                        notify("end" if success else "failure", started - 1)
                    elif event == "discard" and session.recording:
                        session.discard_episode()
                        notify("discard", started - 1)
                tick = session.tick()
                if on_tick is not None:
                    on_tick(tick)
                ticks += 1
                if ticks % 100 == 0:
                    for result in session.recorder.poll():
                        results.append(result)
                        notify("committed", result)
    finally:
        session.loop.stop()
        for result in session.recorder.close():
            results.append(result)
            notify("committed", result)
    return results


def _viewed(on_event: Callable[[str, Any], None] | None, live: Any
            ) -> Callable[[str, Any], None] | None:
    """`on_event`, keeping the view's recording state and episode count up to date."""
    if live is None:
        return on_event
    saved = [0]

    def notify(name: str, value: Any) -> None:
        if name in ("begin", "end", "failure", "discard"):
            saved[0] += name in ("end", "failure")
            live.recording, live.episodes = name == "begin", saved[0]
            live.set_status(message=f"episode {value}: {name}")
        if on_event is not None:
            on_event(name, value)

    return notify


def varied_plan(rng: np.random.Generator, clearance: float = 0.0) -> Plan:
    """The demo plan (depths from the surface `clearance` above the table top) with this
    episode's variation: where it touches down (±3 cm in x and y), how deep it presses
    (±3 mm), which way it drags and its pace (±10%)."""
    base = demo_plan(NOMINAL_SECONDS, clearance)
    shift = np.array([*rng.uniform(-0.03, 0.03, 2), rng.uniform(-0.003, 0.003)])
    flip = np.array([1.0, rng.choice([-1.0, 1.0]), 1.0])
    pace = rng.uniform(0.9, 1.1)

    def plan(home: np.ndarray, table: float) -> RobotWaypoints:
        return [(duration * pace,
                 point if label in ("rest", "home") else home + flip * (point - home) + shift,
                 label, grip)
                for duration, point, label, grip in base(home, table)]

    return plan


def resolve_operator(task: str | None, operator: str | None) -> str:
    """The operator a recording uses: `operator` if it can do `task`; by default the task's
    simulated operator with touch and sight ("force"), and the scripted plan for free space
    or a task no simulated operator knows."""
    if operator is not None and operator not in OPERATORS:
        raise InputError(f"unknown operator '{operator}'; valid: {', '.join(OPERATORS)}")
    known = task is not None and task in STRATEGIES
    if operator is None:
        return "force" if known else "script"
    if operator != "script" and not known:
        where = f"task '{task}'" if task is not None else "the free-space demo (no --task)"
        raise InputError(f"no simulated operator solves {where}; record it with "
                         f"--operator script, or pick a task of: {', '.join(STRATEGIES)}")
    return operator


@dataclass
class EpisodeSystem:
    """One episode's simulation: the wired system, the model text it runs, its task, how long
    it may run (s) and who operates it."""

    system: SimTeleop
    model_xml: str
    task: TaskBase | None
    duration: float
    operator: str


def episode_system(
    spec: RobotSpec,
    feedback: FeedbackConfig,
    seed: int,
    task: str | None = None,
    max_seconds: float | None = None,
    operator: str | None = None,
    hand_input: str = "trigger",
) -> EpisodeSystem:
    """Build episode `seed`'s system, deterministically (the same seed gives the same run).

    A task operator runs until it is done or `max_seconds` (default `MAX_SECONDS`); the
    scripted plan lasts its plan, cut at `max_seconds` if shorter.

    The follower simulates the model compiled from `portable_scene_xml`, the text that is
    stored, so replays from the dataset are exact.
    """
    who = resolve_operator(task, operator)
    task_obj = make_task(task) if task is not None else None
    if who == "script":
        rng = np.random.default_rng(seed)
        task_plan = getattr(task_obj, TASK_PLAN_ATTR, None)
        plan = varied_plan(rng, touch_clearance(spec)) if task_plan is None else (
            lambda home, table: task_plan(home, table, rng))
        system = build_sim_teleop(spec, ScriptedPlan(plan), task_obj, feedback=feedback,
                                  seed=seed, portable=True, hand_input=hand_input)
        duration = float(system.duration or 0.0)
        if max_seconds is not None:
            duration = min(duration, max_seconds)
    else:
        system = build_sim_teleop(spec, TaskOperator(who), task_obj, feedback=feedback,
                                  seed=seed, portable=True, hand_input=hand_input)
        duration = MAX_SECONDS if max_seconds is None else max_seconds
    system.loop.imu = LatchedImu(system.loop.imu)
    assert system.model_xml is not None
    return EpisodeSystem(system, system.model_xml, task_obj, duration, who)


def run_episode(ep: EpisodeSystem, session: RecordingSession) -> dict[str, Any]:
    """Run one recorded episode to its end; its outcome: success, failure cause (empty for a
    success), simulated time, whether it timed out, and the task's metrics."""
    follower = ep.system.follower
    model, data = follower.model, follower.data
    if ep.task is None:  # free space: nothing to fail
        for _ in range(round(ep.duration / ep.system.loop.dt)):
            session.tick()
        return {"success": True, "failure": "", "time_s": ep.system.loop.sim_time,
                "timed_out": False}
    progress = Progress(ep.task, model)

    def tick() -> Tick:
        out = session.tick()
        progress.update(data)
        return out

    if ep.operator == "script":
        for _ in range(round(ep.duration / ep.system.loop.dt)):
            tick()
            ep.task.step_metrics(model, data)
        ep.task.finish(model, data)
        metrics = ep.task.metrics()
        success = bool(ep.task.success(model, data))
        ending, timed_out = "plan ended", False
    else:  # to the operator's own end, as a person stops when done: a demonstration that
        # ended at the first instant of success would teach a policy to stop at the threshold
        metrics = run_trial(ep.system, ep.duration, stop_on_success=False, tick=tick)
        success, timed_out = bool(metrics["success"]), bool(metrics["timed_out"])
        ending = ("timed out" if timed_out else "ended by the task" if ep.task.failure
                  else "operator stopped")
        metrics = {**metrics, "failure": ep.task.failure}  # the task's own cause, not the trial's
    cause = failure_cause(success, progress, metrics, ending)
    return {"success": success, "failure": cause or "", "time_s": float(metrics["time_s"]),
            "timed_out": timed_out, "phase": str(getattr(ep.system.operator, "label", "")),
            "task_metrics": _scalars(metrics)}


def _scalars(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """The numbers, flags and words of a trial's metrics (nested notes and telemetry left
    out): what an HDF5 attribute holds natively."""
    return {k: (v.item() if isinstance(v, np.generic) else v) for k, v in metrics.items()
            if isinstance(v, bool | int | float | str | np.generic)}


def sim_env_args(spec: RobotSpec, task: str | None, rate_hz: float,
                 image_size: tuple[int, int], cameras: Mapping[str, str], dt: float
                 ) -> dict[str, Any]:
    """robomimic-style `env_args`: what every episode of the dataset shares."""
    return {
        "env_name": task or "demo",
        "type": "acef_sim",
        "env_kwargs": {
            "robot": spec.name, "control_hz": round(1.0 / dt), "record_hz": rate_hz,
            "image_size": list(image_size), "cameras": dict(cameras),
            "robot_base": list(TableLayout().robot_base),
        },
    }


def _progress(done: int, total: int, wins: int, frames: int, started: float,
              label: str) -> None:
    width = 24
    filled = round(width * done / total) if total else width
    line = (f"{label} [{'#' * filled}{'.' * (width - filled)}] {done}/{total} episodes, "
            f"{wins} successful, {frames} frames, {time.perf_counter() - started:.1f} s")
    end = "\n" if done == total or not sys.stderr.isatty() else ""
    print(("\r" if sys.stderr.isatty() else "") + line, end=end, file=sys.stderr, flush=True)


class _Draining:
    """Says what `record` waits for once the episodes are done: the render process, which
    runs ~5× slower than the simulation, working through the frames it was sent (on a
    terminal a line that counts down; otherwise a line every `EVERY_S`)."""

    EVERY_S = 10.0

    def __init__(self) -> None:
        self.started = time.perf_counter()
        self.shown: float | None = None

    def __call__(self, left: int) -> None:
        now = time.perf_counter()
        tty = sys.stderr.isatty()
        if not tty and self.shown is not None and now - self.shown < self.EVERY_S:
            return
        self.shown = now
        print(("\r" if tty else "") + f"rendering the {left} remaining frames… "
              f"({now - self.started:.0f} s)  ", end="" if tty else "\n", file=sys.stderr,
              flush=True)

    def end(self) -> None:
        """Close the counting-down line of a terminal."""
        if self.shown is not None and sys.stderr.isatty():
            print(file=sys.stderr, flush=True)


def record_line(summary: Mapping[str, Any], floor: Mapping[str, Any] | None = None) -> str:
    """`record_sim`'s summary in one line: what was written, successes, dropped frames and
    the loop's missed deadlines (beside the machine's stall floor `floor`, a
    `StallFloor.figure`, where one was measured)."""
    rate, loop = summary["success_rate"], summary["loop"]
    misses = f"{loop['deadline_misses']} of {loop['ticks']} ticks missed their deadline"
    if floor is not None:
        low, high = floor["floor_ci95"]
        misses += (f" ({'beyond' if floor['beyond_floor'] else 'within'} the machine's "
                   f"stall floor of {floor['floor']:.0f}, 95 % {low:.0f}-{high:.0f})")
    return (f"recorded {summary['episodes']} episodes ({summary['frames']} frames, "
            f"{summary['dropped_frames']} dropped) to {summary['path']}: "
            f"{summary['successes']} of {len(summary['outcomes'])} successful "
            f"({100 * rate['estimate']:.0f} %); {misses}; "
            f"{summary['wall_seconds']:.0f} s (--verbose: details)")


def record_sim(
    robot: str,
    task: str | None,
    episodes: int,
    out_dir: str | Path,
    feedback: bool = True,
    velocity_term: str = "v2",
    rate_hz: float = 20.0,
    image_size: tuple[int, int] = (128, 128),
    seed: int = 0,
    progress: bool = True,
    max_seconds: float | None = None,
    cameras: Mapping[str, str] = SIM_CAMERAS,
    on_full: OnFull = "block",
    operator: str | None = None,
    successes: int | None = None,
    hand_input: str = "trigger",
    cue: str = FeedbackConfig.mode,
) -> dict[str, Any]:
    """Record `episodes` simulated teleoperation episodes into the dataset at `out_dir`.

    `hand_input="glove"` drives a dexterous hand from the simulated person's glove; `cue` is
    the cue mode (`FeedbackConfig.mode`), stored with each episode.

    `operator`: "force" (the task's simulated operator, with touch and sight; the default for
    a task that has one), "vision" (sight only) or "script" (the seeded demo plan, or the
    task's `operator_plan`; the default for free space). A task operator's episode ends when
    the operator is done (and the scene has settled) or at `max_seconds` (default 40 s
    simulated), and succeeds if the task is achieved then.
    Episode k runs seed `seed + k` (the task's instance, the operator's person and noise).
    Every attempt is committed, with robot, task, seed, feedback, velocity_term, operator,
    success and the failure cause (`acef.assembly.outcome`); training keeps the successful ones.
    With `successes` recording stops once that many episodes succeeded (`episodes` caps the
    attempts). `on_full="block"` makes the (non-real-time) simulation wait for the renderer
    rather than drop frames. Appends when `out_dir` already holds a dataset of the same
    env_args.
    """
    if episodes < 1:
        raise InputError(f"episodes must be >= 1, got {episodes}")
    if successes is not None and not 1 <= successes <= episodes:
        raise InputError(f"successes must be between 1 and --episodes ({episodes}), "
                         f"got {successes}")
    spec = get_spec(robot)
    who = resolve_operator(task, operator)
    config = FeedbackConfig(enabled=feedback, mode=cue, velocity_term=velocity_term)
    started = time.perf_counter()
    first = episode_system(spec, config, seed, task, max_seconds, who, hand_input)
    features = sim_features(first.system.follower, cameras, image_size)
    env_args = sim_env_args(spec, task, rate_hz, image_size, cameras, first.system.loop.dt)
    results, ticks, loops, outcomes, sim_seconds = [], [], [], [], 0.0
    label = f"record {spec.name} {task or 'demo'} ({who})"
    with Recorder(out_dir, first.model_xml, features, env_args, cameras=cameras,
                  on_full=on_full) as recorder:
        for k in range(episodes):
            ep = first if k == 0 else episode_system(spec, config, seed + k, task,
                                                     max_seconds, who, hand_input)
            session = RecordingSession(
                ep.system.loop, SimFrames(ep.system.follower, ep.system.loop.imu,
                                           ep.system.loop.cue), recorder, rate_hz)
            session.begin_episode({"robot": spec.name, "task": task or "demo",
                                   "seed": seed + k, "feedback": feedback,
                                   "velocity_term": velocity_term, "operator": who,
                                   "hand_input": hand_input}, ep.model_xml)
            outcome = run_episode(ep, session)
            success = outcome.pop("success")
            session.end_episode(success, outcome)
            ep.system.close()
            outcomes.append({"seed": seed + k, "success": success, **outcome})
            ticks.append(ep.system.loop.times.tick_times())
            loops.append(ep.system.loop.telemetry())
            sim_seconds += ep.system.loop.sim_time
            results.extend(recorder.poll())
            wins = sum(o["success"] for o in outcomes)
            if progress:
                _progress(k + 1, episodes, wins, recorder.stats.frames_sent, started, label)
            if successes is not None and wins >= successes:
                break
        draining = _Draining() if progress else None
        results.extend(recorder.close(waiting=draining))
        if draining is not None:
            draining.end()
    failed = [r.error for r in results if r.error]
    if failed:
        raise RuntimeError(f"{len(failed)} episode(s) failed to record:\n{failed[0]}")
    committed = [r for r in results if r.number is not None]
    tick_s = np.concatenate(ticks)
    stats = recorder.stats
    add_s = np.asarray(stats.add_seconds) if stats.add_seconds else np.zeros(1)
    wins = sum(o["success"] for o in outcomes)
    return {
        "path": str(Path(out_dir)),
        "operator": who,
        "episodes": len(committed),
        "demos": [r.number for r in committed],
        "frames": sum(r.frames for r in committed),
        "successes": wins,
        "success_rate": wilson(wins, len(outcomes)).to_dict(),
        "failures": dict(Counter(o["failure"] for o in outcomes if not o["success"])),
        "outcomes": outcomes,
        "dropped_frames": stats.frames_dropped,
        "sim_seconds": sim_seconds,
        "wall_seconds": time.perf_counter() - started,
        "tick_us_median": float(np.median(tick_s) * 1e6),
        "tick_us_p99": float(np.percentile(tick_s, 99) * 1e6),
        "loop": {
            "ticks": sum(t["ticks"] for t in loops),
            "deadline_misses": sum(t["deadline_misses"] for t in loops),
            "worst_lateness_us": max(t["worst_lateness_us"] for t in loops),
            "late_wakeups": sum(t["late_wakeups"] for t in loops),
            "ik_no_solution_ticks": sum(t["ik_no_solution_ticks"] for t in loops),
            "rate_hz": loops[0]["rate_hz"],
        },
        "record_add_us_median": float(np.median(add_s) * 1e6),
        "record_add_us_p99": float(np.percentile(add_s, 99) * 1e6),
        "render": stats.render,
    }


def record_hardware(
    robot: str,
    leader_port: str,
    out_dir: str | Path,
    imu_port: str = "sim",
    imu_kind: str | None = None,
    calibration: str | None = None,
    feedback: bool = True,
    velocity_term: str = "v2",
    rate_hz: float = 20.0,
    image_size: tuple[int, int] = (128, 128),
    loop_hz: float = 500.0,
    on_event: Callable[[str, Any], None] | None = None,
    max_ticks: int | None = None,
    cameras: Mapping[str, str] = SIM_CAMERAS,
    accept_slow_usb: bool = False,
    trigger_id: int | None = None,
    view: str = "auto",
    view_host: str = LOOPBACK,
    view_port: int = 0,
    task: str | None = None,
    seed: int = 0,
    cue: str = FeedbackConfig.mode,
) -> list[Any]:
    """Record a person teleoperating the simulated robot through the real leader and IMU
    (`cue`: the cue mode, stored with each episode).

    Episodes are under signal control (SIGUSR1 start/stop, SIGUSR2 discard, Ctrl-C ends; see
    `run_with_signals`), the episode keys when standard input is a terminal (Enter, y, n, x,
    q: `acef.inputs.keyboard`) and, with `trigger_id`, a double squeeze of the trigger
    (`acef.inputs.trigger`). With `task` its objects are in the scene, redrawn before each
    episode (seed `seed`, episode k), and each episode carries the task's success and failure
    cause (`TaskJudge`). The frames hold the keys a simulated recording holds. The recorder
    drops frames rather than ever stalling the real-time loop; the count is stored with each
    episode.
    """
    from acef.inputs.keyboard import EPISODE_HELP, EpisodeKeys
    from acef.inputs.trigger import DoubleSqueeze
    from acef.teleop.session import open_hardware_session
    from acef.view import Status, open_view

    spec = get_spec(robot)
    config = FeedbackConfig(enabled=feedback, mode=cue, velocity_term=velocity_term)
    task_obj = make_task(task) if task is not None else None
    layout = task_obj.layout if task_obj is not None else TableLayout()  # Wipe's is higher
    scene = build_scene(spec, layout)
    if task_obj is not None:
        task_obj.build(scene, np.random.default_rng(seed))
    xml = portable_scene_xml(spec, scene)
    follower = SimFollower(spec, layout, scene=mujoco.MjSpec.from_string(xml),
                           substeps=substeps_for(loop_hz, layout.timestep))
    with contextlib.ExitStack() as stack:
        hardware = open_hardware_session(
            stack, spec, follower, leader_port, imu_port, imu_kind, calibration, config,
            trigger_id=trigger_id, accept_slow_usb=accept_slow_usb,
        )
        loop = hardware.loop
        loop.imu = LatchedImu(loop.imu)
        controls: list[Any] = []
        if sys.stdin.isatty():
            keys = EpisodeKeys()
            stack.callback(keys.close)
            controls.append(keys)
        if trigger_id is not None:
            squeeze = DoubleSqueeze(loop.gripper_input)
            loop.gripper_input = squeeze
            controls.append(squeeze)
        features = sim_features(follower, cameras, image_size)
        env_args = sim_env_args(spec, task or "teleop", rate_hz, image_size, cameras, loop.dt)
        recorder = Recorder(out_dir, xml, features, env_args, cameras=cameras, on_full="drop")
        judge = TaskJudge(task_obj, follower, seed) if task_obj is not None else None
        frames = SimFrames(follower, loop.imu, loop.cue)
        session = RecordingSession(loop, frames, recorder, rate_hz, judge=judge)
        attrs = {"robot": spec.name, "task": task or "teleop", "feedback": feedback,
                 "velocity_term": velocity_term, "leader": leader_port, "operator": "person"}
        live = open_view(view, loop, follower, person=True, host=view_host, port=view_port,
                         status=Status(mode=f"acef record: {spec.name} on the leader arm",
                                       controls=EPISODE_HELP + (
                                           " · double squeeze: start / save" if trigger_id
                                           is not None else "")))
        if live is not None:
            stack.callback(live.close)
        hardware.arm()  # last: the recorder's set-up above outlasts the bus watchdog
        return run_with_signals(session, lambda k: {**attrs, "seed": k},
                                _viewed(on_event, live), max_ticks, controls,
                                live and live.publish)
