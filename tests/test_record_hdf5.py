"""robomimic HDF5 recording: exact round trip, attributes, discard, info, replay of states."""

from __future__ import annotations

import json

import h5py
import mujoco
import numpy as np
import pytest
from test_record_support import (
    BOX_XML,
    ENV_ARGS,
    box_features,
    box_model,
    record_box_episode,
    synthetic_frame,
)

from acef.errors import InputError
from acef.metrics.intervals import wilson
from acef.record import (
    DatasetReader,
    DatasetWriter,
    check_frame,
    dataset_info,
    format_info,
    pack_dataset,
    read_episode,
    restore_state,
)
from acef.record.hdf5 import episodes_dir

LENGTHS = (23, 40, 7)  # 40 > flush_every: several flushes; 7 < flush_every: a single one
ATTRS = [
    {"robot": "panda", "task": "lift", "seed": 3, "feedback": True, "velocity_term": "v2",
     "alpha": 0.5, "gains": [1.0, 2.0], "note": None},
    {"robot": "panda", "task": "lift", "seed": 4, "feedback": False, "velocity_term": "none",
     "alpha": 0.5, "gains": [1.0, 2.0], "note": "bumped the table"},
    {"robot": "xarm6", "task": "stack", "seed": 5, "feedback": True, "velocity_term": "tanh",
     "alpha": 0.25, "gains": [3.0], "note": None},
]
SUCCESS = (True, False, True)


@pytest.fixture()
def recorded(tmp_path):
    """Three committed episodes of the falling box, plus what was fed in."""
    model = box_model()
    features = box_features(model)
    fed = []
    with DatasetWriter(tmp_path / "ds", ENV_ARGS, BOX_XML, features, queue_frames=4) as writer:
        for k, (n, attrs, ok) in enumerate(zip(LENGTHS, ATTRS, SUCCESS, strict=True)):
            assert writer.begin_episode(attrs) == k
            fed.append(record_box_episode(writer, model, features, k, n))
            assert writer.end_episode(ok, {"duration_note": f"ep{k}"}) == k
    return tmp_path / "ds", features, fed


def test_round_trip_is_exact(recorded):
    path, features, fed = recorded
    with DatasetReader(path) as reader:
        assert reader.numbers == [0, 1, 2]
        assert reader.features == features
        assert reader.env_args == ENV_ARGS
        for k, frames in enumerate(fed):
            ep = reader.read_episode(k)
            assert set(ep["frames"]) == set(features)
            for key in features:
                want = np.stack([np.asarray(f[key]).reshape(features[key]["shape"])
                                 for f in frames])
                got = ep["frames"][key]
                assert got.dtype == np.dtype(features[key]["dtype"]), key
                np.testing.assert_array_equal(got, want, err_msg=key)
            want_actions = np.concatenate(
                [ep["frames"]["action/q_target"], ep["frames"]["action/gripper"]], axis=1)
            np.testing.assert_array_equal(ep["actions"], want_actions)
            assert ep["rewards"].tolist() == [0.0] * (LENGTHS[k] - 1) + [float(SUCCESS[k])]
            assert ep["dones"].tolist() == [0] * (LENGTHS[k] - 1) + [1]
            attrs = ep["attrs"]
            assert {key: attrs[key] for key in ATTRS[k]} == ATTRS[k]
            assert attrs["success"] is SUCCESS[k]
            assert attrs["num_samples"] == LENGTHS[k]
            assert attrs["model_file"] == BOX_XML
            assert attrs["duration_note"] == f"ep{k}"
            assert attrs["state_spec"] == int(mujoco.mjtState.mjSTATE_INTEGRATION)


def test_file_has_the_robomimic_layout(recorded):
    path, features, _ = recorded
    with h5py.File(path / "demos.hdf5", "r") as f:  # plain h5py, as robomimic opens it
        data = f["data"]
        assert sorted(data) == ["demo_0", "demo_1", "demo_2"]
        assert data.attrs["total"] == sum(LENGTHS)
        assert json.loads(data.attrs["env_args"]) == ENV_ARGS
        for k, n in enumerate(LENGTHS):
            demo = data[f"demo_{k}"]
            assert demo.attrs["num_samples"] == n
            assert demo.attrs["model_file"] == BOX_XML
            assert demo["states"].shape == (n, features["sim/state"]["shape"][0])
            assert demo["actions"].shape == (n, 7)
            assert demo["obs/agentview_image"].shape == (n, 16, 24, 3)
            assert demo["obs/agentview_image"].dtype == np.uint8
            assert demo["obs/robot_qpos"].shape == (n, 6)
            assert demo["obs/force_delta_ee"].shape == (n, 3)
        masks = {key: sorted(v.decode() for v in f["mask"][key][()]) for key in f["mask"]}
        assert masks == {"success": ["demo_0", "demo_2"], "failure": ["demo_1"]}


