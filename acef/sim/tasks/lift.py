"""robosuite's Lift: one small cube on the table; success when it is 4 cm above the table.

Numbers from robosuite 1.5.2 `environments/manipulation/lift.py`: cube half-size drawn in
[0.020, 0.022] m per axis, density 1000 kg/m³ (BoxObject default), friction (1, 0.005, 1e-4);
centre placed uniformly in ±0.03 m around the table centre, random yaw, dropped from 1 cm;
success when the cube's centre is higher than table top + 0.04 m; robosuite's contact
settings (elliptic cones, impratio 20).
"""

from __future__ import annotations

from types import SimpleNamespace

import mujoco
import numpy as np

from acef.robots.scene import TableLayout
from acef.sim.tasks.base import TaskBase, add_box, place_free, use_robosuite_contacts, yaw_quat


class Lift(TaskBase):
    name = "lift"
    instructions = "Lift the cube off the table."

    def __init__(
        self,
        layout: TableLayout | None = None,
        size_range: tuple[float, float] = (0.020, 0.022),
        xy_range: float = 0.03,
        lift_height: float = 0.04,
    ):
        super().__init__(layout)
        self.size_range = size_range
        self.xy_range = xy_range
        self.lift_height = lift_height
        self.half = np.full(3, size_range[0])
        self._max_height = 0.0
        self._success = False

    def brief(self) -> SimpleNamespace:
        facts = super().brief()
        facts.half = self.half.copy()
        return facts

    def build(self, scene: mujoco.MjSpec, rng: np.random.Generator) -> None:
        use_robosuite_contacts(scene)
        self.half = rng.uniform(*self.size_range, size=3)
        add_box(scene.worldbody, "cube", self.half, [1, 0, 0, 1],
                friction=[1.0, 0.005, 0.0001])

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
        xy = rng.uniform(-self.xy_range, self.xy_range, size=2)
        pos = np.array([*xy, self.table_top + self.half[2] + 0.01])
        place_free(model, data, "cube", pos, yaw_quat(rng.uniform(0, 2 * np.pi)))
        mujoco.mj_forward(model, data)
        self._start_clock(data)
        self._max_height = 0.0
        self._success = False

    def cube_height(self, model: mujoco.MjModel, data: mujoco.MjData) -> float:
        """Cube centre above the table top (m)."""
        return float(data.xpos[model.body("cube").id][2]) - self.table_top

    def _update(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self._max_height = max(self._max_height, self.cube_height(model, data))
        self._success = self.success(model, data)

    def success(self, model: mujoco.MjModel, data: mujoco.MjData) -> bool:
        return self.cube_height(model, data) > self.lift_height

    def metrics(self) -> dict:
        return {"time_s": self._elapsed, "success": self._success,
                "max_height_m": self._max_height,
                "cube_half_size_m": self.half.tolist()}
