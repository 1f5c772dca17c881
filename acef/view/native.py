"""The native view: MuJoCo's own window (`mujoco.viewer.launch_passive`), where a display is.

Without a display GLFW cannot start and the viewer ends the process from C (status 1, no
Python exception to catch): `display_available` is checked before it is tried, and it runs in
the view's own process anyway, so a display that is set but unusable ends that process only.
"""

from __future__ import annotations

import os

import mujoco


def display_available() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class NativeView:
    def __init__(self, model: mujoco.MjModel, camera: dict, title: str = "acef"):
        import mujoco.viewer

        self.model = model
        self.data = mujoco.MjData(model)
        mujoco.mj_forward(model, self.data)
        self.handle = mujoco.viewer.launch_passive(model, self.data, show_left_ui=False,
                                                   show_right_ui=False)
        with self.handle.lock():
            cam = self.handle.cam
            cam.lookat[:] = camera["lookat"]
            cam.distance, cam.azimuth, cam.elevation = (
                camera["distance"], camera["azimuth"], camera["elevation"])
            self.handle.opt.sitegroup[:] = 0  # robosuite's long grip-site lines
        self.url = ""

    def running(self) -> bool:
        return self.handle.is_running()

    def show(self, data: mujoco.MjData, geoms: list, lines: list[str]) -> None:
        with self.handle.lock():
            mujoco.mj_copyData(self.data, self.model, data)
            scene = self.handle.user_scn
            scene.ngeom = 0
            for geom in geoms[: scene.maxgeom]:
                mujoco.mjv_initGeom(scene.geoms[scene.ngeom], geom.type, geom.size, geom.pos,
                                    geom.mat.ravel(), geom.rgba)
                scene.ngeom += 1
        self.handle.set_texts((None, int(mujoco.mjtGridPos.mjGRID_TOPLEFT), "\n".join(lines),
                               ""))
        self.handle.sync()

    def close(self) -> None:
        self.handle.close()