def test_restored_states_reproduce_the_recorded_bodies(recorded):
    path, _, _ = recorded
    ep = read_episode(path, 1, keys=["sim/state", "ee/pos", "ee/quat"])
    model = mujoco.MjModel.from_xml_string(ep["attrs"]["model_file"])
    data = mujoco.MjData(model)
    states = ep["frames"]["sim/state"]
    moved = np.linalg.norm(ep["frames"]["ee/pos"][-1] - ep["frames"]["ee/pos"][0])
    assert moved > 0.05  # the box really fell: the check below is not trivial
    for t in range(len(states)):
        restore_state(model, data, states[t])
        assert np.abs(data.xpos[1] - ep["frames"]["ee/pos"][t]).max() <= 1e-9
        assert np.abs(data.xquat[1] - ep["frames"]["ee/quat"][t]).max() <= 1e-9
    # stepping from a restored state continues the recorded trajectory exactly
    restore_state(model, data, states[10])
    for _ in range(5):
        mujoco.mj_step(model, data)
    mujoco.mj_forward(model, data)
    np.testing.assert_array_equal(data.xpos[1], ep["frames"]["ee/pos"][11])
    with pytest.raises(ValueError, match="another model"):
        restore_state(model, data, states[0][:-1])


def test_discard_leaves_nothing(tmp_path):
    model = box_model()
    features = box_features(model)
    path = tmp_path / "ds"
    with DatasetWriter(path, ENV_ARGS, BOX_XML, features, queue_frames=2) as writer:
        writer.begin_episode({"task": "x"})
        record_box_episode(writer, model, features, 0, 10)  # flushed to the tmp file
        writer.discard_episode()
        assert writer.num_episodes == 0
        writer.begin_episode({"task": "y"})
        record_box_episode(writer, model, features, 1, 5)
        assert writer.end_episode(True) == 0  # the discarded episode used no number
        writer.begin_episode({"task": "z"})
        record_box_episode(writer, model, features, 2, 3)
        # leaving the block with an open episode discards it
    assert sorted(p.name for p in episodes_dir(path / "demos.hdf5").iterdir()) == [
        ".lock", "demo_0.hdf5"]
    assert sorted(p.name for p in path.iterdir()) == ["demos.episodes", "demos.hdf5"]
    with DatasetReader(path) as reader:
        assert reader.numbers == [0]
        assert reader.total == 5
        assert reader.episode_attrs(0)["task"] == "y"


def test_reopening_appends_and_checks_compatibility(recorded):
    path, features, _ = recorded
    model = box_model()
    with pytest.raises(ValueError, match="env_args"):
        DatasetWriter(path, {**ENV_ARGS, "env_name": "Other"}, BOX_XML, features)
    with pytest.raises(ValueError, match="features"):
        DatasetWriter(path, ENV_ARGS, BOX_XML, box_features(model, (8, 8)))
    with DatasetWriter(path, ENV_ARGS, BOX_XML) as writer:  # features adopted from the file
        assert writer.num_episodes == 3
        with pytest.raises(InputError, match="another process"):
            DatasetWriter(path, ENV_ARGS, BOX_XML)
        assert writer.begin_episode({"task": "more"}) == 3
        record_box_episode(writer, model, features, 3, 4)
        writer.end_episode(False)
    with DatasetReader(path) as reader:
        assert reader.numbers == [0, 1, 2, 3]
        assert reader.total == sum(LENGTHS) + 4


def test_bad_frames_and_misuse_are_refused(tmp_path):
    model = box_model()
    features = box_features(model)
    frame = synthetic_frame(features, 0, 0)
    with pytest.raises(ValueError, match="missing \\['time'\\]"):
        check_frame(features, {k: v for k, v in frame.items() if k != "time"})
    with pytest.raises(ValueError, match="extra \\['typo'\\]"):
        check_frame(features, {**frame, "typo": np.zeros(1)})
    with pytest.raises(ValueError, match="robot/qpos: shape"):
        check_frame(features, {**frame, "robot/qpos": np.zeros(5)})
    with pytest.raises(ValueError, match="uint8"):
        check_frame(features, {**frame, "camera/wrist": frame["camera/wrist"].astype(float)})
    assert check_frame(features, {**frame, "time": 0.25})["time"].tolist() == [0.25]
    buffer = np.ones(6)
    checked = check_frame(features, {**frame, "robot/qpos": buffer})
    buffer[:] = 7.0  # the loop reuses its buffers: what was checked must be a copy
    assert checked["robot/qpos"].tolist() == [1.0] * 6
    with DatasetWriter(tmp_path / "ds", ENV_ARGS, BOX_XML, features) as writer:
        with pytest.raises(RuntimeError, match="begin_episode"):
            writer.add_frame(frame)
        with pytest.raises(ValueError, match="set by the writer"):
            writer.begin_episode({"success": True})
        writer.begin_episode()
        with pytest.raises(ValueError, match="no frames"):
            writer.end_episode(True)
        with pytest.raises(RuntimeError, match="already open"):
            writer.begin_episode()


