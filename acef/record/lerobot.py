"""Export an acef HDF5 dataset to the LeRobot v3.0 layout, and check such a layout.

Written directly with pyarrow and PyAV (the `lerobot` package is not a dependency):

    meta/info.json, meta/stats.json, meta/tasks.parquet,
    meta/episodes/chunk-000/file-000.parquet, data/chunk-000/file-000.parquet,
    videos/<key>/chunk-000/file-000.mp4   (all episodes of one camera, back to back)

What goes where: LeRobot's ACT reads only `observation.state`, `observation.
environment_state` and images (`observation.images.*`), so a column named `observation.force`
is silently ignored by it. `observation.state` is acef's qpos input (arm joints and, when
recorded, the gripper's opening; a dexterous hand's joint angles too);
`observation.environment_state` holds the force channels a policy can have
(`force/tracking_error`, `force/tracking_factor`: see `acef.record.observation`; a hand's
per-finger contact forces too), or, for datasets recorded before those existed, the loop's
Δee, factor and leader torque; its `names` say which entry is which. Each source is also kept
as its own `observation.force.*` column. The follower's contact-force estimate
(`observation.force.contact_estimate`, N, robot base frame) and the force the cue rendered at
the leader (`observation.force.rendered`, N, leader frame) are columns of their own, not in
`observation.environment_state` by default (acef's default inputs are the paper's; pass
`env_state_keys` with `force/contact_estimate` to give it to LeRobot's ACT); each episode's row
in meta/episodes says which cue ran (`cue`) and where the estimate came from
(`contact_source`), null for an episode recorded before cue modes. `action` is joint targets +
gripper (+ a dexterous hand's joint targets). Everything else recorded becomes
`observation.<group>.<name>` (not read by ACT, kept for analysis:
`observation.privileged.object_pose` among them); `sim/state` stays float64 so replays from
the export stay exact.

Training on an export with LeRobot's own trainer (which is not installed here: see the
README) reads `--dataset.root=OUT`; `lerobot-train --policy.type=act` then takes both cameras,
`observation.state` and `observation.environment_state` as ACT's inputs.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from acef.errors import InputError
from acef.record.hdf5 import CUE_ATTRS, DatasetReader, dataset_file
from acef.record.schema import CAMERA_PREFIX, Features, action_keys, is_image
from acef.record.video import VideoWriter, probe_video

CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
TASKS_PATH = "meta/tasks.parquet"
ENV_STATE_KEYS = ("force/tracking_error", "force/tracking_factor", "force/fingers")
LEGACY_ENV_STATE_KEYS = ("force/delta_ee", "force/factor", "force/leader_torque", "force/fingers")
STATE_KEYS = ("robot/qpos", "robot/gripper", "robot/hand_qpos")
DEFAULT_FEATURES = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}
INFO_KEYS = ("codebase_version", "robot_type", "total_episodes", "total_frames", "total_tasks",
             "chunks_size", "fps", "splits", "data_path", "video_path", "features")


@dataclass
class _Column:
    """One LeRobot feature and the acef frame keys it is made of (concatenated in order)."""

    name: str
    sources: list[str]
    dtype: str
    names: list[str] | None

    @property
    def width(self) -> int:
        return len(self.names) if self.names else 0


def _leaf(key: str) -> str:
    return key.rsplit("/", 1)[-1]


def _names(features: Features, sources: Sequence[str]) -> list[str]:
    """Entry names; concatenations prefix each with its source ("delta_ee.x", "factor")."""
    if len(sources) == 1:
        f = features[sources[0]]
        return list(f["names"] or [str(i) for i in range(int(np.prod(f["shape"])))])
    out = []
    for key in sources:
        f = features[key]
        size = int(np.prod(f["shape"]))
        names = f["names"] or [str(i) for i in range(size)]
        out += [_leaf(key)] if size == 1 else [f"{_leaf(key)}.{n}" for n in names]
    return out


def plan_columns(features: Features, env_state_keys: Sequence[str] | None = None
                 ) -> tuple[list[_Column], list[str]]:
    """The numeric LeRobot columns and the camera keys, from an acef schema.

    `env_state_keys` (default: `ENV_STATE_KEYS` when the schema has them, else the legacy
    ones) are concatenated into `observation.environment_state`."""
    if env_state_keys is None:
        env_state_keys = (ENV_STATE_KEYS if "force/tracking_error" in features
                          else LEGACY_ENV_STATE_KEYS)
    cols: list[_Column] = []
    used: set[str] = set()

    def add(name: str, sources: list[str], dtype: str = "float32") -> None:
        cols.append(_Column(name, sources, dtype, _names(features, sources)))
        used.update(sources)

    if "robot/qpos" in features:
        add("observation.state", [k for k in STATE_KEYS if k in features])
    env = [k for k in env_state_keys if k in features]
    if env:
        cols.append(_Column("observation.environment_state", env, "float32",
                            _names(features, env)))
    actions = action_keys(features)
    if actions:
        add("action", actions)
    cameras = [k for k in features if is_image(features[k])]
    for key in features:
        if key in used or key in cameras:
            continue
        dtype = "float64" if key == "sim/state" else "float32"
        add("observation." + key.replace("/", "."), [key], dtype)
    return cols, cameras


def _arrow_type(dtype: str, shape: Sequence[int]) -> pa.DataType:
    """LeRobot's convention: shape (1,) is a scalar column, (n,) a fixed-size list."""
    base = pa.from_numpy_dtype(np.dtype(dtype))
    return base if tuple(shape) == (1,) else pa.list_(base, int(np.prod(shape)))


