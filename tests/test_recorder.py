"""The recorder: frames captured in the loop, rendered and written by a separate process.

Two short episodes are recorded once (module fixture) and checked against an independent
deterministic rerun of the same seeds, then replayed. Crash safety, back-pressure and signal
control run the recorder in subprocesses.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest

from acef.feedback.spring import FeedbackConfig
from acef.record import DatasetReader, DatasetWriter, capture_state, dataset_info, format_info
from acef.record.hdf5 import episodes_dir
from acef.record.playback import replay
from acef.record.recorder import SIM_CAMERAS, RateGate, Recorder
from acef.record.session import (
    RecordingSession,
    SimFrames,
    episode_system,
    record_sim,
    sim_env_args,
    sim_features,
)
from acef.record.video import read_video
from acef.robots.registry import get_spec
from acef.teleop.loop import TeleopLoop

SECONDS = 2.5
RATE = 20.0
SIZE = (96, 128)  # not square, so that height and width cannot be swapped unnoticed
SEED = 7


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("rec") / "ds"
    summary = record_sim("panda", None, 2, out, feedback=True, velocity_term="v2",
                         rate_hz=RATE, image_size=SIZE, seed=SEED, progress=False,
                         max_seconds=SECONDS)
    return out, summary


def expected_frames(seed: int) -> dict[str, np.ndarray]:
    """Rerun episode `seed` without a recorder and read every field off the loop directly
    (positions, the gripper and the tracking cue from a full `mj_forward` of a copy; the
    contact estimate from the follower's observer, the rendered force from the tick)."""
    ep = episode_system(get_spec("panda"), FeedbackConfig(True, velocity_term="v2"), seed,
                        None, SECONDS)
    loop, follower = ep.system.loop, ep.system.follower
    model, data = follower.model, follower.data
    scratch = mujoco.MjData(model)
    gate = RateGate(RATE)
    rows: dict[str, list] = {}
    site = follower.index.tcp_site
    held = None  # the previous frame's command: the tracking cue is that of holding it
    for _ in range(round(ep.duration / loop.dt)):
        tick = loop.tick()
        if not gate.due(tick.time):
            continue
        scratch.qpos[:] = data.qpos
        mujoco.mj_forward(model, scratch)
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, scratch.site_xmat[site])
        tcp = scratch.site_xpos[site].copy()
        scratch.qpos[follower.index.qpos] = data.qpos[follower.index.qpos] if held is None \
            else held
        mujoco.mj_kinematics(model, scratch)
        error = scratch.site_xpos[site] - tcp
        config = loop.cue.config  # the observer cue: the factor's speed is the TCP's own
        speed = np.linalg.norm(follower.tcp_velocity())
        factor = np.sqrt(config.alpha * (error @ error) / (
            1.0 + (speed / config.v_ref) ** 2))  # the v2 term
        held = np.array(tick.q_target)
        scratch.qpos[:] = data.qpos
        mujoco.mj_forward(model, scratch)
        values = {
            "robot/qpos": data.qpos[follower.index.qpos],
            "robot/qvel": data.qvel[follower.index.dof],
            "action/q_target": tick.q_target, "action/gripper": [tick.gripper],
            "ee/target_pos": tick.ee_target, "ee/target_quat": tick.ee_quat_target,
            "ee/pos": scratch.site_xpos[site] - follower.base, "ee/quat": quat,
            "force/delta_ee": tick.feedback.delta_ee, "force/factor": [tick.feedback.factor],
            "force/leader_torque": tick.leader_torque,
            "force/virtual_target": tick.feedback.virtual_target, "leader/q": tick.leader_q,
            "imu/quat": loop.imu.last, "time": [tick.time], "sim/state": capture_state(model, data),
            "robot/gripper": scratch.actuator_length[follower.index.gripper_actuators],
            "force/tracking_error": error, "force/tracking_factor": [factor],
            "force/contact_estimate": follower.observer.force,
            "force/rendered": tick.feedback.force,
        }
        for key, value in values.items():
            rows.setdefault(key, []).append(np.array(value, dtype=float))
    return {key: np.stack(v) for key, v in rows.items()}


