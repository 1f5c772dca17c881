"""A dexterous grasp: close a hand around a standing can, lift it 5 cm and hold it for 2 s.

The can is slim (radius 2.4-2.7 cm, 11 cm tall: a slim drinks can, which the Inspire hand's
fist closes around), 80-200 g, on the table within ±3 cm of its centre. Success: the can's
bottom has been at least `lift_height` above the table for `hold_seconds` without a break.

`operator_plan` is the simulated operator's scripted approach for the glove profile: from
beside the can (palm towards it, thumb up), slide in until the palm presses it, close the
hand, lift and hold; the person's aim misses the can by a few millimetres, as judged by eye.
"""

from __future__ import annotations

import mujoco
import numpy as np

from acef.robots.scene import TableLayout
from acef.sim.tasks.base import TaskBase, place_free

HALF_HEIGHT = 0.055


class CanLift(TaskBase):
    name = "can_lift"

    def __init__(
        self,
        layout: TableLayout | None = None,
        radius_range: tuple[float, float] = (0.024, 0.027),
        mass_range: tuple[float, float] = (0.08, 0.2),
        xy_range: float = 0.03,
        lift_height: float = 0.05,
        hold_seconds: float = 2.0,
        aim_error: float = 0.003,
    ):
        super().__init__(layout)
        self.radius_range, self.mass_range = radius_range, mass_range
        self.xy_range = xy_range
        self.lift_height, self.hold_seconds = lift_height, hold_seconds
        self.aim_error = aim_error
        self.radius = radius_range[0]
        self.position = np.zeros(3)
        self._held_since: float | None = None
        self._held = 0.0
        self._max_lift = 0.0
        self._success = False

    def build(self, scene: mujoco.MjSpec, rng: np.random.Generator) -> None:
        self.radius = float(rng.uniform(*self.radius_range))
        body = scene.worldbody.add_body(name="can")
        body.add_freejoint(name="can")
        body.add_geom(name="can", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                      size=[self.radius, HALF_HEIGHT, 0], rgba=[0.8, 0.1, 0.1, 1],
                      mass=float(rng.uniform(*self.mass_range)), friction=[1.0, 0.005, 0.0001],
                      condim=4)

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
        xy = rng.uniform(-self.xy_range, self.xy_range, size=2)
        self.position = np.array([*xy, self.table_top + HALF_HEIGHT])
        place_free(model, data, "can", self.position, np.array([1.0, 0.0, 0.0, 0.0]))
        mujoco.mj_forward(model, data)
        self._start_clock(data)
        self._held_since, self._held, self._max_lift = None, 0.0, 0.0
        self._success = False

    def lift(self, model: mujoco.MjModel, data: mujoco.MjData) -> float:
        """How far the can's bottom is above the table top (m)."""
        return float(data.xpos[model.body("can").id][2]) - HALF_HEIGHT - self.table_top

    def _update(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        lift = self.lift(model, data)
        self._max_lift = max(self._max_lift, lift)
        if lift >= self.lift_height:
            if self._held_since is None:
                self._held_since = float(data.time)
            self._held = max(self._held, float(data.time) - self._held_since)
        else:
            self._held_since = None
        self._success = self._success or self._held >= self.hold_seconds

    def success(self, model: mujoco.MjModel, data: mujoco.MjData) -> bool:
        return self._success

    def metrics(self) -> dict:
        return {"time_s": self._elapsed, "success": self._success,
                "max_lift_m": self._max_lift, "held_s": self._held,
                "can_radius_m": self.radius}

    def operator_plan(self, home: np.ndarray, table: float, rng: np.random.Generator
                      ) -> list[tuple[float, np.ndarray, str, float]]:
        """Robot-frame waypoints (duration, TCP point, label, hand closure) for the person."""
        seen = self.position - np.asarray(self.layout.robot_base) \
            + np.r_[rng.normal(0.0, self.aim_error, 2), 0.0]
        beside = seen + np.array([0.0, -0.08, 0.0])
        above = beside + np.array([0.0, 0.0, 0.06])
        # the palm presses the can a centimetre on, so the thumb, which closes first, meets
        # a can held against the palm rather than one it can tip over
        against = seen + np.array([0.0, 0.012, 0.0])
        up = seen + np.array([0.0, 0.0, self.lift_height + 0.04])
        return [
            (0.5, home, "rest", 0.0),
            (1.5, above, "approach", 0.0),
            (1.0, beside, "descend", 0.0),
            (1.2, against, "slide in", 0.0),
            (0.8, against, "close", 1.0),
            (1.5, up, "lift", 1.0),
            (self.hold_seconds + 0.6, up, "hold", 1.0),
        ]
