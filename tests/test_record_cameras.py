"""Recorded and policy camera images show the scene, not the robot files' marker sites:
robosuite's green grip-site cylinder (a 10 m line through the gripper) is drawn by MuJoCo's
default options and hidden by robosuite's own cameras; ours hide it too."""

from __future__ import annotations

import mujoco
import numpy as np

from acef.record.observation import StateRenderer
from acef.record.recorder import SIM_CAMERAS
from acef.record.replay import capture_state
from acef.robots.registry import get_spec
from acef.robots.scene import ROBOT_PREFIX, compile_scene

SIZE = (96, 96)
CYLINDER = ROBOT_PREFIX + "gripper_grip_site_cylinder"


def _plain(model: mujoco.MjModel, data: mujoco.MjData, camera: str) -> np.ndarray:
    """What MuJoCo's default options draw from `camera`."""
    with mujoco.Renderer(model, *SIZE) as renderer:
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION,
                     mujoco.mjtRndFlag.mjRND_SKYBOX):
            renderer.scene.flags[flag] = 0  # as StateRenderer draws
        renderer.update_scene(data, camera=camera)
        return renderer.render()


def test_recorded_cameras_draw_no_sites():
    model = compile_scene(get_spec("panda"))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cylinder = model.site(CYLINDER).id
    assert model.site_rgba[cylinder, 3] > 0 and model.site_group[cylinder] < 3  # drawn
    renderer = StateRenderer(model, SIM_CAMERAS, SIZE)
    try:
        images = renderer.images(capture_state(model, data))
    finally:
        renderer.close()
    with_sites = {key: _plain(model, data, camera) for key, camera in SIM_CAMERAS.items()}
    model.site_rgba[:, 3] = 0  # the scene with every site invisible
    without = {key: _plain(model, data, camera) for key, camera in SIM_CAMERAS.items()}
    for key in SIM_CAMERAS:
        shown = images["camera/" + key]
        green = (with_sites[key] != without[key]).any(axis=2)
        assert green.any(), f"{key}: no site would be visible; the test would show nothing"
        np.testing.assert_array_equal(shown, without[key], err_msg=key)