def test_dataset_info_numbers(recorded):
    path, features, _ = recorded
    info = dataset_info(path)
    assert info["episodes"] == 3
    assert info["frames"] == info["total_attr"] == sum(LENGTHS)
    assert info["successes"] == 2
    assert info["success_rate"] == pytest.approx(2 / 3)
    assert info["length"] == {"min": 7, "max": 40, "mean": pytest.approx(70 / 3)}
    assert info["duration_s"] == pytest.approx(sum(n - 1 for n in LENGTHS) * 0.01)
    assert info["features"]["camera/wrist"] == {"dtype": "uint8", "shape": [16, 24, 3],
                                                "hdf5": "obs/wrist_image"}
    assert set(info["features"]) == set(features)
    assert info["attrs"]["robot"] == {"panda": 2, "xarm6": 1}
    assert info["attrs"]["feedback"] == {"true": 2, "false": 1}
    assert info["attrs"]["success"] == {"true": 2, "false": 1}
    assert info["env_args"] == ENV_ARGS
    assert info["size_bytes"] > 0
    assert info["success_interval"] == wilson(2, 3).to_dict()
    assert info["failures"] == {"unknown": 1}  # written without a failure cause
    assert info["dropped_frames"] == 0
    inputs = info["inputs"]
    assert inputs["qpos"]["missing"] == ["robot/gripper"]  # the box has no gripper
    assert inputs["cameras"] == {"keys": ["camera/agentview", "camera/wrist"], "missing": [],
                                 "default": True}
    assert not inputs["force"]["missing"] and not inputs["force"]["default"]  # one had none
    assert inputs["privileged"]["missing"] == ["privileged/object_pose"]
    text = format_info(info)
    assert "episodes  3  (2 successful, 67% [21%, 94%] Wilson 95 %)" in text
    assert "failed  1: unknown" in text
    assert f"frames    {sum(LENGTHS)}" in text
    assert "obs/wrist_image" in text
    # a successful episode's empty cause is shown as none; per-episode metrics are not listed
    text = format_info({**info, "attrs": {"failure": {"": 2},
                                          "task_metrics": {'{"h": 0.2}': 1, '{"h": 0.3}': 1}}})
    assert "  failure         (none): 2" in text
    assert "  task_metrics    2 records (--json)" in text and '"h"' not in text


def test_pack_makes_a_standalone_file(recorded, tmp_path):
    path, _, fed = recorded
    out = pack_dataset(path, tmp_path / "packed.hdf5")
    with h5py.File(out, "r") as f:
        assert all(isinstance(f["data"].get(n, getlink=True), h5py.HardLink) for n in f["data"])
    (path / "demos.hdf5").rename(tmp_path / "moved.hdf5")  # the original's links now dangle
    ep = read_episode(out, 1)
    np.testing.assert_array_equal(ep["frames"]["camera/wrist"][5], fed[1][5]["camera/wrist"])
    assert dataset_info(out)["frames"] == sum(LENGTHS)


def test_info_says_which_cue_ran_and_older_datasets_still_load(tmp_path):
    """An episode with the cue attributes is counted under its mode and estimate source; one
    recorded before cue modes (no attributes, no `force/contact_estimate` or `force/rendered`
    in its schema) still reads, is counted as not recorded, and its "contact" input is
    missing while its other inputs are as before."""
    model = box_model()
    new = box_features(model)
    old = {k: f for k, f in new.items() if k not in ("force/contact_estimate", "force/rendered")}
    for name, features, attrs in (
            ("new", new, {"feedback": True, "cue": "paper", "contact_source": "vendor wrench"}),
            ("old", old, {"feedback": True})):
        with DatasetWriter(tmp_path / name, ENV_ARGS, BOX_XML, features) as writer:
            writer.begin_episode(attrs)
            record_box_episode(writer, model, features, 0, 5)
            writer.end_episode(True)
    info = dataset_info(tmp_path / "new")
    assert info["cue"] == {"modes": {"paper": 1}, "contact_sources": {"vendor wrench": 1}}
    assert info["inputs"]["contact"] == {"keys": ["force/contact_estimate"], "missing": [],
                                         "default": False}  # never a default input
    text = format_info(info)
    assert "cue       paper: 1" in text and "estimate  vendor wrench: 1" in text
    info = dataset_info(tmp_path / "old")
    assert info["cue"] == {"modes": {"not recorded": 1}, "contact_sources": {"not recorded": 1}}
    assert info["inputs"]["contact"]["missing"] == ["force/contact_estimate"]
    assert info["inputs"]["force"] == {"keys": ["force/tracking_error", "force/tracking_factor"],
                                       "missing": [], "default": True}
    assert "contact    missing" in format_info(info)
    frames = read_episode(tmp_path / "old", 0)["frames"]
    assert "force/contact_estimate" not in frames and len(frames["robot/qpos"]) == 5