def test_summary_and_attributes(recorded: tuple[Path, dict]) -> None:
    out, summary = recorded
    assert summary["episodes"] == 2 and summary["demos"] == [0, 1]
    assert summary["dropped_frames"] == 0
    assert summary["render"]["frames"] == summary["frames"]
    expected_len = int(SECONDS * RATE)  # the plan's ±10% pace does not change the cut
    with DatasetReader(out) as reader:
        for k in reader:
            attrs = reader.episode_attrs(k)
            assert {key: attrs[key] for key in ("robot", "task", "seed", "feedback",
                                                "velocity_term", "success", "dropped_frames",
                                                "operator", "failure")
                    } == {"robot": "panda", "task": "demo", "seed": SEED + k, "feedback": True,
                          "velocity_term": "v2", "success": True, "dropped_frames": 0,
                          "operator": "script", "failure": ""}
            assert abs(reader.episode_length(k) - expected_len) <= 1
            assert attrs["cue"] == "observer"  # the default mode, as the loop ran it
            assert attrs["contact_source"].startswith("momentum observer on the spec's model")
    info = dataset_info(out)
    assert info["episodes"] == 2 and info["frames"] == summary["frames"]
    assert info["cue"]["modes"] == {"observer": 2}
    [source] = info["cue"]["contact_sources"]
    text = format_info(info)
    assert "cue       observer: 2" in text and f"estimate  {source}: 2" in text
    assert "  contact_source" not in text  # once, on the estimate line
    assert not info["inputs"]["contact"]["missing"] and not info["inputs"]["contact"]["default"]


def test_numeric_fields_equal_what_the_loop_produced(recorded: tuple[Path, dict]) -> None:
    out, _ = recorded
    with DatasetReader(out) as reader:
        for k in reader:
            stored = reader.read_episode(k)["frames"]
            want = expected_frames(SEED + k)
            assert set(want) | {"camera/agentview", "camera/wrist"} == set(stored)
            # the demo presses on the table: the estimate and the cue it rendered are not zero
            assert np.linalg.norm(stored["force/contact_estimate"], axis=1).max() > 1.0
            assert np.linalg.norm(stored["force/rendered"], axis=1).max() > 0.01
            for key, value in want.items():
                if key.startswith("force/tracking"):  # another formula for the same numbers
                    np.testing.assert_allclose(stored[key], value, rtol=1e-9, atol=1e-12,
                                               err_msg=f"demo_{k} {key}")
                else:
                    np.testing.assert_array_equal(stored[key], value, err_msg=f"demo_{k} {key}")


def test_images_have_the_schema_shape_and_show_the_scene(recorded: tuple[Path, dict]) -> None:
    out, _ = recorded
    frames = DatasetReader(out).read_episode(0, ["camera/agentview", "camera/wrist"])["frames"]
    agent, wrist = frames["camera/agentview"], frames["camera/wrist"]
    for images in (agent, wrist):
        assert images.dtype == np.uint8 and images.shape[1:] == (*SIZE, 3)
        assert images.reshape(len(images), -1).std(axis=1).min() > 5.0  # not blank
    assert not np.array_equal(agent[0], wrist[0])
    assert np.abs(wrist[-1].astype(int) - wrist[0]).mean() > 1.0  # the wrist camera moved


def test_replaying_states_reproduces_the_ee_trajectory(recorded: tuple[Path, dict],
                                                       tmp_path: Path) -> None:
    out, _ = recorded
    video = tmp_path / "replay.mp4"
    result = replay(out, 1, render_path=video, through_controller=True)
    assert result["max_state_error_m"] <= 1e-9
    assert result["max_controller_deviation_m"] < 5e-3
    decoded = read_video(video)
    assert len(decoded) == result["frames"] and decoded.std() > 5.0


