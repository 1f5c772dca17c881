"""LeRobot v3.0 export: layout, schema check, where the force channels go, videos."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest
from test_record_support import (
    BOX_XML,
    ENV_ARGS,
    box_features,
    box_model,
    record_box_episode,
    smooth_image,
)

from acef.record import DatasetWriter
from acef.record.lerobot import export_lerobot, plan_columns, validate_lerobot
from acef.record.video import read_video, write_video

FPS = 20
LENGTHS = (12, 30, 9)
IMAGE = (32, 48)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    root = tmp_path_factory.mktemp("lerobot")
    model = box_model()
    features = box_features(model, IMAGE)
    fed = []
    with DatasetWriter(root / "ds", ENV_ARGS, BOX_XML, features) as writer:
        for k, n in enumerate(LENGTHS):
            writer.begin_episode({"robot": "panda", "task": "lift" if k != 1 else "stack"})
            fed.append(record_box_episode(writer, model, features, k, n))
            writer.end_episode(k != 2)
    info = export_lerobot(root / "ds", root / "out", FPS)
    return root / "out", info, features, fed


def test_export_passes_the_schema_check(exported):
    out, info, _, _ = exported
    assert validate_lerobot(out) == []
    on_disk = json.loads((out / "meta/info.json").read_text())
    assert on_disk == info
    assert info["codebase_version"] == "v3.0"
    assert info["fps"] == FPS
    assert info["robot_type"] == "panda"
    assert (info["total_episodes"], info["total_frames"], info["total_tasks"]) == (
        3, sum(LENGTHS), 2)
    video = info["features"]["observation.images.agentview"]
    assert video["dtype"] == "video"
    assert video["shape"] == [*IMAGE, 3]
    assert video["info"]["video.pix_fmt"] == "yuv420p"
    for rel in ("meta/stats.json", "meta/tasks.parquet", "meta/episodes/chunk-000/file-000.parquet",
                "data/chunk-000/file-000.parquet",
                "videos/observation.images.wrist/chunk-000/file-000.mp4"):
        assert (out / rel).is_file(), rel


def test_force_goes_where_act_reads_it(exported):
    out, info, _, fed = exported
    feats = info["features"]
    env = feats["observation.environment_state"]
    assert env["names"] == ["tracking_error.x", "tracking_error.y", "tracking_error.z",
                            "tracking_factor"]
    assert feats["observation.state"]["names"] == [f"q{i}" for i in range(6)]
    assert feats["action"]["names"] == [f"q_target.q{i}" for i in range(6)] + ["gripper"]
    for key in ("observation.force.delta_ee", "observation.force.factor",
                "observation.force.leader_torque", "observation.force.virtual_target",
                "observation.force.tracking_error", "observation.force.tracking_factor"):
        assert key in feats
    data = pq.read_table(out / "data/chunk-000/file-000.parquet")
    rows = slice(LENGTHS[0], LENGTHS[0] + LENGTHS[1])  # episode 1
    env_state = np.asarray(data["observation.environment_state"].to_pylist())[rows]
    want = np.stack([np.concatenate([f["force/tracking_error"], f["force/tracking_factor"]])
                     for f in fed[1]])
    np.testing.assert_allclose(env_state, want, rtol=1e-6, atol=1e-7)  # float32
    error = np.asarray(data["observation.force.tracking_error"].to_pylist())[rows]
    np.testing.assert_array_equal(error, env_state[:, :3])
    factor = np.asarray(data["observation.force.tracking_factor"])[rows]  # a scalar column
    np.testing.assert_array_equal(factor, env_state[:, 3])
    action = np.asarray(data["action"].to_pylist())[rows]
    want = np.stack([np.concatenate([f["action/q_target"], f["action/gripper"]])
                     for f in fed[1]])
    np.testing.assert_allclose(action, want, rtol=1e-6, atol=1e-7)
    sim = np.asarray(data["observation.sim.state"].to_pylist())[rows]
    np.testing.assert_array_equal(sim, np.stack([f["sim/state"] for f in fed[1]]))  # float64


def test_older_datasets_put_the_loops_channels_in_the_environment_state():
    """Before the tracking cue was recorded, the loop's Δee, factor and leader torque."""
    features = box_features(box_model())
    for key in ("force/tracking_error", "force/tracking_factor"):
        del features[key]
    features["robot/gripper"] = {"dtype": "float64", "shape": (2,), "names": ["a", "b"]}
    cols = {c.name: c for c in plan_columns(features)[0]}
    assert cols["observation.environment_state"].sources == [
        "force/delta_ee", "force/factor", "force/leader_torque"]
    assert cols["observation.state"].sources == ["robot/qpos", "robot/gripper"]