class _Stats:
    """Running mean/std/min/max/count of one feature (float64 accumulation)."""

    def __init__(self) -> None:
        self.samples = 0  # rows averaged over (pixels for images)
        self.count = 0  # frames, as LeRobot reports it
        self.sum: np.ndarray | float = 0.0
        self.sq: np.ndarray | float = 0.0
        self.min: np.ndarray | None = None
        self.max: np.ndarray | None = None

    def add(self, values: np.ndarray, frames: int) -> None:
        """Rows of `values` (any shape whose leading size is a multiple of `frames`)."""
        x = np.asarray(values, dtype=np.float64).reshape(len(values), -1)
        self.samples += x.shape[0]
        self.count += frames
        self.sum = self.sum + x.sum(0)
        self.sq = self.sq + (x * x).sum(0)
        lo, hi = x.min(0), x.max(0)
        self.min = lo if self.min is None else np.minimum(self.min, lo)
        self.max = hi if self.max is None else np.maximum(self.max, hi)

    def add_image(self, frames: np.ndarray) -> None:
        """Per-channel stats of uint8 (T, H, W, 3) frames in [0, 1], as LeRobot keeps them."""
        self.add(frames.reshape(-1, 3) / 255.0, frames.shape[0])

    def result(self, shape: Sequence[int] | None = None) -> dict[str, list]:
        mean = np.asarray(self.sum) / max(self.samples, 1)
        std = np.sqrt(np.maximum(np.asarray(self.sq) / max(self.samples, 1) - mean * mean, 0.0))
        out = {"mean": mean, "std": std, "min": self.min, "max": self.max}
        if shape is not None:
            out = {k: np.asarray(v).reshape(shape) for k, v in out.items()}
        return {**{k: np.asarray(v).tolist() for k, v in out.items()}, "count": [self.count]}


def _tasks_table(tasks: list[str]) -> pa.Table:
    """tasks.parquet as pandas writes it: task strings as the index, `task_index` a column."""
    table = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()),
                      "task": pa.array(tasks, pa.string())})
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode",
                            "numpy_type": "object", "metadata": {"encoding": "UTF-8"}}],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
             "numpy_type": "int64", "metadata": None},
            {"name": "task", "field_name": "task", "pandas_type": "unicode",
             "numpy_type": "object", "metadata": None},
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.3",
    }
    return table.replace_schema_metadata({"pandas": json.dumps(pandas_meta)})