def small_recorder(path: Path, on_full: str, max_pending: int
                   ) -> tuple[Recorder, SimFrames, TeleopLoop]:
    spec = get_spec("panda")
    ep = episode_system(spec, FeedbackConfig(), 0, None, SECONDS)
    loop, follower = ep.system.loop, ep.system.follower
    features = sim_features(follower, SIM_CAMERAS, SIZE)
    env = sim_env_args(spec, None, RATE, SIZE, SIM_CAMERAS, loop.dt)
    recorder = Recorder(path, ep.model_xml, features, env, on_full=on_full,
                        max_pending=max_pending)
    return recorder, SimFrames(follower, loop.imu, loop.cue), loop


def test_drop_policy_never_waits_for_the_renderer(tmp_path: Path) -> None:
    """Offered frames far faster than they render: the loop drops, never blocks."""
    recorder, frames, loop = small_recorder(tmp_path / "ds", "drop", max_pending=2)
    recorder.begin_episode({"seed": 0})
    accepted = [recorder.add(frames(loop.tick())) for _ in range(40)]
    recorder.end_episode(True)
    results = recorder.close()
    stats = recorder.stats
    assert stats.frames_dropped == accepted.count(False) > 0
    assert stats.frames_sent == accepted.count(True) >= 2
    assert [r.frames for r in results] == [stats.frames_sent]
    # structural: the slowest add() is a fraction of one render, so it did not wait for one
    assert max(stats.add_seconds) * 1e3 < 0.5 * stats.render["render_ms_per_frame"]
    with DatasetReader(tmp_path / "ds") as reader:
        assert reader.episode_attrs(0)["dropped_frames"] == stats.frames_dropped


def test_block_policy_loses_nothing(tmp_path: Path) -> None:
    recorder, frames, loop = small_recorder(tmp_path / "ds", "block", max_pending=2)
    session = RecordingSession(loop, frames, recorder, rate_hz=1000.0)  # every tick
    session.begin_episode({"seed": 0})
    for _ in range(12):
        session.tick()
    session.end_episode(False)
    assert [r.frames for r in recorder.close()] == [12]
    assert recorder.stats.frames_dropped == 0