def test_parquet_columns_and_counts(exported):
    out, info, _, _ = exported
    data = pq.read_table(out / "data/chunk-000/file-000.parquet")
    non_video = {k for k, f in info["features"].items() if f["dtype"] != "video"}
    assert set(data.column_names) == non_video
    assert data.num_rows == sum(LENGTHS)
    assert data["episode_index"].to_pylist() == [
        k for k, n in enumerate(LENGTHS) for _ in range(n)]
    assert data["frame_index"].to_pylist() == [
        t for n in LENGTHS for t in range(n)]
    assert data["index"].to_pylist() == list(range(sum(LENGTHS)))
    assert data["task_index"].to_pylist() == [0] * 12 + [1] * 30 + [0] * 9
    assert data["next.done"].to_pylist().count(True) == 3
    episodes = pq.read_table(out / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [e["length"] for e in episodes] == list(LENGTHS)
    assert [e["dataset_from_index"] for e in episodes] == [0, 12, 42]
    assert [e["dataset_to_index"] for e in episodes] == [12, 42, 51]
    assert [e["tasks"] for e in episodes] == [["lift"], ["stack"], ["lift"]]
    assert [e["success"] for e in episodes] == [True, True, False]
    assert episodes[1]["videos/observation.images.wrist/from_timestamp"] == pytest.approx(12 / FPS)
    assert episodes[1]["videos/observation.images.wrist/to_timestamp"] == pytest.approx(42 / FPS)
    tasks = pq.read_table(out / "meta/tasks.parquet")
    assert tasks.to_pydict() == {"task_index": [0, 1], "task": ["lift", "stack"]}
    assert json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == ["task"]
    stats = json.loads((out / "meta/stats.json").read_text())
    qpos = np.asarray(data["observation.state"].to_pylist(), dtype=np.float64)
    np.testing.assert_allclose(stats["observation.state"]["mean"], qpos.mean(0), atol=1e-6)
    np.testing.assert_allclose(stats["observation.state"]["std"], qpos.std(0), atol=1e-6)
    np.testing.assert_allclose(stats["observation.state"]["max"], qpos.max(0))
    assert stats["observation.state"]["count"] == [sum(LENGTHS)]
    assert np.asarray(stats["observation.images.agentview"]["mean"]).shape == (3, 1, 1)


def test_videos_decode_to_the_recorded_frames(exported):
    out, _, _, fed = exported
    for cam in ("agentview", "wrist"):
        decoded = read_video(out / f"videos/observation.images.{cam}/chunk-000/file-000.mp4")
        recorded = np.stack([f[f"camera/{cam}"] for ep in fed for f in ep])
        assert decoded.shape == recorded.shape
        err = np.abs(decoded.astype(int) - recorded.astype(int)).mean(axis=(1, 2, 3))
        assert err.max() < 8, err.max()
    # an episode's frames sit where its timestamps say (episode 2 starts at frame 42)
    part = read_video(out / "videos/observation.images.wrist/chunk-000/file-000.mp4", 42, 51)
    recorded = np.stack([f["camera/wrist"] for f in fed[2]])
    assert np.abs(part.astype(int) - recorded.astype(int)).mean() < 8


def test_validate_finds_broken_datasets(exported, tmp_path):
    import shutil

    out, _, _, _ = exported
    broken = tmp_path / "broken"
    shutil.copytree(out, broken)
    info = json.loads((broken / "meta/info.json").read_text())
    info["total_frames"] += 1
    del info["features"]["observation.force.factor"]
    (broken / "meta/info.json").write_text(json.dumps(info))
    problems = validate_lerobot(broken)
    assert any("parquet columns differ" in p and "observation.force.factor" in p
               for p in problems)
    assert any("info says 52" in p for p in problems)
    write_video(broken / "videos/observation.images.wrist/chunk-000/file-000.mp4",
                [smooth_image(0, t, IMAGE) for t in range(5)], FPS)
    assert any("5 video frames" in p for p in validate_lerobot(broken))
    with pytest.raises(FileExistsError):
        export_lerobot(out.parent / "ds", out, FPS)


def test_the_contact_estimate_and_the_cue_travel_with_the_export(exported, tmp_path):
    """The estimate and the rendered force are columns of their own with the recorded values
    (not in ACT's environment state: the paper's inputs stay the default), and each episode's
    row says which cue ran and where the estimate came from (null where not recorded)."""
    out, info, _, fed = exported
    for key in ("observation.force.contact_estimate", "observation.force.rendered"):
        assert info["features"][key]["names"] == ["x", "y", "z"]
    assert not any("contact_estimate" in n
                   for n in info["features"]["observation.environment_state"]["names"])
    data = pq.read_table(out / "data/chunk-000/file-000.parquet")
    for column, key in (("observation.force.contact_estimate", "force/contact_estimate"),
                        ("observation.force.rendered", "force/rendered")):
        values = np.asarray(data[column].to_pylist())
        want = np.concatenate([np.stack([f[key] for f in ep]) for ep in fed])
        np.testing.assert_allclose(values, want, rtol=1e-6, atol=1e-7)  # float32
    model = box_model()
    features = box_features(model, IMAGE)
    with DatasetWriter(tmp_path / "ds", ENV_ARGS, BOX_XML, features) as writer:
        for attrs in ({"cue": "observer", "contact_source": "panda-py O_F_ext_hat_K"}, {}):
            writer.begin_episode({"robot": "panda", "task": "lift", **attrs})
            record_box_episode(writer, model, features, 0, 4)
            writer.end_episode(True)
    export_lerobot(tmp_path / "ds", tmp_path / "out", FPS)
    rows = pq.read_table(tmp_path / "out/meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [(r["cue"], r["contact_source"]) for r in rows] == [
        ("observer", "panda-py O_F_ext_hat_K"), (None, None)]
    assert validate_lerobot(tmp_path / "out") == []
