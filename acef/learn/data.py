"""A torch Dataset over an acef HDF5 dataset: (state, images, action chunk, padding) samples.

The whole dataset is read into memory once, the images already at the policy's resolution
(`resize_images`, which rollouts apply too): random access into gzip-chunked HDF5 images would
dominate a CPU step. (50 demos × ~100 frames × 2 views are ~120 MB at 64×64, ~500 MB at the
recorded 128×128.)

Normalisation statistics (mean, std per state and action dimension) are computed from the
data and travel in the checkpoint, so a policy normalises its inputs the way it was trained.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.nn import functional
from torch.utils.data import Dataset

from acef.errors import InputError
from acef.record.hdf5 import DatasetReader

MIN_STD = 1e-2  # ACT's floor: a constant input must not be blown up by a tiny std


@dataclass
class Stats:
    """Per-dimension z-scoring of states and actions."""

    state_mean: np.ndarray
    state_std: np.ndarray
    action_mean: np.ndarray
    action_std: np.ndarray

    def to_dict(self) -> dict[str, list[float]]:
        return {k: np.asarray(v).tolist() for k, v in vars(self).items()}

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> Stats:
        return cls(**{k: np.asarray(v, dtype=np.float64) for k, v in values.items()})

    def norm_state(self, x: np.ndarray) -> np.ndarray:
        return (x - self.state_mean) / self.state_std

    def norm_action(self, x: np.ndarray) -> np.ndarray:
        return (x - self.action_mean) / self.action_std

    def unnorm_action(self, x: np.ndarray) -> np.ndarray:
        return x * self.action_std + self.action_mean


def compute_stats(states: np.ndarray, actions: np.ndarray) -> Stats:
    """Mean and std over every frame of every episode, std floored at `MIN_STD`."""
    return Stats(states.mean(0), np.maximum(states.std(0), MIN_STD),
                 actions.mean(0), np.maximum(actions.std(0), MIN_STD))


def resize_images(images: np.ndarray, size: tuple[int, int] | None) -> np.ndarray:
    """uint8 (..., H, W, 3) images area-averaged to `size` (height, width); None: unchanged.

    The one resampling of demonstrations and rollouts alike, so both see the same pixels."""
    if size is None or tuple(images.shape[-3:-1]) == tuple(size):
        return images
    lead = images.shape[:-3]
    x = torch.from_numpy(np.ascontiguousarray(images.reshape(-1, *images.shape[-3:])))
    x = functional.interpolate(x.permute(0, 3, 1, 2).float(), size=tuple(size), mode="area")
    out = x.round().clamp(0, 255).to(torch.uint8).permute(0, 2, 3, 1).numpy()
    return out.reshape(*lead, *out.shape[1:])


def key_slices(sizes: Sequence[tuple[str, int]]) -> dict[str, slice]:
    """Where each key lives in the concatenated vector."""
    out, start = {}, 0
    for key, size in sizes:
        out[key] = slice(start, start + size)
        start += size
    return out


class DemoDataset(Dataset):
    """Every frame t of every episode is one sample: state_t, images_t, actions t … t+k−1.

    Chunks running past an episode's end repeat its last action and are marked in `is_pad`
    (ACT masks those steps out of the loss). With `successful_only` episodes committed with
    success = False (a recorder keeps failed attempts too) are left out.
    """

    def __init__(self, path: str | Path, state_keys: Sequence[str], action_keys: Sequence[str],
                 chunk: int, camera_keys: Sequence[str] = (), stats: Stats | None = None,
                 successful_only: bool = True, image_size: tuple[int, int] | None = None):
        self.path = Path(path)
        self.chunk = chunk
        keys = [*state_keys, *camera_keys, *action_keys]
        with DatasetReader(path) as reader:
            if reader.features is None or len(reader) == 0:
                raise InputError(f"{path}: not an acef dataset with episodes")
            missing = [k for k in keys if k not in reader.features]
            if missing:
                raise InputError(f"{path}: no keys {missing}; it has {list(reader.features)}")
            self.features = reader.features
            self.env_args = reader.env_args
            attrs = {k: reader.episode_attrs(k) for k in reader}
            chosen = [k for k in reader if not successful_only or attrs[k].get("success", True)]
            if not chosen:
                raise InputError(f"{path}: none of its {len(reader)} episodes succeeded, "
                                 f"nothing to learn from (`acef dataset info {path}` says why "
                                 "they failed; acef record --successes N records until N "
                                 "succeed)")
            self.episode_attrs = [attrs[k] for k in chosen]
            episodes = []
            for k in chosen:
                frames = reader.read_episode(k, keys)["frames"]
                for cam in camera_keys:
                    frames[cam] = resize_images(frames[cam], image_size)
                episodes.append(frames)
        self.state_slices = key_slices([(k, self.features[k]["shape"][0]) for k in state_keys])
        self.action_slices = key_slices([(k, self.features[k]["shape"][0])
                                         for k in action_keys])
        self.states = [np.concatenate([ep[k] for k in state_keys], 1) for ep in episodes]
        self.actions = [np.concatenate([ep[k] for k in action_keys], 1) for ep in episodes]
        self.images = ([np.stack([ep[k] for k in camera_keys], 1) for ep in episodes]
                       if camera_keys else None)  # (T, n_cam, H, W, 3) uint8
        self.stats = stats or compute_stats(np.concatenate(self.states),
                                            np.concatenate(self.actions))
        self.index = [(e, t) for e, s in enumerate(self.states) for t in range(len(s))]
        self.state_dim = self.states[0].shape[1]
        self.action_dim = self.actions[0].shape[1]
        self.image_size = (tuple(self.images[0].shape[2:4]) if self.images is not None
                           else None)

    @property
    def episodes(self) -> int:
        return len(self.states)

    @property
    def rate_hz(self) -> float:
        """The recording rate: the rate the policy has to run at."""
        return float(self.env_args.get("env_kwargs", {}).get("record_hz", 20.0))

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        e, t = self.index[i]
        actions = self.actions[e]
        steps = np.minimum(np.arange(t, t + self.chunk), len(actions) - 1)
        item = {
            "state": torch.from_numpy(self.stats.norm_state(self.states[e][t]).astype(np.float32)),
            "actions": torch.from_numpy(
                self.stats.norm_action(actions[steps]).astype(np.float32)),
            "is_pad": torch.from_numpy(np.arange(t, t + self.chunk) >= len(actions)),
        }
        if self.images is not None:
            item["images"] = torch.from_numpy(self.images[e][t]).permute(0, 3, 1, 2).float()
        return item

    def batch(self, indices: Sequence[int]) -> dict[str, torch.Tensor]:
        """Samples `indices` stacked into one batch."""
        items = [self[int(i)] for i in indices]
        return {k: torch.stack([it[k] for it in items]) for k in items[0]}