def test_a_blocked_loop_waits_for_half_the_backlog_not_for_one_frame(tmp_path: Path) -> None:
    """40 frames offered far faster than they render, 8 in flight at most: waiting for one
    free slot would block ~32 times (lock-step); waiting for half the backlog blocks 8 times."""
    recorder, frames, loop = small_recorder(tmp_path / "ds", "block", max_pending=8)
    recorder.begin_episode({"seed": 0})
    for _ in range(40):
        assert recorder.add(frames(loop.tick()))
    recorder.end_episode(True)
    assert [r.frames for r in recorder.close()] == [40]
    assert 1 <= recorder.stats.waits <= (40 - 8) // 4 + 1


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="SCHED_IDLE and /proc: Linux")
def test_the_render_process_leaves_the_loop_its_cpu(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """Lowest priority, and software GL draws in the render thread: no llvmpipe workers that
    could take the loop's core."""
    monkeypatch.delenv("LP_NUM_THREADS", raising=False)
    allowed = os.sched_getaffinity(0)
    recorder, frames, loop = small_recorder(tmp_path / "ds", "block", max_pending=8)
    if len(allowed) >= 2:  # CPUs of their own: the loop keeps one, the renderer the others
        loop_cpus, render_cpus = os.sched_getaffinity(0), os.sched_getaffinity(recorder.pid)
        assert len(loop_cpus) == 1 and render_cpus == allowed - loop_cpus
    with recorder:
        recorder.begin_episode({"seed": 0})
        recorder.add(frames(loop.tick()))
        recorder.end_episode(True)
        while not recorder.poll():  # the first frame is rendered: GL is up
            time.sleep(0.05)
        assert os.sched_getscheduler(recorder.pid) == os.SCHED_IDLE
        tasks = Path(f"/proc/{recorder.pid}/task")
        names = [(t / "comm").read_text().strip() for t in tasks.iterdir()]
        assert not [n for n in names if n.startswith("llvmpipe")], names
    assert os.sched_getaffinity(0) == allowed  # the loop's thread is free again


CHILD = r"""
import os, sys
os.environ.setdefault("MUJOCO_GL", "egl")
mode, path = sys.argv[1], sys.argv[2]
from acef.record.session import record_sim
if mode == "record":
    record_sim("panda", None, 5, path, seed=3, progress=True, max_seconds=2.5)
    sys.exit(0)
sys.path.insert(0, sys.argv[3])
from test_recorder import small_recorder
from acef.record.session import RecordingSession, run_with_signals
recorder, frames, loop = small_recorder(path, "drop", 256)
session = RecordingSession(loop, frames, recorder, 20.0)
def event(name, value):
    print(name, value.number if name == "committed" else value, flush=True)
run_with_signals(session, lambda k: {"take": k}, on_event=event)
print("done", flush=True)
"""


def children(pid: int) -> list[int]:
    """Processes whose parent is `pid` (Linux /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(entry.name))
    return found


def committed_count(path: Path) -> int:
    try:
        with DatasetReader(path) as reader:
            return len(reader)
    except (OSError, KeyError):  # not written yet
        return 0


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_sigkill_mid_recording_keeps_committed_episodes_and_stops_the_renderer(
        tmp_path: Path) -> None:
    path = tmp_path / "ds"
    proc = subprocess.Popen([sys.executable, "-c", CHILD, "record", str(path)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300  # the renderer runs SCHED_IDLE: slow on a busy host
        while committed_count(path) == 0:
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < deadline, "no episode was committed"
            time.sleep(0.05)
        helpers = children(proc.pid)
        assert helpers, "the render process should be a child of the recording process"
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        proc.stderr.close()
    deadline = time.monotonic() + 15
    while any(alive(p) for p in helpers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(alive(p) for p in helpers), "render process left running"
    with DatasetReader(path) as reader:
        committed = reader.numbers
        assert 1 <= len(committed) < 5
        for k in committed:
            ep = reader.read_episode(k)
            assert ep["attrs"]["seed"] == 3 + k
            assert len(ep["frames"]["camera/wrist"]) == reader.episode_length(k) > 0
    with DatasetWriter(path, reader.env_args, "<mujoco/>") as writer:  # the lock is free
        assert writer.num_episodes == len(committed)
    assert not list(episodes_dir(path / "demos.hdf5").glob("*.tmp"))


def test_signals_start_stop_and_discard_episodes(tmp_path: Path) -> None:
    path = tmp_path / "ds"
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD, "signals", str(path), str(Path(__file__).parent)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    timer = threading.Timer(90, proc.kill)
    timer.start()
    seen: list[str] = []

    def until(line: str) -> None:
        for got in proc.stdout:
            seen.append(got.strip())
            if got.strip() == line:
                return
        raise AssertionError(f"never saw {line!r}: {seen} {proc.stderr.read()}")

    def send(signum: int, then: str, wait: float = 0.0) -> None:
        os.kill(proc.pid, signum)
        until(then)
        time.sleep(wait)

    try:
        until("ready None")
        send(signal.SIGUSR1, "begin 0", wait=0.4)
        send(signal.SIGUSR1, "end 0")
        send(signal.SIGUSR1, "begin 1", wait=0.2)
        send(signal.SIGUSR2, "discard 1")
        send(signal.SIGUSR1, "begin 2", wait=0.4)
        send(signal.SIGUSR1, "end 2")
        send(signal.SIGTERM, "done")
        assert proc.wait(30) == 0
    finally:
        timer.cancel()
        proc.kill()
        proc.stdout.close()
        proc.stderr.close()
    committed = [line for line in seen if line.startswith("committed")]
    assert committed == ["committed 0", "committed None", "committed 1"]
    with DatasetReader(path) as reader:
        assert [reader.episode_attrs(k)["take"] for k in reader] == [0, 2]
        assert all(reader.episode_attrs(k)["success"] for k in reader)
