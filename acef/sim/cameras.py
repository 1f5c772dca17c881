"""What the scene's cameras show, as plain snapshots for a simulated operator (`View`).

The simulation takes the snapshot; the operator only ever receives it, so no operator holds
the simulator (nor block masses, nor the hidden obstacle). A body or geom is shown when a
camera draws it: an opaque geom (alpha > 0) in a rendered group (MuJoCo's cameras draw
groups 0-2 by default), and only while a light (or the headlight) is on.
"""

from __future__ import annotations

import mujoco
import numpy as np

from acef.operator.perception import Shown, View
from acef.robots.model import TCP_SITE
from acef.robots.scene import ROBOT_PREFIX

RENDERED_GROUPS = 3


class SceneCameras:
    """Snapshots of `model`/`data` in the robot's base frame (`base`: its world position).

    A snapshot is taken before each of the operator's decisions (100 Hz), so it is a few
    vector operations over index arrays fixed at construction, not a walk over the model.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, base: np.ndarray):
        self.model, self.data = model, data
        self.base = np.asarray(base, dtype=float)
        everything = np.flatnonzero(model.geom_group < RENDERED_GROUPS)
        drawn = everything[model.geom_bodyid[everything] > 0]  # bodies: not the world's
        self._bodies = np.unique(model.geom_bodyid[drawn])
        row = {int(b): i for i, b in enumerate(self._bodies)}
        self._body_index = {model.body(int(b)).name: i for i, b in enumerate(self._bodies)}
        self._drawn, self._drawn_row = drawn, np.array([row[int(b)] for b in
                                                        model.geom_bodyid[drawn]], dtype=int)
        self._named = np.array([g for g in everything if model.geom(g).name], dtype=int)
        self._geom_index = {model.geom(int(g)).name: i for i, g in enumerate(self._named)}
        self._owners = [model.body(int(model.geom_bodyid[g])).name for g in self._named]
        self._readouts = [(model.sensor(s).name, int(model.sensor_adr[s]))
                          for s in range(model.nsensor) if model.sensor_dim[s] == 1]
        self._tool = model.site(ROBOT_PREFIX + TCP_SITE).id

    def lit(self) -> bool:
        return bool(np.any(self.model.light_active) or self.model.vis.headlight.active)

    def snapshot(self) -> View:
        m, d = self.model, self.data
        if not self.lit():
            return View(float(d.time), lit=False)
        alpha = m.geom_rgba[:, 3]
        shown = np.zeros(self._bodies.size, dtype=bool)
        shown[self._drawn_row[alpha[self._drawn] > 0]] = True
        w, x, y, z = d.xquat[self._bodies].T
        yaws = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        bodies = Shown(self._body_index, d.xpos[self._bodies] - self.base, shown, yaws.tolist())
        geoms = Shown(self._geom_index, d.geom_xpos[self._named] - self.base,
                      alpha[self._named] > 0, self._owners)
        readouts = {name: float(d.sensordata[adr]) for name, adr in self._readouts}
        return View(float(d.time), True, bodies, geoms, readouts,
                    d.site_xpos[self._tool] - self.base)
