"""`acef dataset view`: an episode as people look at it, not as they read it.

One MP4 per episode: both cameras side by side (scaled up), and beneath them the force
channels over the whole episode, drawn once with matplotlib, with a cursor that moves with
the frame: the loop's Δee (x, y, z in mm, what the operator's cue was made of), the factor,
and the gripper command. A slip, a press into the table or a missed grasp shows as a bump
under the picture where it happens.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from acef.errors import InputError
from acef.record.hdf5 import DatasetReader
from acef.record.schema import CAMERA_PREFIX
from acef.record.video import VideoWriter

PLOT_KEYS = ("force/delta_ee", "force/factor", "action/gripper", "time")
PLOT_HEIGHT = 200  # px
CURSOR = np.array([220, 30, 30], dtype=np.uint8)


def _plot(frames: dict[str, np.ndarray], width: int, title: str
          ) -> tuple[np.ndarray, np.ndarray]:
    """The force plot as an RGB (PLOT_HEIGHT, width, 3) image and each frame's cursor column."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    t = frames["time"][:, 0] - frames["time"][0, 0]
    dpi = 100
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(width / dpi,
                                      PLOT_HEIGHT / dpi), dpi=dpi)
    for i, axis in enumerate("xyz"):
        top.plot(t, 1e3 * frames["force/delta_ee"][:, i], lw=1, label=f"Δee {axis}")
    top.set_ylabel("mm", fontsize=7)
    top.legend(fontsize=6, loc="upper left", ncol=3, frameon=False)
    top.set_title(title, fontsize=8)
    bottom.plot(t, frames["force/factor"][:, 0], lw=1, color="k", label="factor")
    bottom.fill_between(t, 0, frames["action/gripper"][:, 0] * max(
        1.0, float(frames["force/factor"].max())), step="post", alpha=0.15, label="gripper")
    bottom.legend(fontsize=6, loc="upper left", ncol=2, frameon=False)
    bottom.set_xlabel("s", fontsize=7)
    for ax in (top, bottom):
        ax.tick_params(labelsize=6)
        ax.set_xlim(t[0], max(t[-1], 1e-3))
    fig.subplots_adjust(left=0.07, right=0.99, top=0.88, bottom=0.18, hspace=0.1)
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    columns = np.round(bottom.transData.transform(np.c_[t, np.zeros_like(t)])[:, 0])
    plt.close(fig)
    return image, np.clip(columns.astype(int), 0, width - 1)


def view_episode(path: str | Path, episode: int, out: str | Path | None = None,
                 scale: int = 2) -> dict[str, Any]:
    """Write episode `episode` of the dataset at `path` as an MP4 (default
    `<path>/view_demo_<episode>.mp4`); returns where, how many frames and the size."""
    with DatasetReader(path) as reader:
        features = reader.features or {}
        cams = [k for k in features if k.startswith(CAMERA_PREFIX)]
        missing = [k for k in PLOT_KEYS if k not in features]
        if not cams or missing:
            raise InputError(f"{path}: no {missing or 'camera images'} to show; `acef record "
                             "--out DIR` writes both")
        ep = reader.read_episode(episode, [*cams, *PLOT_KEYS])
        fps = round(float(reader.env_args.get("env_kwargs", {}).get("record_hz", 20.0)))
        attrs = ep["attrs"]
    frames = ep["frames"]
    views = np.concatenate([frames[k] for k in cams], axis=2)  # (T, H, n·W, 3)
    views = views.repeat(scale, axis=1).repeat(scale, axis=2)
    width = views.shape[2]
    outcome = "success" if attrs.get("success") else f"failed: {attrs.get('failure') or '?'}"
    title = (f"demo_{episode}  {attrs.get('task', '')} on {attrs.get('robot', '')}, "
             f"feedback {'on' if attrs.get('feedback') else 'off'}, {outcome}")
    plot, columns = _plot(frames, width, title)
    target = Path(out) if out is not None else Path(path) / f"view_demo_{episode}.mp4"
    height = views.shape[1] + plot.shape[0]
    with VideoWriter(target, fps, width, height + height % 2) as writer:
        canvas = np.zeros((height + height % 2, width, 3), dtype=np.uint8)
        canvas[views.shape[1]:height] = plot
        for view, column in zip(views, columns, strict=True):
            canvas[:views.shape[1]] = view
            canvas[views.shape[1]:height] = plot
            canvas[views.shape[1]:height, max(column - 1, 0):column + 1] = CURSOR
            writer.write(canvas)
    return {"video": str(target), "frames": len(views), "width": width,
            "height": height + height % 2, "fps": fps, "cameras": cams}
