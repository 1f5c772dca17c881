"""Recording sessions: the teleop loop ticking with a `Recorder` attached, and `record_sim`.

`RecordingSession.tick()` is `TeleopLoop.tick()` plus, while an episode is open and every
1/rate_hz s of sim time, one numeric frame handed to the recorder (images are rendered by its
process). Episodes are opened and closed by the caller: `record_sim` for scripted simulated
operators, or `run_with_signals` for a person at the leader arm:

    SIGUSR1   start an episode / stop it and commit it (success = True)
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
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import mujoco
import numpy as np

from acef.errors import InputError
from acef.feedback.spring import FeedbackConfig
from acef.record.recorder import SIM_CAMERAS, OnFull, RateGate, Recorder
from acef.record.replay import capture_state, state_size
from acef.record.schema import STATE_KEY, frame_features
from acef.robots.registry import get_spec
from acef.robots.scene import TableLayout, build_scene, portable_scene_xml
from acef.robots.spec import RobotSpec
from acef.sim.builder import Plan, RobotWaypoints, ScriptedPlan, SimTeleop, build_sim_teleop
from acef.sim.contact import FingerForces
from acef.sim.demo import NOMINAL_SECONDS, demo_plan
from acef.sim.follower import SimFollower, substeps_for
from acef.sim.tasks import make_task
from acef.teleop.interfaces import OrientationSource
from acef.teleop.loop import TeleopLoop, Tick
from acef.view.web import LOOPBACK

# A task from the task suite may carry a plan for the simulated operator under this name:
# `operator_plan(home, table, rng) -> RobotWaypoints` (robot frame, as `demo_plan`'s plan).
# Tasks without one are recorded with the seeded demo plan.
TASK_PLAN_ATTR = "operator_plan"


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


class SimFrames:
    """The numeric frame of a tick: the loop's values plus the follower's state.

    `robot/*`, `ee/pos`, `ee/quat` and `sim/state` all describe the instant after the tick's
    physics step, the state that is stored and rendered. (`Tick.ee` is read before the step
    integrates, one physics step earlier: it is what Δee was computed from.) The EE pose comes
    from a scratch `MjData`, so the loop's own data is never touched.
    """

    def __init__(self, follower: SimFollower, imu: LatchedImu, with_state: bool = True):
        self.follower = follower
        self.imu = imu
        self.with_state = with_state
        self._scratch = mujoco.MjData(follower.model)
        self._quat = np.empty(4)
        hand = follower.spec.hand
        self.fingers = FingerForces(follower.model, hand) if hand is not None else None

    def __call__(self, tick: Tick) -> dict[str, np.ndarray]:
        f, scratch = self.follower, self._scratch
        model, data = f.model, f.data
        scratch.qpos[:] = data.qpos
        scratch.mocap_pos[:] = data.mocap_pos
        scratch.mocap_quat[:] = data.mocap_quat
        mujoco.mj_kinematics(model, scratch)
        site = f.index.tcp_site
        mujoco.mju_mat2Quat(self._quat, scratch.site_xmat[site])
        fb = tick.feedback
        frame = {
            "robot/qpos": f.q,
            "robot/qvel": f.qd,
            "action/q_target": np.array(tick.q_target, dtype=float),
            "action/gripper": np.array([tick.gripper], dtype=float),
            "ee/target_pos": np.array(tick.ee_target, dtype=float),
            "ee/target_quat": np.array(tick.ee_quat_target, dtype=float),
            "ee/pos": scratch.site_xpos[site] - f.base,
            "ee/quat": self._quat.copy(),
            "force/delta_ee": np.array(fb.delta_ee, dtype=float),
            "force/factor": np.array([fb.factor], dtype=float),
            "force/leader_torque": np.array(tick.leader_torque, dtype=float),
            "force/virtual_target": np.array(fb.virtual_target, dtype=float),
            "leader/q": np.array(tick.leader_q, dtype=float),
            "imu/quat": np.array(self.imu.last, dtype=float),
            "time": np.array([tick.time]),
        }
        if self.fingers is not None:
            assert f.hand_map is not None
            frame["robot/hand_qpos"] = f.hand_q
            frame["action/hand"] = (np.array(tick.hand, dtype=float) if tick.hand is not None
                                    else f.hand_map.closure(tick.gripper))
            frame["force/fingers"] = self.fingers.read(data)
        if self.with_state:
            frame[STATE_KEY] = capture_state(model, data)
        return frame


class RecordingSession:
    """Ticks a loop; while an episode is open, every 1/rate_hz s of sim time one frame is
    built by `frames` and queued on `recorder`. `on_frame` (optional) sees each queued frame,
    e.g. for a live plot. The loop's telemetry covers its ticks; the recorder's own time per
    frame is in `recorder.stats`.
    """

    def __init__(
        self,
        loop: TeleopLoop,
        frames: Callable[[Tick], dict[str, np.ndarray]],
        recorder: Recorder,
        rate_hz: float = 20.0,
        on_frame: Callable[[dict[str, np.ndarray]], None] | None = None,
    ):
        self.loop = loop
        self.frames = frames
        self.recorder = recorder
        self.gate = RateGate(rate_hz)
        self.on_frame = on_frame

    @property
    def recording(self) -> bool:
        return self.recorder.recording

    def begin_episode(self, attrs: Mapping[str, Any] | None = None,
                      model_xml: str | None = None) -> None:
        self.gate.reset()
        self.recorder.begin_episode(attrs, model_xml)

    def end_episode(self, success: bool, extra_attrs: Mapping[str, Any] | None = None) -> None:
        self.recorder.end_episode(success, extra_attrs)

    def discard_episode(self) -> None:
        self.recorder.discard_episode()

    def tick(self) -> Tick:
        tick = self.loop.tick()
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
    (optional) runs before each start, e.g. to put the scene back. `on_event(name, x)` is
    told "ready" (None) once the handlers are installed (a signal sent earlier kills the
    process: SIGUSR1's default action), then "begin" (k), "end" (k, saved a success),
    "failure" (k, saved a failure), "discard" (k) and "committed" (`EpisodeResult`) as they
    happen. `on_tick` sees every tick (a live view). Returns every `EpisodeResult` (the
    recorder is closed on the way out).
    """
    notify = on_event or (lambda name, value: None)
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
                        session.begin_episode(episode_attrs(started))
                        notify("begin", started)
                        started += 1
                    elif event in ("toggle", "success", "failure") and session.recording:
                        session.end_episode(event != "failure")
                        notify("failure" if event == "failure" else "end", started - 1)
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


