"""What the scene's cameras show, as plain snapshots for a simulated operator (`View`).

The simulation takes the snapshot; the operator only ever receives it, so no operator holds
the simulator (nor block masses, nor the hidden obstacle). A body or geom is shown when a
camera draws it: an opaque geom (alpha > 0) in a rendered group (MuJoCo's cameras draw
groups 0-2 by default), and only while a light (or the headlight) is on.
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from acef.operator.perception import View
from acef.robots.model import TCP_SITE
from acef.robots.scene import ROBOT_PREFIX

RENDERED_GROUPS = 3


class SceneCameras:
    """Snapshots of `model`/`data` in the robot's base frame (`base`: its world position)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, base: np.ndarray):
        self.model, self.data = model, data
        self.base = np.asarray(base, dtype=float)
        drawn = model.geom_group < RENDERED_GROUPS
        self._body_geoms = {
            model.body(b).name: np.flatnonzero(drawn & (model.geom_bodyid == b))
            for b in range(1, model.nbody)
        }
        self._body_geoms = {k: v for k, v in self._body_geoms.items() if v.size}
        self._bodies = {k: model.body(k).id for k in self._body_geoms}
        self._named_geoms = [
            (model.geom(g).name, g, model.body(int(model.geom_bodyid[g])).name)
            for g in np.flatnonzero(drawn) if model.geom(g).name
        ]
        self._readouts = [(model.sensor(s).name, int(model.sensor_adr[s]))
                          for s in range(model.nsensor) if model.sensor_dim[s] == 1]
        self._tool = model.site(ROBOT_PREFIX + TCP_SITE).id

    def lit(self) -> bool:
        return bool(np.any(self.model.light_active) or self.model.vis.headlight.active)

    def snapshot(self) -> View:
        m, d = self.model, self.data
        if not self.lit():
            return View(float(d.time), lit=False)
        opaque = m.geom_rgba[:, 3] > 0
        yaws = Rotation.from_quat(d.xquat[:, [1, 2, 3, 0]]).as_euler("zyx")[:, 0]
        bodies = {
            name: (d.xpos[self._bodies[name]] - self.base, float(yaws[self._bodies[name]]))
            for name, geoms in self._body_geoms.items() if opaque[geoms].any()
        }
        geoms = {name: (d.geom_xpos[g] - self.base, body)
                 for name, g, body in self._named_geoms if opaque[g]}
        readouts = {name: float(d.sensordata[adr]) for name, adr in self._readouts}
        return View(float(d.time), True, bodies, geoms, readouts,
                    d.site_xpos[self._tool] - self.base)
