"""Replay a recorded episode: its stored states exactly, or its joint targets through the
follower's soft controller, optionally re-rendered to an mp4.

State replay checks that the dataset is self-sufficient: the stored model XML plus each
`sim/state` row must give back the recorded EE trajectory (to float precision). Controller
replay checks that the actions are enough to redo the demonstration: a fresh follower,
started from the first state and fed the recorded targets (interpolated between frames at
the physics rate, with the loop's own derivative filter), must stay close to the recording.
"""

from __future__ import annotations

import multiprocessing
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from acef.control.targets import TargetDerivatives
from acef.errors import InputError
from acef.processes import start_helper
from acef.record.hdf5 import DatasetReader
from acef.record.observation import StateRenderer
from acef.record.replay import restore_state
from acef.record.schema import CAMERA_PREFIX, STATE_KEY
from acef.record.stored_model import load_model_xml
from acef.record.video import write_video
from acef.robots.model import TCP_SITE
from acef.robots.registry import get_spec
from acef.robots.scene import ROBOT_PREFIX, TableLayout
from acef.sim.follower import SimFollower

REPLAY_KEYS = (STATE_KEY, "ee/pos", "time", "action/q_target", "action/gripper")


def _robot_base(env_args: dict[str, Any]) -> np.ndarray:
    """Where `ee/pos` is measured from (stored by `record_sim`; the default layout otherwise)."""
    base = env_args.get("env_kwargs", {}).get("robot_base", TableLayout().robot_base)
    return np.asarray(base, dtype=float)


def _render_video(xml: str, states: np.ndarray, camera: str, size: tuple[int, int], path: str,
                  fps: int) -> None:
    """In a spawned process (the caller's GL state does not matter): states to an mp4."""
    renderer = StateRenderer(xml, {camera: camera}, size)
    try:
        images = [renderer.images(row)[CAMERA_PREFIX + camera] for row in states]
    finally:
        renderer.close()
    write_video(path, images, fps)


def _through_controller(robot: str, xml: str, frames: dict[str, np.ndarray],
                        base: np.ndarray) -> np.ndarray:
    """EE deviation (m) per frame of a fresh follower driven by the recorded targets; `base`
    is the recording's robot base, the frame of `ee/pos`."""
    layout = TableLayout(robot_base=(float(base[0]), float(base[1]), float(base[2])))
    follower = SimFollower(get_spec(robot), layout, scene=mujoco.MjSpec.from_string(xml))
    model, data = follower.model, follower.data
    restore_state(model, data, frames[STATE_KEY][0])
    q_target, grip, t = frames["action/q_target"], frames["action/gripper"][:, 0], frames["time"]
    derivatives = TargetDerivatives(q_target[0], follower.dt)
    deviation = np.zeros(len(t))
    for i in range(1, len(t)):
        steps = max(1, round((t[i, 0] - t[i - 1, 0]) / follower.dt))
        follower.set_gripper(grip[i])
        for j in range(1, steps + 1):
            q = q_target[i - 1] + (j / steps) * (q_target[i] - q_target[i - 1])
            qd, qdd = derivatives.update(q)
            follower.step(q, qd, qdd)
        mujoco.mj_kinematics(model, data)  # the EE at the state now, as `ee/pos` was recorded
        deviation[i] = np.linalg.norm(follower.tcp_position() - frames["ee/pos"][i])
    return deviation


def replay(
    dataset_dir: str | Path,
    episode: int,
    render_path: str | Path | None = None,
    through_controller: bool = False,
    camera: str = "agentview",
    size: tuple[int, int] = (256, 256),
) -> dict[str, Any]:
    """Replay demo `episode` of the dataset; returns the errors (m) and what was written.

    `max_state_error_m`: restoring each stored state reproduces `ee/pos` to this (≤ 1e-9
    expected). With `through_controller`, `max_controller_deviation_m` is how far a fresh
    follower fed `action/q_target` and `action/gripper` strays from the recording. With
    `render_path`, the restored states are rendered from `camera` at `size` (height, width)
    to an mp4 at the recording rate, in a spawned process (as the recorder renders).
    """
    with DatasetReader(dataset_dir) as reader:
        ep = reader.read_episode(episode, [k for k in REPLAY_KEYS
                                           if reader.features and k in reader.features])
        env_args = reader.env_args
    frames, attrs = ep["frames"], ep["attrs"]
    if STATE_KEY not in frames:
        raise InputError(f"demo_{episode} has no sim/state: it was not recorded in simulation")
    xml = load_model_xml(attrs["model_file"])
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    site = model.site(ROBOT_PREFIX + TCP_SITE).id
    base = _robot_base(env_args)
    errors = np.zeros(len(frames[STATE_KEY]))
    for i, row in enumerate(frames[STATE_KEY]):
        restore_state(model, data, row)
        errors[i] = np.linalg.norm(data.site_xpos[site] - base - frames["ee/pos"][i])
    out: dict[str, Any] = {
        "episode": episode,
        "frames": len(errors),
        "duration_s": float(frames["time"][-1, 0] - frames["time"][0, 0]),
        "max_state_error_m": float(errors.max()),
        "render_path": None,
    }
    if render_path is not None:
        t = frames["time"][:, 0]
        fps = max(1, round((len(t) - 1) / (t[-1] - t[0]))) if len(t) > 1 else 1
        process = multiprocessing.get_context("spawn").Process(
            target=_render_video, args=(xml, frames[STATE_KEY], camera, size, str(render_path),
                                        fps), name="acef-replay-render")
        start_helper(process)
        process.join()
        if process.exitcode != 0:
            raise RuntimeError(f"rendering {render_path} failed (exit code {process.exitcode})")
        out["render_path"] = str(render_path)
    if through_controller:
        robot = attrs.get("robot") or env_args["env_kwargs"]["robot"]
        deviation = _through_controller(robot, xml, frames, base)
        out["max_controller_deviation_m"] = float(deviation.max())
        out["mean_controller_deviation_m"] = float(deviation.mean())
    return out
