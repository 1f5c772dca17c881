"""robomimic-style HDF5 demonstrations, each episode committed atomically.

A dataset is a directory `DIR`:

    DIR/demos.hdf5                   what readers open: a complete robomimic file
    DIR/demos.episodes/demo_N.hdf5   one immutable file per committed episode
    DIR/demos.episodes/.lock         held by the single writer

`demos.hdf5` has the robomimic layout (`data/demo_N/{states, actions, rewards, dones, obs/*}`,
`data` attributes `total` and `env_args`, per-demo `num_samples` and `model_file`), but each
`data/demo_N` is an HDF5 external link into its episode file; h5py and the HDF5 library resolve
these transparently (relative to the linking file), so `h5py.File("DIR/demos.hdf5")["data/demo_0
/obs/robot_qpos"]` just works. `model_file` names its mesh files `robosuite:<path>` or
`acef:<path>`, not by absolute path, so the dataset replays on another machine: compile it
through `stored_model.load_model_xml`.

Why this design: HDF5 is not crash-safe — a process killed while a file is open for writing can
leave it unreadable. So nothing a reader can see is ever modified in place:

1. an episode streams into `demo_N.hdf5.tmp` (memory stays bounded; a crash leaves only a tmp
   file, deleted when the next writer opens the dataset);
2. commit closes and fsyncs it, then `os.replace`s it to `demo_N.hdf5`;
3. a new `demos.hdf5` (attributes and links only, a few kB) is written next to the old one,
   fsynced and `os.replace`d over it. This rename is the commit point.

A SIGKILL before step 3 completes loses only the episode being written; the old index and every
committed episode file are untouched. Commit cost is the episode's own write plus an index that
grows by one link per episode (~ms), not a rewrite of the whole dataset (which, for image
datasets of several GB, would take seconds to minutes per episode).

The trade-off: `demos.hdf5` alone is not self-contained — copy the whole directory, or make one
standalone file with `pack_dataset` (a full copy, done once, e.g. before sharing). Tools that
open `demos.hdf5` in append mode (robomimic's `split_train_val.py`) still work: filter keys under
`mask/` are carried over into each new index.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import queue
import threading
import zlib
from collections import Counter
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from acef.errors import InputError
from acef.metrics.intervals import wilson
from acef.record.replay import STATE_SPEC
from acef.record.schema import (
    ACTION_PREFIX,
    CAMERA_PREFIX,
    STATE_KEY,
    Features,
    action_keys,
    check_frame,
    features_from_json,
    features_to_json,
    infer_features,
    input_groups,
    is_image,
)
from acef.record.stored_model import storable_model_xml

DEFAULT_FILE = "demos.hdf5"
RESERVED_ATTRS = frozenset({"num_samples", "model_file", "success", "state_spec", "json_attrs"})
AUTO_MASKS = ("success", "failure")

# Test seam: called with the name of each commit stage ("episode_written", "episode_renamed",
# "index_written", "committed") so a test can kill the process inside the commit window.
_commit_hook: Callable[[str], None] | None = None


def _stage(name: str) -> None:
    if _commit_hook is not None:
        _commit_hook(name)


def dataset_file(path: str | Path) -> Path:
    """The index file of a dataset given as its directory or as the `.hdf5` file itself."""
    p = Path(path)
    return p if p.suffix in (".hdf5", ".h5") else p / DEFAULT_FILE


def open_index(file: Path) -> h5py.File:
    """The index file opened for reading; a damaged one (a truncated copy, not HDF5, no
    `data` group) is one clear error that says how to get it whole."""
    try:
        h5 = h5py.File(file, "r")
    except OSError as exc:
        if not file.is_file():
            raise
        raise InputError(f"{file} is not a readable HDF5 dataset ({exc}); copy the whole "
                         f"dataset folder again ({file.name} and {episodes_dir(file).name}/)"
                         ) from None
    if "data" not in h5:
        h5.close()
        raise InputError(f"{file} holds no robomimic 'data' group: not an acef dataset")
    return h5


def episodes_dir(file: Path) -> Path:
    """Where the episode files of index `file` live (visible, so `cp DIR/*` keeps them)."""
    return file.parent / f"{file.stem}.episodes"


def hdf5_name(key: str) -> str:
    """Path of a frame key inside `data/demo_N` (robomimic names: `states`, `obs/*_image`)."""
    if key == STATE_KEY:
        return "states"
    if key.startswith(ACTION_PREFIX):
        return "action_dict/" + key[len(ACTION_PREFIX):].replace("/", "_")
    if key.startswith(CAMERA_PREFIX):
        return "obs/" + key[len(CAMERA_PREFIX):].replace("/", "_") + "_image"
    return "obs/" + key.replace("/", "_")


def _check_names(features: Features) -> None:
    names: dict[str, str] = {}
    for key in features:
        other = names.setdefault(hdf5_name(key), key)
        if other != key:
            raise ValueError(f"frame keys {other!r} and {key!r} both map to {hdf5_name(key)!r}")


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _demo_number(name: str) -> int:
    return int(name.removeprefix("demo_"))


def _put_attrs(attrs: h5py.AttributeManager, values: Mapping[str, Any]) -> None:
    """Scalars and arrays natively (readable by any HDF5 tool); anything else as JSON."""
    json_keys = []
    for key, value in values.items():
        if isinstance(value, str | bool | int | float | np.generic | np.ndarray):
            attrs[key] = value
        else:
            attrs[key] = json.dumps(value)
            json_keys.append(key)
    attrs["json_attrs"] = json.dumps(json_keys)


def _get_attrs(attrs: h5py.AttributeManager) -> dict[str, Any]:
    json_keys = set(json.loads(attrs.get("json_attrs", "[]")))
    out: dict[str, Any] = {}
    for key, value in attrs.items():
        if key == "json_attrs":
            continue
        if key in json_keys:
            out[key] = json.loads(value)
        elif isinstance(value, np.generic):
            out[key] = value.item()
        elif isinstance(value, bytes):
            out[key] = value.decode()
        else:
            out[key] = value
    return out


class DatasetWriter:
    """Records episodes into a dataset directory; one writer per dataset at a time.

    Use: `begin_episode(attrs)`, `add_frame(frame)` per record tick, then `end_episode(success)`
    (commits and returns the demo number) or `discard_episode()`. Opening an existing dataset
    appends to it; its `env_args` and features must match. An episode still open at `close`
    (or when the `with` block exits) is discarded: only `end_episode` commits.

    `features` is the schema (`frame_features`); without one it is inferred from the first
    frame. Images are stored as gzip (deflate) chunks of one frame, `gzip_level` 1 by default
    (None: uncompressed); `queue_frames` bounds how many frames may wait for the image thread.
    `end_episode` blocks until the episode is on disk (fsync included).
    """

    def __init__(
        self,
        path: str | Path,
        env_args: Mapping[str, Any],
        model_xml: str,
        features: Features | None = None,
        *,
        gzip_level: int | None = 1,
        queue_frames: int = 64,
    ):
        self.file = dataset_file(path)
        self.episodes_dir = episodes_dir(self.file)
        self.episodes_dir.mkdir(parents=True, exist_ok=True)
        self._lock = open(self.episodes_dir / ".lock", "a+")  # noqa: SIM115 (held until close)
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock.close()
            raise InputError(f"{self.file}: another process is recording into it") from None
        self.env_args = json.loads(json.dumps(dict(env_args)))
        self.model_xml = model_xml
        self.features = dict(features) if features is not None else None
        if self.features is not None:
            _check_names(self.features)
        self.gzip_level = gzip_level
        self.queue_frames = max(1, int(queue_frames))
        self._committed: list[tuple[str, int, bool]] = []  # (demo name, num_samples, success)
        self._user_masks: dict[str, np.ndarray] = {}
        self._episode: _OpenEpisode | None = None
        self._closed = False
        self._recover()

    def _recover(self) -> None:
        """Adopt the committed index and delete what a crashed writer left behind."""
        if self.file.exists():
            with open_index(self.file) as f:
                data = f["data"]
                stored_env = json.loads(data.attrs["env_args"])
                if stored_env != self.env_args:
                    raise InputError(f"{self.file}: recorded with env_args {stored_env}, "
                                     f"not {self.env_args}; record into a new dataset")
                if "acef_features" in data.attrs:
                    stored = features_from_json(data.attrs["acef_features"])
                    if self.features is None:
                        self.features = stored
                    elif json.loads(features_to_json(self.features)) != json.loads(
                        features_to_json(stored)
                    ):
                        raise InputError(f"{self.file}: recorded with other features")
                for name in sorted(data, key=_demo_number):
                    demo = data[name]
                    self._committed.append(
                        (name, int(demo.attrs["num_samples"]), bool(demo.attrs["success"]))
                    )
                for name, mask in f.get("mask", {}).items():
                    if name not in AUTO_MASKS:
                        self._user_masks[name] = mask[()]
        committed = {f"{name}.hdf5" for name, _, _ in self._committed}
        for stale in self.episodes_dir.glob("demo_*.hdf5*"):
            if stale.name not in committed:
                stale.unlink()
        self._index_tmp().unlink(missing_ok=True)
        if not self.file.exists():
            self._write_index()

    def _index_tmp(self) -> Path:
        return self.file.parent / f".{self.file.name}.tmp"

    @property
    def num_episodes(self) -> int:
        """Committed episodes."""
        return len(self._committed)

    @property
    def recording(self) -> bool:
        """Whether an episode is open."""
        return self._episode is not None

    def begin_episode(self, attrs: Mapping[str, Any] | None = None,
                      model_xml: str | None = None) -> int:
        """Open the next episode; `attrs` (robot, task, seed, feedback, …) go on its group.

        `model_xml` overrides the dataset's model for this episode (e.g. a randomised scene).
        Returns the demo number the episode will get if committed.
        """
        if self._closed:
            raise RuntimeError("writer is closed")
        if self._episode is not None:
            raise RuntimeError("an episode is already open: end or discard it first")
        attrs = dict(attrs or {})
        clash = RESERVED_ATTRS & set(attrs)
        if clash:
            raise ValueError(f"episode attributes {sorted(clash)} are set by the writer")
        number = _demo_number(self._committed[-1][0]) + 1 if self._committed else 0
        self._episode = _OpenEpisode(
            self.episodes_dir / f"demo_{number}.hdf5", number, attrs,
            model_xml if model_xml is not None else self.model_xml,
        )
        if self.features is not None:
            self._episode.start(self.features, self.gzip_level, self.queue_frames)
        return number

    def add_frame(self, frame: Mapping[str, Any]) -> None:
        """Append one frame (a dict of arrays with exactly the schema's keys)."""
        ep = self._require_episode()
        if self.features is None:
            self.features = infer_features(frame)
            _check_names(self.features)
            ep.start(self.features, self.gzip_level, self.queue_frames)
        ep.add(check_frame(self.features, frame))

    def end_episode(self, success: bool, extra_attrs: Mapping[str, Any] | None = None) -> int:
        """Commit the open episode atomically and return its demo number."""
        ep = self._require_episode()
        assert self.features is not None
        if ep.length == 0:
            raise ValueError("the episode has no frames: discard_episode() instead")
        attrs = {**ep.attrs, **dict(extra_attrs or {})}
        clash = RESERVED_ATTRS & set(attrs)
        if clash:
            raise ValueError(f"episode attributes {sorted(clash)} are set by the writer")
        try:
            ep.finish(self.features, bool(success), attrs, self.env_args)
            _fsync(ep.tmp)
            _stage("episode_written")
            os.replace(ep.tmp, ep.path)
            _fsync(self.episodes_dir)
            _stage("episode_renamed")
            self._committed.append((ep.name, ep.length, bool(success)))
            try:
                self._write_index()
            except BaseException:
                self._committed.pop()
                ep.path.unlink(missing_ok=True)
                raise
        finally:
            ep.abort()
            self._episode = None
        _stage("committed")
        return ep.number

    def discard_episode(self) -> None:
        """Drop the open episode (no-op without one); nothing of it remains on disk."""
        if self._episode is not None:
            self._episode.abort()
            self._episode = None

    def _require_episode(self) -> _OpenEpisode:
        if self._episode is None:
            raise RuntimeError("no open episode: call begin_episode() first")
        return self._episode

    def _write_index(self) -> None:
        """Write the whole (small) index next to the old one and rename it over: the commit."""
        tmp = self._index_tmp()
        with h5py.File(tmp, "w") as f:
            data = f.create_group("data")
            data.attrs["total"] = sum(n for _, n, _ in self._committed)
            data.attrs["env_args"] = json.dumps(self.env_args)
            if self.features is not None:
                data.attrs["acef_features"] = features_to_json(self.features)
            data.attrs["acef_layout"] = (
                f"each data/demo_N is an external link into {self.episodes_dir.name}/"
                "demo_N.hdf5; copy the directory, or make one file with acef.record.pack_dataset"
            )
            for name, _, _ in self._committed:
                data[name] = h5py.ExternalLink(f"{self.episodes_dir.name}/{name}.hdf5",
                                               f"/data/{name}")
            mask = f.create_group("mask")
            for key, want in zip(AUTO_MASKS, (True, False), strict=True):
                mask[key] = np.array([n for n, _, s in self._committed if s is want], dtype="S")
            for key, value in self._user_masks.items():
                mask[key] = value
        _fsync(tmp)
        _stage("index_written")
        os.replace(tmp, self.file)
        _fsync(self.file.parent)

    def close(self) -> None:
        """Discard any open episode and release the dataset."""
        if self._closed:
            return
        self.discard_episode()
        self._lock.close()
        self._closed = True

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _OpenEpisode:
    """The episode being recorded: vectors in memory, images streamed into a tmp HDF5 file.

    Vectors are small (a 60 s episode at 30 Hz is < 1 MB) and written once at the end. Images
    are the bulk: a writer thread compresses each frame with zlib (which releases the GIL) and
    stores it as one ready-made deflate chunk (`write_direct_chunk`), so the loop's
    `add_frame` costs a check and a copy, not an HDF5 write. The queue is bounded: if the disk
    falls behind, `add_frame` waits rather than memory growing without limit.
    """

    def __init__(self, path: Path, number: int, attrs: dict[str, Any], model_xml: str):
        self.path = path
        self.tmp = path.with_name(path.name + ".tmp")
        self.number = number
        self.name = f"demo_{number}"
        self.attrs = attrs
        self.model_xml = model_xml
        self.length = 0
        self.vectors: dict[str, list[np.ndarray]] = {}
        self.images: dict[str, h5py.Dataset] = {}
        self.h5: h5py.File | None = h5py.File(self.tmp, "w")
        self.group = self.h5.create_group(f"data/{self.name}")
        self.queue: queue.Queue[tuple[int, dict[str, np.ndarray]] | None] = queue.Queue()
        self.thread: threading.Thread | None = None
        self.error: BaseException | None = None
        self.gzip_level: int | None = None

    def start(self, features: Features, gzip_level: int | None, queue_frames: int) -> None:
        """Create the image datasets and the thread that fills them."""
        self.gzip_level = gzip_level
        for key, feature in features.items():
            if not is_image(feature):
                self.vectors[key] = []
                continue
            shape = tuple(feature["shape"])
            self.images[key] = self.group.create_dataset(
                hdf5_name(key), shape=(0, *shape), maxshape=(None, *shape), dtype=np.uint8,
                chunks=(1, *shape), compression="gzip" if gzip_level is not None else None,
                compression_opts=gzip_level,
            )
        self.queue = queue.Queue(maxsize=queue_frames)
        if self.images:
            self.thread = threading.Thread(target=self._write_images, name=f"record-{self.name}",
                                           daemon=True)
            self.thread.start()

    def add(self, arrays: dict[str, np.ndarray]) -> None:
        """Take one checked frame."""
        if self.error is not None:
            raise RuntimeError(f"writing images of {self.name} failed") from self.error
        for key, rows in self.vectors.items():
            rows.append(arrays[key])
        if self.thread is not None:
            self.queue.put((self.length, {key: arrays[key] for key in self.images}))
        self.length += 1

    def _write_images(self) -> None:
        grow = 256  # resize in steps; unwritten chunks take no space, `finish` trims
        while (item := self.queue.get()) is not None:
            if self.error is not None:
                continue  # keep draining so that `add` never blocks on a dead consumer
            t, frames = item
            try:
                for key, image in frames.items():
                    ds = self.images[key]
                    if t >= ds.shape[0]:
                        ds.resize(t + grow, axis=0)
                    raw = image.tobytes()
                    chunk = raw if self.gzip_level is None else zlib.compress(raw, self.gzip_level)
                    ds.id.write_direct_chunk((t, 0, 0, 0), chunk)
            except BaseException as exc:  # reported to the loop by the next add/finish
                self.error = exc

    def _stop_thread(self) -> None:
        if self.thread is not None:
            self.queue.put(None)
            self.thread.join()
            self.thread = None

    def finish(self, features: Features, success: bool, attrs: Mapping[str, Any],
               env_args: Mapping[str, Any]) -> None:
        """Write the robomimic per-demo arrays and attributes, then close the file."""
        assert self.h5 is not None
        self._stop_thread()
        if self.error is not None:
            raise RuntimeError(f"writing images of {self.name} failed") from self.error
        g = self.group
        for ds in self.images.values():
            ds.resize(self.length, axis=0)
        for key, rows in self.vectors.items():
            g[hdf5_name(key)] = np.stack(rows)
        keys = action_keys(features)
        if keys:
            g["actions"] = np.concatenate([np.stack(self.vectors[k]) for k in keys], axis=1)
        rewards = np.zeros(self.length)
        rewards[-1] = float(success)  # sparse task reward, as in robomimic's datasets
        dones = np.zeros(self.length, dtype=np.int64)
        dones[-1] = 1
        g["rewards"], g["dones"] = rewards, dones
        _put_attrs(g.attrs, attrs)
        g.attrs["num_samples"] = self.length
        g.attrs["model_file"] = storable_model_xml(self.model_xml)
        g.attrs["success"] = success
        if STATE_KEY in features:
            g.attrs["state_spec"] = int(STATE_SPEC)
        # the episode file is itself a valid one-demo robomimic file
        self.h5["data"].attrs["total"] = self.length
        self.h5["data"].attrs["env_args"] = json.dumps(dict(env_args))
        self.h5["data"].attrs["acef_features"] = features_to_json(features)
        self.h5.close()
        self.h5 = None

    def abort(self) -> None:
        """Stop the thread, close and delete the tmp file, if any is left."""
        self._stop_thread()
        if self.h5 is not None:
            with contextlib.suppress(Exception):
                self.h5.close()
            self.h5 = None
        self.tmp.unlink(missing_ok=True)


class DatasetReader:
    """Read access to a dataset directory (or any robomimic file with `data/demo_N`)."""

    def __init__(self, path: str | Path):
        self.file = dataset_file(path)
        self._h5 = open_index(self.file)
        data = self._h5["data"]
        self.names = sorted(data, key=_demo_number)
        self.env_args: dict[str, Any] = json.loads(data.attrs.get("env_args", "{}"))
        self.total = int(data.attrs.get("total", 0))
        self.features: Features | None = (
            features_from_json(data.attrs["acef_features"])
            if "acef_features" in data.attrs else None
        )

    def __len__(self) -> int:
        return len(self.names)

    @property
    def numbers(self) -> list[int]:
        """Demo numbers k of `data/demo_k`, ascending."""
        return [_demo_number(n) for n in self.names]

    def _demo(self, k: int) -> h5py.Group:
        name = f"demo_{k}"
        if name not in self.names:
            raise InputError(f"{self.file}: no {name}; demos are {self.numbers}")
        return self._h5["data"][name]

    def episode_attrs(self, k: int) -> dict[str, Any]:
        """Attributes of demo k (writer's and caller's), JSON-encoded ones decoded."""
        return _get_attrs(self._demo(k).attrs)

    def episode_length(self, k: int) -> int:
        return int(self._demo(k).attrs["num_samples"])

    def read_episode(self, k: int, keys: Sequence[str] | None = None) -> dict[str, Any]:
        """Demo k as `{"frames": {key: (T, ...)}, "actions", "rewards", "dones", "attrs"}`.

        `keys` limits which frame keys are loaded (e.g. skip images for a state replay).
        """
        demo = self._demo(k)
        if self.features is None:
            raise InputError(f"{self.file}: no acef_features attribute (not written by acef)")
        wanted = list(self.features) if keys is None else list(keys)
        unknown = [key for key in wanted if key not in self.features]
        if unknown:
            raise InputError(f"unknown frame keys {unknown}")
        return {
            "frames": {key: demo[hdf5_name(key)][()] for key in wanted},
            "actions": demo["actions"][()] if "actions" in demo else None,
            "rewards": demo["rewards"][()],
            "dones": demo["dones"][()],
            "attrs": _get_attrs(demo.attrs),
        }

    def __iter__(self) -> Iterator[int]:
        return iter(self.numbers)

    def close(self) -> None:
        self._h5.close()

    def __enter__(self) -> DatasetReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_episode(path: str | Path, k: int, keys: Sequence[str] | None = None) -> dict[str, Any]:
    """One demo of the dataset at `path` (see `DatasetReader.read_episode`)."""
    with DatasetReader(path) as reader:
        return reader.read_episode(k, keys)


def pack_dataset(path: str | Path, out: str | Path) -> Path:
    """Write one standalone robomimic file (no external links) of the dataset at `path`.

    A full copy, so it costs time and disk in proportion to the dataset: meant for sharing or
    for training on a file that must not depend on its directory. Written atomically too.
    """
    out = Path(out)
    tmp = out.with_name(f".{out.name}.tmp")
    with h5py.File(dataset_file(path), "r") as src, h5py.File(tmp, "w") as dst:
        data = dst.create_group("data")
        for key, value in src["data"].attrs.items():
            if key != "acef_layout":
                data.attrs[key] = value
        for name in src["data"]:
            src.copy(src["data"][name], data, name=name, expand_external=True)
        if "mask" in src:
            src.copy(src["mask"], dst)
    os.replace(tmp, out)
    return out


# the episode attributes that say which cue ran and where its contact estimate came from
# (`SimFrames.episode_attrs`); an episode recorded before cue modes has neither
CUE_ATTRS = ("cue", "contact_source")
NOT_RECORDED = "not recorded"


def dataset_info(path: str | Path) -> dict[str, Any]:
    """Counts, success rate, episode lengths, features and attribute values of a dataset;
    `cue` counts the episodes per cue mode and per contact-estimate source (NOT_RECORDED for
    episodes from before cue modes, which ran the paper's Δee cue and stored no estimate)."""
    file = dataset_file(path)
    with DatasetReader(file) as reader:
        lengths = [reader.episode_length(k) for k in reader]
        attrs = [reader.episode_attrs(k) for k in reader]
        durations = []
        if reader.features and "time" in reader.features:
            for k in reader:
                t = reader.read_episode(k, ["time"])["frames"]["time"]
                durations.append(float(t[-1, 0] - t[0, 0]))
        values: dict[str, dict[str, int]] = {}
        for a in attrs:
            for key, value in a.items():
                if key in ("model_file", "num_samples", "state_spec"):
                    continue
                counts = values.setdefault(key, {})
                text = json.dumps(value) if not isinstance(value, str) else value
                counts[text] = counts.get(text, 0) + 1
        successes = sum(bool(a.get("success")) for a in attrs)
        failures = Counter(str(a.get("failure") or "unknown") for a in attrs
                           if not a.get("success"))
        feedback_on = bool(attrs) and all(bool(a.get("feedback")) for a in attrs)
        cue = {name: dict(Counter(str(a.get(key, NOT_RECORDED)) for a in attrs))
               for name, key in zip(("modes", "contact_sources"), CUE_ATTRS, strict=True)}
        folder = episodes_dir(file)
        size = file.stat().st_size + sum(p.stat().st_size for p in folder.glob("demo_*.hdf5"))
        return {
            "path": str(file),
            "episodes": len(lengths),
            "frames": sum(lengths),
            "total_attr": reader.total,
            "successes": successes,
            "success_rate": successes / len(lengths) if lengths else None,
            "success_interval": wilson(successes, len(lengths)).to_dict(),
            "failures": dict(failures.most_common()),
            "dropped_frames": sum(int(a.get("dropped_frames", 0)) for a in attrs),
            "inputs": input_groups(reader.features or {}, feedback_on),
            "cue": cue,
            "length": {"min": min(lengths), "max": max(lengths),
                       "mean": sum(lengths) / len(lengths)} if lengths else None,
            "duration_s": sum(durations) if durations else None,
            "size_bytes": size,
            "env_args": reader.env_args,
            "features": {
                key: {"dtype": f["dtype"], "shape": list(f["shape"]), "hdf5": hdf5_name(key)}
                for key, f in (reader.features or {}).items()
            },
            "attrs": values,
        }


def format_info(info: Mapping[str, Any]) -> str:
    """`dataset_info` as text for `acef dataset info`."""
    lines = [f"dataset   {info['path']}"]
    ci = info["success_interval"]
    lines.append(f"episodes  {info['episodes']}  ({info['successes']} successful"
                 + (f", {ci['estimate']:.0%} [{ci['low']:.0%}, {ci['high']:.0%}] Wilson 95 %"
                    if ci["estimate"] is not None else "") + ")")
    for cause, count in info["failures"].items():
        lines.append(f"  failed  {count}: {cause}")
    frames = f"frames    {info['frames']}"
    if info["total_attr"] != info["frames"]:
        frames += f"  (WARNING: data.attrs['total'] says {info['total_attr']})"
    lines.append(frames)
    if info["length"]:
        ln = info["length"]
        lines.append(f"length    min {ln['min']}  mean {ln['mean']:.1f}  max {ln['max']}")
    if info["duration_s"] is not None:
        lines.append(f"duration  {info['duration_s']:.1f} s")
    lines.append(f"dropped   {info['dropped_frames']} frames")
    lines.append(f"size      {info['size_bytes'] / 2**20:.1f} MiB")
    lines.append(f"env_args  {json.dumps(info['env_args'])}")
    for label, name in (("cue", "modes"), ("estimate", "contact_sources")):
        lines.append(f"{label:<10}" + ", ".join(f"{v}: {n}" for v, n in info["cue"][name].items()))
    lines.append("policy inputs (acef train)")
    for group, g in info["inputs"].items():
        state = ("missing" if g["missing"] else
                 "default" if g["default"] else "available, not by default")
        keys = ", ".join(k + (" (missing)" if k in g["missing"] else "") for k in g["keys"])
        lines.append(f"  {group:<11}{state:<27}{keys}")
    lines.append("features")
    for key, f in info["features"].items():
        shape = "x".join(str(s) for s in f["shape"])
        lines.append(f"  {key:<24}{f['dtype']:<9}{shape:<14}{f['hdf5']}")
    if info["attrs"]:
        lines.append("episode attributes")
        for key, counts in info["attrs"].items():
            if key in CUE_ATTRS:  # on the cue and estimate lines above
                continue
            if all(v.startswith("{") for v in counts):  # per-episode metrics: see --json
                lines.append(f"  {key:<16}{sum(counts.values())} records (--json)")
                continue
            shown = ", ".join(f"{v or '(none)'}: {n}" for v, n in list(counts.items())[:8])
            more = f", … ({len(counts)} values)" if len(counts) > 8 else ""
            lines.append(f"  {key:<16}{shown}{more}")
    return "\n".join(lines)