def export_lerobot(
    src: str | Path,
    out_dir: str | Path,
    fps: int,
    *,
    task: str | None = None,
    robot_type: str | None = None,
    env_state_keys: Sequence[str] | None = None,
    codec: str | None = None,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Write the HDF5 dataset `src` as a LeRobot v3.0 dataset in `out_dir`; returns info.json.

    `fps` is the record rate (frame i of an episode gets timestamp i/fps). The task of an
    episode is `task`, else its `task` attribute, else `env_args["env_name"]`. The export is
    built in a sibling folder and renamed into place, so `out_dir` is never half written.
    """
    out = Path(out_dir)
    source = dataset_file(src).parent.resolve()
    if out.resolve() == source or out.resolve() in source.parents:
        raise InputError(f"{out} holds the dataset being exported ({src}): export to another "
                         "folder")
    if out.exists() and not overwrite:
        raise FileExistsError(f"{out} exists (pass overwrite=True to replace it)")
    tmp = out.with_name(f".{out.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    with DatasetReader(src) as reader:
        if reader.features is None:
            raise InputError(f"{reader.file}: not an acef dataset (no feature schema)")
        features = reader.features
        cols, cameras = plan_columns(features, env_state_keys)
        info = _write(reader, tmp, int(fps), cols, cameras, task, robot_type, codec)
    if out.exists():
        shutil.rmtree(out)
    tmp.rename(out)
    return info


def _write(reader: DatasetReader, root: Path, fps: int, cols: list[_Column],
           cameras: list[str], task: str | None, robot_type: str | None,
           codec: str | None) -> dict[str, Any]:
    features = reader.features
    assert features is not None
    video_keys = {key: "observation.images." + key[len(CAMERA_PREFIX):] for key in cameras}
    schema = pa.schema(
        [(c.name, _arrow_type(c.dtype, [c.width])) for c in cols]
        + [("next.reward", pa.float32()), ("next.done", pa.bool_())]
        + [(k, _arrow_type(f["dtype"], f["shape"])) for k, f in DEFAULT_FEATURES.items()]
    )
    data_file = root / DATA_PATH.format(chunk_index=0, file_index=0)
    data_file.parent.mkdir(parents=True)
    videos = {}
    for key, vkey in video_keys.items():
        h, w = features[key]["shape"][:2]
        videos[key] = VideoWriter(root / VIDEO_PATH.format(video_key=vkey, chunk_index=0,
                                                           file_index=0), fps, w, h, codec)
    stats = {name: _Stats() for name in schema.names}
    image_stats = {key: _Stats() for key in cameras}
    tasks: list[str] = []
    episodes: list[dict[str, Any]] = []
    robot = robot_type
    index = 0
    with pq.ParquetWriter(data_file, schema) as writer:
        for e, k in enumerate(reader):
            ep = reader.read_episode(k)
            attrs, frames = ep["attrs"], ep["frames"]
            n = int(attrs["num_samples"])
            robot = robot or attrs.get("robot") or reader.env_args.get("robot")
            name = task or attrs.get("task") or reader.env_args.get("env_name") or "teleop"
            if name not in tasks:
                tasks.append(str(name))
            arrays: dict[str, np.ndarray] = {}
            for c in cols:
                arrays[c.name] = np.concatenate(
                    [frames[s].reshape(n, -1) for s in c.sources], axis=1).astype(c.dtype)
            arrays["next.reward"] = ep["rewards"].astype(np.float32)
            arrays["next.done"] = ep["dones"].astype(bool)
            arrays["timestamp"] = (np.arange(n) / fps).astype(np.float32)
            arrays["frame_index"] = np.arange(n, dtype=np.int64)
            arrays["episode_index"] = np.full(n, e, dtype=np.int64)
            arrays["index"] = np.arange(index, index + n, dtype=np.int64)
            arrays["task_index"] = np.full(n, tasks.index(str(name)), dtype=np.int64)
            row: dict[str, Any] = {
                "episode_index": e, "tasks": [str(name)], "length": n,
                "data/chunk_index": 0, "data/file_index": 0,
                "dataset_from_index": index, "dataset_to_index": index + n,
            }
            for key, vkey in video_keys.items():
                start = videos[key].frames
                for image in frames[key]:
                    videos[key].write(image)
                image_stats[key].add_image(frames[key])
                ep_stats = _Stats()
                ep_stats.add_image(frames[key])
                row.update({
                    f"videos/{vkey}/chunk_index": 0, f"videos/{vkey}/file_index": 0,
                    f"videos/{vkey}/from_timestamp": start / fps,
                    f"videos/{vkey}/to_timestamp": (start + n) / fps,
                })
                for stat, value in ep_stats.result([3, 1, 1]).items():
                    row[f"stats/{vkey}/{stat}"] = value
            row.update({"meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0,
                        "success": bool(attrs.get("success", False)), "hdf5_demo": f"demo_{k}",
                        **{key: attrs.get(key) for key in CUE_ATTRS}})
            batch = {}
            for field in schema:
                values = arrays[field.name]
                stats[field.name].add(values, n)
                ep_stats = _Stats()
                ep_stats.add(values, n)
                for stat, value in ep_stats.result().items():
                    row[f"stats/{field.name}/{stat}"] = value
                if pa.types.is_fixed_size_list(field.type):
                    flat = pa.array(values.reshape(-1), field.type.value_type)
                    batch[field.name] = pa.FixedSizeListArray.from_arrays(
                        flat, field.type.list_size)
                else:
                    batch[field.name] = pa.array(values.reshape(-1), field.type)
            writer.write_table(pa.table(batch, schema=schema))
            episodes.append(row)
            index += n
    video_info = {}
    for key, video in videos.items():
        video.close()
        video_info[key] = video.info()
    if not episodes:
        raise InputError(f"{reader.file}: no episodes to export")

    lr_features: dict[str, Any] = {}
    for c in cols:
        lr_features[c.name] = {"dtype": c.dtype, "shape": [c.width], "names": c.names,
                               "fps": fps}
    lr_features["next.reward"] = {"dtype": "float32", "shape": [1], "names": None, "fps": fps}
    lr_features["next.done"] = {"dtype": "bool", "shape": [1], "names": None, "fps": fps}
    for key, vkey in video_keys.items():
        lr_features[vkey] = {"dtype": "video", "shape": list(features[key]["shape"]),
                             "names": ["height", "width", "channels"], "info": video_info[key]}
    for key, f in DEFAULT_FEATURES.items():
        lr_features[key] = {**f, "fps": fps}
    info = {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": robot,
        "total_episodes": len(episodes),
        "total_frames": index,
        "total_tasks": len(tasks),
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 500,
        "fps": fps,
        "splits": {"train": f"0:{len(episodes)}"},
        "data_path": DATA_PATH,
        "video_path": VIDEO_PATH if video_keys else None,
        "features": lr_features,
        "acef": {"source": str(reader.file), "env_args": reader.env_args},
    }
    all_stats = {name: s.result() for name, s in stats.items()}
    for key, vkey in video_keys.items():
        all_stats[vkey] = image_stats[key].result([3, 1, 1])
    meta = root / "meta"
    (meta / "episodes/chunk-000").mkdir(parents=True)
    (meta / "info.json").write_text(json.dumps(info, indent=4))
    (meta / "stats.json").write_text(json.dumps(all_stats, indent=4))
    pq.write_table(_tasks_table(tasks), root / TASKS_PATH)
    pq.write_table(pa.Table.from_pylist(episodes), root / EPISODES_PATH)
    return info


def validate_lerobot(out_dir: str | Path) -> list[str]:
    """Problems found in a LeRobot v3.0 dataset folder (an empty list means it checks out).

    Checks info.json's required keys and feature entries, that parquet columns match the
    non-video features, that frame counts agree between info, data, episodes and videos, that
    episode index ranges are contiguous, and that tasks and stats cover what the data uses.
    """
    root = Path(out_dir)
    problems: list[str] = []
    try:
        info = json.loads((root / "meta/info.json").read_text())
    except (OSError, ValueError) as exc:
        return [f"meta/info.json unreadable: {exc}"]
    problems += [f"info.json lacks {key!r}" for key in INFO_KEYS if key not in info]
    if problems:
        return problems
    if info["codebase_version"] != CODEBASE_VERSION:
        problems.append(f"codebase_version {info['codebase_version']!r}, not {CODEBASE_VERSION}")
    fps = info["fps"]
    feats: Mapping[str, Any] = info["features"]
    for key, f in feats.items():
        missing = [k for k in ("dtype", "shape", "names") if k not in f]
        if missing:
            problems.append(f"feature {key!r} lacks {missing}")
        if "/" in key:
            problems.append(f"feature {key!r}: LeRobot forbids '/' in names")
        if f.get("names") is not None and len(f["names"]) != int(np.prod(f["shape"])) \
                and f.get("dtype") not in ("video", "image"):
            problems.append(f"feature {key!r}: {len(f['names'])} names for shape {f['shape']}")
    video_keys = [k for k, f in feats.items() if f.get("dtype") == "video"]
    data_keys = [k for k, f in feats.items() if f.get("dtype") not in ("video", "image")]
    problems += [f"default feature {k!r} missing" for k in DEFAULT_FEATURES if k not in feats]
    # what LeRobot's `dataset_to_policy_features` and ACT's `validate_features` ask of them
    for key in video_keys:
        shape, names = feats[key].get("shape", []), feats[key].get("names") or []
        if len(shape) != 3 or len(names) != 3 or names[2] not in ("channel", "channels"):
            problems.append(f"video {key!r}: LeRobot needs (height, width, channels), got "
                            f"shape {shape} names {names}")
    if "action" not in feats:
        problems.append("no 'action' feature: LeRobot's policies have nothing to predict")
    if not video_keys and "observation.environment_state" not in feats:
        problems.append("neither images nor observation.environment_state: LeRobot's ACT "
                        "refuses such a dataset")
    if problems:
        return problems

    try:
        episodes = pq.read_table(root / EPISODES_PATH).to_pylist()
        tasks = pq.read_table(root / TASKS_PATH).to_pydict()
    except (OSError, pa.ArrowException) as exc:
        return [*problems, f"episodes/tasks metadata unreadable: {exc}"]
    if len(episodes) != info["total_episodes"]:
        problems.append(f"{len(episodes)} episode rows, info says {info['total_episodes']}")
    if len(tasks.get("task_index", [])) != info["total_tasks"]:
        problems.append(f"{len(tasks.get('task_index', []))} tasks, info says "
                        f"{info['total_tasks']}")
    expect_from = 0
    for i, ep in enumerate(episodes):
        if ep["episode_index"] != i:
            problems.append(f"episode row {i} has episode_index {ep['episode_index']}")
        if ep["dataset_from_index"] != expect_from:
            problems.append(f"episode {i} starts at {ep['dataset_from_index']}, not {expect_from}")
        if ep["dataset_to_index"] - ep["dataset_from_index"] != ep["length"]:
            problems.append(f"episode {i}: index range and length {ep['length']} disagree")
        expect_from = ep["dataset_to_index"]
        unknown = [t for t in ep["tasks"] if t not in tasks.get("task", [])]
        if unknown:
            problems.append(f"episode {i}: tasks {unknown} not in tasks.parquet")
    if expect_from != info["total_frames"]:
        problems.append(f"episodes cover {expect_from} frames, info says {info['total_frames']}")

    files = sorted({(ep["data/chunk_index"], ep["data/file_index"]) for ep in episodes})
    tables = []
    for chunk, file in files:
        path = root / info["data_path"].format(chunk_index=chunk, file_index=file)
        try:
            tables.append(pq.read_table(path))
        except (OSError, pa.ArrowException) as exc:
            problems.append(f"{path.relative_to(root)} unreadable: {exc}")
    if tables:
        data = pa.concat_tables(tables)
        columns = set(data.column_names)
        if columns != set(data_keys):
            problems.append(f"parquet columns differ from features: extra "
                            f"{sorted(columns - set(data_keys))}, missing "
                            f"{sorted(set(data_keys) - columns)}")
        for key in set(data_keys) & columns:
            shape = feats[key]["shape"]
            want = _arrow_type(feats[key]["dtype"], shape)
            if data.schema.field(key).type != want:
                problems.append(f"column {key!r} is {data.schema.field(key).type}, features "
                                f"say {want}")
        if data.num_rows != info["total_frames"]:
            problems.append(f"{data.num_rows} data rows, info says {info['total_frames']}")
        if columns >= {"index", "episode_index", "frame_index", "timestamp"}:
            idx = np.asarray(data["index"])
            if not np.array_equal(idx, np.arange(len(idx))):
                problems.append("column 'index' is not 0..N-1")
            epi = np.asarray(data["episode_index"])
            fi = np.asarray(data["frame_index"])
            ts = np.asarray(data["timestamp"], dtype=np.float64)
            for i, ep in enumerate(episodes):
                sel = slice(ep["dataset_from_index"], ep["dataset_to_index"])
                if not (epi[sel] == i).all() or (epi == i).sum() != ep["length"]:
                    problems.append(f"episode {i}: rows do not match its index range")
                elif not np.array_equal(fi[sel], np.arange(ep["length"])):
                    problems.append(f"episode {i}: frame_index is not 0..length-1")
                elif np.abs(ts[sel] - fi[sel] / fps).max() > 1e-4:
                    problems.append(f"episode {i}: timestamp is not frame_index / fps")

    try:
        stats = json.loads((root / "meta/stats.json").read_text())
    except (OSError, ValueError) as exc:
        problems.append(f"meta/stats.json unreadable: {exc}")
        stats = {}
    for key in [*data_keys, *video_keys]:
        if stats and not {"mean", "std", "min", "max"} <= set(stats.get(key, {})):
            problems.append(f"stats.json lacks mean/std/min/max for {key!r}")

    for vkey in video_keys:
        by_file: dict[tuple[int, int], list[dict[str, Any]]] = {}
        for ep in episodes:
            ref = (ep.get(f"videos/{vkey}/chunk_index"), ep.get(f"videos/{vkey}/file_index"))
            by_file.setdefault(ref, []).append(ep)
        for (chunk, file), eps in by_file.items():
            if chunk is None or file is None:
                problems.append(f"episodes lack videos/{vkey}/chunk_index or file_index")
                continue
            path = root / info["video_path"].format(video_key=vkey, chunk_index=chunk,
                                                    file_index=file)
            try:
                probe = probe_video(path)
            except (OSError, ValueError) as exc:
                problems.append(f"{path.relative_to(root)} unreadable: {exc}")
                continue
            frames = sum(ep["length"] for ep in eps)
            if probe["frames"] != frames:
                problems.append(f"{vkey}: {probe['frames']} video frames, episodes have {frames}")
            h, w = feats[vkey]["shape"][:2]
            if (probe["height"], probe["width"]) != (h, w):
                problems.append(f"{vkey}: video is {probe['width']}x{probe['height']}, "
                                f"features say {w}x{h}")
            t = 0.0
            for ep in eps:
                start = ep[f"videos/{vkey}/from_timestamp"]
                end = ep[f"videos/{vkey}/to_timestamp"]
                if abs(start - t) > 1e-6 or abs(end - start - ep["length"] / fps) > 1e-6:
                    problems.append(f"{vkey}: episode {ep['episode_index']} video span "
                                    f"[{start}, {end}] does not follow on at {t}")
                t = end
    return problems
