"""robosuite's Stack: put the small cube A on the larger cube B and let go.

Numbers from robosuite 1.5.2 `environments/manipulation/stack.py`: cube A half-size 0.02 m
(red), cube B 0.025 m (green), density 1000 kg/m³; both placed uniformly in ±0.08 m around the
table centre without overlap (discs of the cubes' horizontal radii), random yaw, dropped from
1 cm. Success (its `r_stack > 0`): A higher than table top + 0.04 m, A touching B, and A not
grasped; "grasped" is contact with two different fingers (robosuite checks its finger pads).
robosuite's contact settings (elliptic cones, impratio 20).
"""

from __future__ import annotations

from types import SimpleNamespace

import mujoco
import numpy as np

from acef.robots.scene import TableLayout
from acef.sim.tasks.base import (
    Contacts,
    TaskBase,
    add_box,
    place_free,
    sample_xy,
    use_robosuite_contacts,
    yaw_quat,
)


class Stack(TaskBase):
    name = "stack"
    instructions = "Stack the red cube on the green one."

    def __init__(
        self,
        layout: TableLayout | None = None,
        half_a: float = 0.02,
        half_b: float = 0.025,
        xy_range: float = 0.08,
        lift_height: float = 0.04,
    ):
        super().__init__(layout)
        self.half = {"cubeA": half_a, "cubeB": half_b}
        self.xy_range = xy_range
        self.lift_height = lift_height
        self._success = False

    def brief(self) -> SimpleNamespace:
        facts = super().brief()
        facts.half = dict(self.half)
        return facts

    def build(self, scene: mujoco.MjSpec, rng: np.random.Generator) -> None:
        use_robosuite_contacts(scene)
        add_box(scene.worldbody, "cubeA", [self.half["cubeA"]] * 3, [1, 0, 0, 1])
        add_box(scene.worldbody, "cubeB", [self.half["cubeB"]] * 3, [0, 1, 0, 1])

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
        r = self.xy_range
        radii = [np.sqrt(2) * h for h in self.half.values()]
        for (name, h), xy in zip(self.half.items(), sample_xy(rng, (-r, r), (-r, r), radii),
                                 strict=True):
            pos = np.array([*xy, self.table_top + h + 0.01])
            place_free(model, data, name, pos, yaw_quat(rng.uniform(0, 2 * np.pi)))
        mujoco.mj_forward(model, data)
        self._start_clock(data)
        self._success = False

    def _update(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self._success = self.success(model, data)

    def success(self, model: mujoco.MjModel, data: mujoco.MjData) -> bool:
        index = self.index(model)
        a, b = index.geoms_named("cubeA"), index.geoms_named("cubeB")
        contacts = Contacts.read(model, data)
        lifted = data.xpos[model.body("cubeA").id][2] > self.table_top + self.lift_height
        return bool(lifted and contacts.touching(a, b) and not index.grasped(contacts, a))

    def metrics(self) -> dict:
        return {"time_s": self._elapsed, "success": self._success}
