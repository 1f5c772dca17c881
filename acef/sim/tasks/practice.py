"""The paper's task-neutral practice arena: elements of all three tasks, to get used to the arm.

Paper (Experiments, "Baseline Simulation Experiments"): up to five minutes of practice in "a
task neutral practice arena, which contained elements from each of the three actual
experiments". Ours: from stacking, one 5 cm block (mass drawn in [0.1, 0.6] kg, placed in
±3 cm around (0.05, 0.0)) to grasp and weigh, and a smaller balance scale; from dragging, a
block with a handle (0.6 kg, friction 0.4) in front of a hidden low ridge across its lane;
from mopping, a short painted line to press along, on the mopping task's table surface
(priority, friction 0.5). "Success" means every element was tried: a block put on a pan,
the handle block dragged at least 5 cm and let go, the line covered (95 %) while pressing.
"""

from __future__ import annotations

from types import SimpleNamespace

import mujoco
import numpy as np

from acef.robots.scene import TABLE, TableLayout
from acef.sim.tasks.balance import BalanceScale
from acef.sim.tasks.base import Contacts, TaskBase, add_box, place_free, set_masses, yaw_quat
from acef.sim.tasks.box_dragging import HIDDEN_GROUP
from acef.sim.tasks.table_mopping import LineTracker, normal_force

BLOCK = "practice_block"
DRAG_BLOCK = "practice_drag_block"
RIDGE = "practice_ridge"


class Practice(TaskBase):
    name = "practice"
    instructions = "Practice: grasp and weigh the block, drag it, press along the short line."
    period = 0.0

    def __init__(
        self,
        layout: TableLayout | None = None,
        half: float = 0.025,
        mass_range: tuple[float, float] = (0.1, 0.6),
        block_xy: tuple[float, float] = (0.05, 0.0),
        jitter: float = 0.03,
        coverage_threshold: float = 0.95,
        table_friction: float = 0.5,
        drag_half: tuple[float, float, float] = (0.04, 0.04, 0.025),
        drag_start: tuple[float, float] = (-0.2, 0.05),
        ridge_y: float = -0.15,
        dragged_at_least: float = 0.05,
    ):
        super().__init__(layout)
        self.half = half
        self.mass_range = mass_range
        self.block_xy = np.asarray(block_xy)
        self.jitter = jitter
        self.coverage_threshold = coverage_threshold
        self.table_friction = table_friction
        self.drag_half = np.asarray(drag_half)
        self.handle_half = np.array([0.012, 0.012, 0.03])
        self.drag_start = np.asarray(drag_start)
        self.ridge_y = ridge_y
        self.dragged_at_least = dragged_at_least
        self.scale = BalanceScale(centre=(-0.1, 0.25), arm=0.1, pan_radius=0.04,
                                  prefix="practice_scale")
        self.line = LineTracker((0.1, -0.3), (0.1, -0.1), name="practice_line")
        self.mass = float(np.mean(mass_range))
        self._dragged = 0.0
        self._drag_released = True

    def brief(self) -> SimpleNamespace:
        facts = super().brief()
        facts.half, facts.drag_half, facts.handle_half = self.half, self.drag_half.copy(), \
            self.handle_half.copy()
        return facts

    def build(self, scene: mujoco.MjSpec, rng: np.random.Generator) -> None:
        table = scene.geom(TABLE)
        table.friction = [self.table_friction, 0.005, 0.0001]
        table.priority = 1
        add_box(scene.worldbody, BLOCK, [self.half] * 3, [0.85, 0.5, 0.2, 1], mass=self.mass)
        drag = add_box(scene.worldbody, DRAG_BLOCK, self.drag_half, [0.45, 0.3, 0.2, 1],
                       mass=0.6, friction=[0.4, 0.005, 0.0001], priority=1)
        drag.add_geom(name=f"{DRAG_BLOCK}_handle", type=mujoco.mjtGeom.mjGEOM_BOX,
                      size=list(self.handle_half),
                      pos=[0, 0, self.drag_half[2] + self.handle_half[2]], mass=0.05,
                      rgba=[0.2, 0.2, 0.2, 1])
        ridge = scene.worldbody.add_body(name=RIDGE, pos=[self.drag_start[0], self.ridge_y,
                                                          self.table_top + 0.006])
        ridge.add_geom(name=RIDGE, type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.005, 0.006],
                       group=HIDDEN_GROUP, rgba=[1, 0, 0, 0])
        self.scale.build(scene, self.table_top)
        self.line.build(scene, self.table_top)

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
        self.mass = float(rng.uniform(*self.mass_range))
        set_masses(model, {model.body(BLOCK).id: self.mass})
        xy = self.block_xy + rng.uniform(-self.jitter, self.jitter, size=2)
        place_free(model, data, BLOCK, np.array([*xy, self.table_top + self.half]),
                   yaw_quat(rng.uniform(0, 2 * np.pi)))
        place_free(model, data, DRAG_BLOCK,
                   np.array([*self.drag_start, self.table_top + self.drag_half[2]]),
                   np.array([1.0, 0, 0, 0]))
        self.scale.reset(model, data, [BLOCK])
        self.line.reset()
        self._dragged = 0.0
        self._drag_released = True
        mujoco.mj_forward(model, data)
        self._start_clock(data)

    def _update(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        index = self.index(model)
        contacts = Contacts.read(model, data)
        self.scale.update(data, contacts, index)
        self.line.update(float(data.time), index.tcp(data), normal_force(contacts, index))
        position = data.xpos[model.body(DRAG_BLOCK).id]
        self._dragged = max(self._dragged, float(self.drag_start[1] - position[1]))
        self._drag_released = not contacts.touching(index.geoms_named(DRAG_BLOCK), index.robot)

    def _tried(self) -> bool:
        return (self.scale.placements >= 1 and self.line.coverage >= self.coverage_threshold
                and self._dragged >= self.dragged_at_least and self._drag_released)

    def success(self, model: mujoco.MjModel, data: mujoco.MjData) -> bool:
        return self._tried()

    def metrics(self) -> dict:
        return {
            "time_s": self._elapsed,
            "success": self._tried(),
            "scale_placements": self.scale.placements,
            "block_mass_kg": self.mass,
            "dragged_m": self._dragged,
            **self.line.summary(),
        }