def varied_plan(rng: np.random.Generator) -> Plan:
    """The demo plan with this episode's variation: where it touches down (±3 cm in x and y),
    how deep it presses (±3 mm), which way it drags and its pace (±10%)."""
    base = demo_plan(NOMINAL_SECONDS)
    shift = np.array([*rng.uniform(-0.03, 0.03, 2), rng.uniform(-0.003, 0.003)])
    flip = np.array([1.0, rng.choice([-1.0, 1.0]), 1.0])
    pace = rng.uniform(0.9, 1.1)

    def plan(home: np.ndarray, table: float) -> RobotWaypoints:
        return [(duration * pace,
                 point if label in ("rest", "home") else home + flip * (point - home) + shift,
                 label, grip)
                for duration, point, label, grip in base(home, table)]

    return plan


@dataclass
class EpisodeSystem:
    """One episode's simulation: the wired system, the model text it runs and its task."""

    system: SimTeleop
    model_xml: str
    task: Any | None
    duration: float


def episode_system(
    spec: RobotSpec,
    feedback: FeedbackConfig,
    seed: int,
    task: str | None = None,
    max_seconds: float | None = None,
    hand_input: str = "trigger",
) -> EpisodeSystem:
    """Build episode `seed`'s system, deterministically (the same seed gives the same run).

    The episode lasts the operator's plan, or `max_seconds` of sim time if that is shorter.

    The follower simulates the model compiled from `portable_scene_xml`, the text that is
    stored, so replays from the dataset are exact.
    """
    rng = np.random.default_rng(seed)
    task_obj = make_task(task) if task is not None else None
    task_plan = getattr(task_obj, TASK_PLAN_ATTR, None)
    plan = varied_plan(rng) if task_plan is None else (
        lambda home, table: task_plan(home, table, rng))
    system = build_sim_teleop(spec, ScriptedPlan(plan), task_obj, feedback=feedback, seed=seed,
                              portable=True, hand_input=hand_input)
    system.loop.imu = LatchedImu(system.loop.imu)
    duration = system.duration
    if max_seconds is not None:
        duration = min(duration, max_seconds)
    return EpisodeSystem(system, system.model_xml, task_obj, duration)


def hand_features(spec: RobotSpec) -> dict[str, tuple[str, ...]]:
    """`frame_features`' hand arguments for `spec` (none without a dexterous hand)."""
    if spec.hand is None:
        return {}
    return {"hand_joints": spec.hand.joints, "fingers": tuple(spec.hand.fingers)}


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


