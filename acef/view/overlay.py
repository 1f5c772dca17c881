"""What is drawn over the scene: the EE target as a ghost, the cue as an arrow, a status panel.

Both backends (web, native) draw the same things from one `Frame`: `marker_geoms` gives the
MuJoCo geoms (world frame), `status_lines` the panel's text. The contact force comes from
the view's own copy of the physics (the state is MuJoCo's full integration state), so the
control thread never computes it for the view.
"""

from __future__ import annotations

import copy
import json
from dataclasses import dataclass

import mujoco
import numpy as np

from acef.view.frame import Frame

GHOST_RADIUS_M = 0.02
GHOST_RGBA = np.array([0.1, 0.9, 0.3, 0.45], dtype=np.float32)
ARROW_RGBA = np.array([1.0, 0.45, 0.0, 1.0], dtype=np.float32)
ARROW_M_PER_N = 0.08  # 4 N, the cue's cap by default, is a 32 cm arrow: it clears the hand
ARROW_WIDTH_M = 0.012
HEAD_M = 0.06
MIN_FORCE_N = 0.05


@dataclass(frozen=True)
class Status:
    """The slow-changing text of the panel, written by the session (JSON in the frame)."""

    mode: str = ""
    task: str = ""
    controls: str = ""
    message: str = ""

    def encode(self) -> str:
        return json.dumps(self.__dict__)

    @classmethod
    def decode(cls, text: str) -> Status:
        try:
            return cls(**json.loads(text)) if text else cls()
        except (ValueError, TypeError):
            return cls(message=text)


DARK_RGB = 0.02


def lit(model: mujoco.MjModel) -> bool:
    """Whether anything lights the scene: an active light or the headlight."""
    return bool(model.vis.headlight.active) or bool(np.any(model.light_active))


def as_seen(model: mujoco.MjModel) -> mujoco.MjModel:
    """The model as the person sees it: with every light off (the dragging task's lights-off
    condition), every surface near black. MuJoCo's renderer would show that from the lights
    alone; the browser's renderer adds its own environment light, so the view darkens the
    materials of its own copy (textures dropped) and leaves only the markers (the target and
    the cue) to be seen. The physics copy is untouched: this model is only drawn."""
    if lit(model):
        return model
    dark = copy.deepcopy(model)
    dark.geom_rgba[:, :3] = DARK_RGB
    dark.mat_rgba[:, :3] = DARK_RGB
    dark.geom_matid[:] = -1
    return dark


def marker_geoms(frame: Frame, base: np.ndarray, tcp: np.ndarray) -> list[mujoco.MjvGeom]:
    """The ghost target at base + target, and the force arrow from the TCP (world frame):
    a shaft and a head, `ARROW_M_PER_N` long per newton."""
    ghost = mujoco.MjvGeom()
    mujoco.mjv_initGeom(ghost, int(mujoco.mjtGeom.mjGEOM_SPHERE),
                        np.full(3, GHOST_RADIUS_M), base + frame["target"], np.eye(3).ravel(),
                        GHOST_RGBA)
    geoms = [ghost]
    force = frame["force"]
    magnitude = float(np.linalg.norm(force))
    if magnitude > MIN_FORCE_N:
        tip = tcp + ARROW_M_PER_N * force
        head = tip - min(HEAD_M, 0.5 * ARROW_M_PER_N * magnitude) * force / magnitude
        # a cylinder shaft and an arrow for the head: renderers agree on a cylinder's length
        # (the browser's draws arrows at half length)
        parts = ((mujoco.mjtGeom.mjGEOM_CYLINDER, ARROW_WIDTH_M, tcp, head),
                 (mujoco.mjtGeom.mjGEOM_ARROW, 2 * ARROW_WIDTH_M, head, tip))
        for kind, width, start, end in parts:
            geom = mujoco.MjvGeom()
            mujoco.mjv_initGeom(geom, int(kind), np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                                ARROW_RGBA)
            mujoco.mjv_connector(geom, int(kind), width, start, end)
            geoms.append(geom)
    return geoms


def status_lines(frame: Frame, contact_n: float) -> list[str]:
    """The panel: mode, cue, contact, clutch, gripper, loop, recording, task, controls."""
    status = Status.decode(frame.text)
    force = float(np.linalg.norm(frame["force"]))
    felt = "felt on the leader" if frame["haptics"][0] else "shown only: no haptics"
    recording = (f"RECORDING episode {int(frame['episodes'][0]) + 1}" if frame["recording"][0]
                 else "not recording")
    lines = [
        status.mode or "acef",
        f"force cue {force:4.2f} N ({felt})   factor {frame['factor'][0]:4.2f}",
        f"contact {contact_n:5.1f} N" + ("   IN CONTACT" if contact_n > 1.0 else ""),
        f"clutch {'engaged' if frame['clutch'][0] else 'OFF (target held)'}   gripper "
        f"{'closed' if frame['gripper'][0] > 0.5 else 'open'}",
        f"loop {frame['rate_hz'][0]:5.0f} Hz   missed deadlines {int(frame['misses'][0])}   "
        f"t {frame['sim_time'][0]:6.1f} s",
        f"{recording}   {int(frame['episodes'][0])} saved",
    ]
    lines += [line for line in (status.task, status.controls, status.message) if line]
    return lines
