"""`acef record` with the task-solving operator: what an episode carries, checked against the
stored model; failure causes; `acef dataset info` and `acef dataset view`."""

from __future__ import annotations

import json
import re

import mujoco
import numpy as np
import pytest
from conftest import RECORDED_EPISODES, RECORDED_SEED, acef_cli
from scipy.spatial.transform import Rotation

from acef.errors import InputError
from acef.record import DatasetReader, dataset_info, restore_state
from acef.record.session import resolve_operator
from acef.record.stored_model import load_model_xml
from acef.record.video import read_video
from acef.robots.model import RobotIndex
from acef.robots.registry import get_spec
from acef.robots.scene import ROBOT_PREFIX


def test_the_default_operator_solves_the_task_and_says_so(lift_recording):
    path, printed = lift_recording
    assert _summary(printed)["successes"] == str(RECORDED_EPISODES)
    info = dataset_info(path)
    assert info["episodes"] == info["successes"] == RECORDED_EPISODES
    assert info["failures"] == {} and info["dropped_frames"] == 0
    inputs = info["inputs"]
    assert all(not g["missing"] for g in inputs.values())
    assert inputs["qpos"]["default"] and inputs["cameras"]["default"]
    assert inputs["force"]["default"]  # recorded with feedback on
    assert not inputs["privileged"]["default"]  # simulator truth: never by default
    with DatasetReader(path) as reader:
        for k in reader:
            attrs = reader.episode_attrs(k)
            assert (attrs["robot"], attrs["task"], attrs["operator"], attrs["seed"]) == (
                "panda", "lift", "force", RECORDED_SEED + k)
            assert attrs["success"] is True and attrs["failure"] == ""
            z = reader.read_episode(k, ["privileged/object_pose"])["frames"][
                "privileged/object_pose"][:, 2]
            assert z.max() - np.median(z) > 0.01  # the cube really went up from its rest


def test_recorded_channels_are_what_the_stored_model_says(lift_recording):
    """Gripper opening, object pose and the tracking cue, recomputed from the stored model and
    states: the cue is that of the previous frame's command, never the frame's own."""
    path, _ = lift_recording
    with DatasetReader(path) as reader:
        ep = reader.read_episode(1)
        base = np.asarray(reader.env_args["env_kwargs"]["robot_base"])
    model = mujoco.MjModel.from_xml_string(load_model_xml(ep["attrs"]["model_file"]))
    data = mujoco.MjData(model)
    index = RobotIndex.find(model, get_spec("panda"), ROBOT_PREFIX)
    frames = ep["frames"]
    cube = model.body("cube").id
    for t in range(0, len(frames["time"]), 7):
        restore_state(model, data, frames["sim/state"][t])
        np.testing.assert_allclose(frames["robot/gripper"][t],
                                   data.actuator_length[index.gripper_actuators], atol=1e-12)
        pose = frames["privileged/object_pose"][t]
        np.testing.assert_allclose(pose[:3], data.xpos[cube], atol=1e-9)
        yaw = Rotation.from_quat(data.xquat[cube], scalar_first=True).as_euler("ZYX")[0]
        folded = (yaw + np.pi / 4) % (np.pi / 2) - np.pi / 4
        assert abs(pose[3] - folded) < 1e-9
        tcp = data.site_xpos[index.tcp_site].copy()
        np.testing.assert_allclose(frames["ee/pos"][t], tcp - base, atol=1e-12)
        held = frames["robot/qpos"][0] if t == 0 else frames["action/q_target"][t - 1]
        data.qpos[index.qpos] = held
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(frames["force/tracking_error"][t],
                                   data.site_xpos[index.tcp_site] - tcp, atol=1e-12)
    assert np.abs(frames["force/tracking_error"][0]).max() < 1e-12
    assert np.abs(frames["force/tracking_error"]).max() > 1e-3  # it did track something


SUMMARY = re.compile(r"recorded (\d+) episodes \((\d+) frames, (\d+) dropped\) to (.+): "
                     r"(\d+) of (\d+) successful \(\d+ %\); (\d+) of (\d+) ticks missed "
                     r"their deadline \((beyond|within) the machine's stall floor of \d+")
TICK_WARNING = re.compile(r"^tick took \d+ µs of a \d+ µs period", re.MULTILINE)