def _progress(done: int, total: int, frames: int, started: float, label: str) -> None:
    width = 24
    filled = round(width * done / total) if total else width
    line = (f"{label} [{'#' * filled}{'.' * (width - filled)}] {done}/{total} episodes, "
            f"{frames} frames, {time.perf_counter() - started:.1f} s")
    end = "\n" if done == total or not sys.stderr.isatty() else ""
    print(("\r" if sys.stderr.isatty() else "") + line, end=end, file=sys.stderr, flush=True)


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
    hand_input: str = "trigger",
) -> dict[str, Any]:
    """Record `episodes` simulated teleoperation episodes into the dataset at `out_dir`.

    `hand_input="glove"` drives a dexterous hand from the simulated person's glove.

    Episode k runs seed `seed + k` (the operator's plan variation, the IMU noise, the task's
    initial conditions) for the plan's duration, cut at `max_seconds` if given. Episodes are
    committed one by one, each with robot, task, seed, feedback, velocity_term and success.
    `on_full="block"` makes the (non-real-time) simulation wait for the renderer rather
    than drop frames. Appends when `out_dir` already holds a dataset of the same env_args.
    """
    if episodes < 1:
        raise InputError(f"episodes must be >= 1, got {episodes}")
    spec = get_spec(robot)
    config = FeedbackConfig(enabled=feedback, velocity_term=velocity_term)
    started = time.perf_counter()
    first = episode_system(spec, config, seed, task, max_seconds, hand_input)
    model = first.system.follower.model
    features = frame_features(len(spec.arm_joints), state_size(model), tuple(cameras),
                              image_size, joint_names=spec.arm_joints, **hand_features(spec))
    env_args = sim_env_args(spec, task, rate_hz, image_size, cameras, first.system.loop.dt)
    results, ticks, loops, sim_seconds = [], [], [], 0.0
    label = f"record {spec.name} {task or 'demo'}"
    with Recorder(out_dir, first.model_xml, features, env_args, cameras=cameras,
                  on_full=on_full) as recorder:
        for k in range(episodes):
            ep = first if k == 0 else episode_system(spec, config, seed + k, task,
                                                     max_seconds, hand_input)
            follower = ep.system.follower
            session = RecordingSession(
                ep.system.loop, SimFrames(follower, ep.system.loop.imu), recorder, rate_hz)
            session.begin_episode({"robot": spec.name, "task": task or "demo",
                                   "seed": seed + k, "feedback": feedback,
                                   "velocity_term": velocity_term, "hand_input": hand_input},
                                  ep.model_xml)
            for _ in range(round(ep.duration / ep.system.loop.dt)):
                session.tick()
                if ep.task is not None:
                    ep.task.step_metrics(follower.model, follower.data)
            if ep.task is not None:
                ep.task.finish(follower.model, follower.data)
            success = (bool(ep.task.success(follower.model, follower.data))
                       if ep.task is not None else True)
            extra = {"task_metrics": ep.task.metrics()} if ep.task is not None else {}
            session.end_episode(success, extra)
            ep.system.close()
            ticks.append(ep.system.loop.times.tick_times())
            loops.append(ep.system.loop.telemetry())
            sim_seconds += ep.system.loop.sim_time
            results.extend(recorder.poll())
            if progress:
                _progress(k + 1, episodes, recorder.stats.frames_sent, started, label)
        results.extend(recorder.close())
    failed = [r.error for r in results if r.error]
    if failed:
        raise RuntimeError(f"{len(failed)} episode(s) failed to record:\n{failed[0]}")
    committed = [r for r in results if r.number is not None]
    tick_s = np.concatenate(ticks)
    stats = recorder.stats
    add_s = np.asarray(stats.add_seconds) if stats.add_seconds else np.zeros(1)
    return {
        "path": str(Path(out_dir)),
        "episodes": len(committed),
        "demos": [r.number for r in committed],
        "frames": sum(r.frames for r in committed),
        "successes": sum(bool(r.success) for r in committed),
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
) -> list[Any]:
    """Record a person teleoperating the simulated robot through the real leader and IMU.

    Episodes are under signal control (SIGUSR1 start/stop, SIGUSR2 discard, Ctrl-C ends; see
    `run_with_signals`), the episode keys when standard input is a terminal (Enter, y, n, x,
    q: `acef.inputs.keyboard`) and, with `trigger_id`, a double squeeze of the trigger
    (`acef.inputs.trigger`). The recorder drops frames rather than ever stalling the
    real-time loop; the count is stored with each episode.
    """
    from acef.inputs.keyboard import EPISODE_HELP, EpisodeKeys
    from acef.inputs.trigger import DoubleSqueeze
    from acef.teleop.session import open_hardware_session
    from acef.view import Status, open_view

    spec = get_spec(robot)
    config = FeedbackConfig(enabled=feedback, velocity_term=velocity_term)
    layout = TableLayout()
    xml = portable_scene_xml(spec, build_scene(spec, layout))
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
        features = frame_features(spec.dof, state_size(follower.model), tuple(cameras),
                                  image_size, joint_names=spec.arm_joints, **hand_features(spec))
        env_args = sim_env_args(spec, "teleop", rate_hz, image_size, cameras, loop.dt)
        recorder = Recorder(out_dir, xml, features, env_args, cameras=cameras, on_full="drop")
        session = RecordingSession(loop, SimFrames(follower, loop.imu), recorder, rate_hz)
        attrs = {"robot": spec.name, "task": "teleop", "feedback": feedback,
                 "velocity_term": velocity_term, "leader": leader_port}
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