def _summary(stdout: str) -> dict[str, str]:
    """The fields of `acef record`'s summary, which must be its last line."""
    last = stdout.strip().splitlines()[-1]
    match = SUMMARY.match(last)
    assert match, f"the last line is not the summary: {last!r}"
    keys = ("episodes", "frames", "dropped", "path", "successes", "attempts", "misses",
            "ticks", "floor")
    return dict(zip(keys, match.groups(), strict=True))


def test_record_says_one_line_and_counts_the_missed_deadlines_it_does_not_print(tmp_path):
    """By default: no warning per missed tick on stderr, one summary line on stdout (what was
    written, the successes, the misses beside the floor); its numbers are the dataset's."""
    out = tmp_path / "d"
    run = acef_cli("record", "--task", "lift", "--episodes", "1", "--max-seconds", "0.5",
                   "--image-size", "16", "--out", str(out))
    assert run.returncode == 0, run.stderr[-2000:]
    assert not TICK_WARNING.search(run.stderr), run.stderr[-2000:]
    assert len(run.stdout.strip().splitlines()) == 1, run.stdout
    summary = _summary(run.stdout)
    info = dataset_info(out)
    assert summary["path"] == str(out)
    assert int(summary["episodes"]) == info["episodes"] == 1
    assert int(summary["frames"]) == info["frames"]
    assert int(summary["successes"]) == info["successes"] == 0
    assert int(summary["ticks"]) == 500  # 0.5 s at 1 kHz


def test_a_failed_attempt_is_kept_with_its_cause(tmp_path):
    """With --verbose: the details, the cause, and the loop's warnings as they happen."""
    out = tmp_path / "d"
    run = acef_cli("record", "--task", "lift", "--episodes", "1", "--max-seconds", "0.5",
                   "--image-size", "32", "--out", str(out), "--verbose")
    assert run.returncode == 0, run.stderr[-2000:]
    assert "0 of 1 episodes succeeded" in run.stdout
    assert "failed 1: timed out: never grasped an object" in run.stdout
    summary = _summary(run.stdout)
    assert (int(summary["misses"]) > 0) == bool(TICK_WARNING.search(run.stderr))
    info = dataset_info(out)
    assert info["episodes"] == 1 and info["successes"] == 0
    assert info["failures"] == {"timed out: never grasped an object": 1}
    shown = acef_cli("dataset", "info", str(out))
    assert "failed  1: timed out: never grasped an object" in shown.stdout


def test_operators_are_chosen_by_what_they_can_do():
    assert resolve_operator("lift", None) == "force"
    assert resolve_operator(None, None) == "script"
    assert resolve_operator("practice", None) == "script"  # no simulated operator knows it
    assert resolve_operator("stack", "vision") == "vision"
    with pytest.raises(InputError, match="--operator script"):
        resolve_operator(None, "force")
    with pytest.raises(InputError, match="no simulated operator solves task 'practice'"):
        resolve_operator("practice", "vision")
    run = acef_cli("record", "--operator", "force", "--out", "unused")
    assert run.returncode == 2 and "--operator script" in run.stderr
    assert "Traceback" not in run.stderr


def test_dataset_view_shows_both_cameras_over_the_force_plot(lift_recording, tmp_path):
    path, _ = lift_recording
    video = tmp_path / "view.mp4"
    run = acef_cli("dataset", "view", str(path), "--episode", "1", "--out", str(video), "--json")
    assert run.returncode == 0, run.stderr[-2000:]
    shown = json.loads(run.stdout)
    with DatasetReader(path) as reader:
        frames = reader.read_episode(1, ["camera/agentview", "camera/wrist"])["frames"]
    decoded = read_video(video)
    n, h, w = len(frames["camera/agentview"]), *frames["camera/agentview"].shape[1:3]
    assert decoded.shape[0] == shown["frames"] == n
    assert decoded.shape[2] == 2 * 2 * w  # two views side by side, scaled ×2
    views = np.concatenate([frames["camera/agentview"], frames["camera/wrist"]], axis=2)
    views = views.repeat(2, axis=1).repeat(2, axis=2)
    error = np.abs(decoded[:, :2 * h].astype(int) - views.astype(int)).mean()
    assert error < 8, error  # the cameras, through the codec
    plot = decoded[:, 2 * h:].astype(int)
    assert plot.shape[1] >= 150 and plot.std() > 10  # a drawn plot, not a blank strip
    assert np.abs(plot[0] - plot[-1]).max() > 100  # the cursor moved along it
