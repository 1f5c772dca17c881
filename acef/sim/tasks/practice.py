"""The paper's task-neutral practice arena: one element of each task, to get used to the arm.

Paper (Experiments, "Baseline Simulation Experiments"): up to five minutes of practice in "a
task neutral practice arena, which contained elements from each of the three actual
experiments". Ours: one 5 cm block (mass drawn in [0.1, 0.6] kg, placed in ±3 cm around
(0.05, 0.0)) to grasp, weigh and drag; a smaller balance scale; and a short painted line to
press along, on the mopping task's table surface (priority, friction 0.5). "Success" means
every element was tried: the block weighed at least once and
the line covered (95 %) while pressing.
"""

from __future__ import annotations

import mujoco
import numpy as np

from acef.robots.scene import TABLE, TableLayout
from acef.sim.tasks.balance import BalanceScale
from acef.sim.tasks.base import Contacts, TaskBase, add_box, place_free, set_masses, yaw_quat
from acef.sim.tasks.table_mopping import LineTracker, normal_force

BLOCK = "practice_block"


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
    ):
        super().__init__(layout)
        self.half = half
        self.mass_range = mass_range
        self.block_xy = np.asarray(block_xy)
        self.jitter = jitter
        self.coverage_threshold = coverage_threshold
        self.table_friction = table_friction
        self.scale = BalanceScale(centre=(-0.1, 0.25), arm=0.1, pan_radius=0.04,
                                  prefix="practice_scale")
        self.line = LineTracker((0.1, -0.3), (0.1, -0.1), name="practice_line")
        self.mass = float(np.mean(mass_range))

    def build(self, scene: mujoco.MjSpec, rng: np.random.Generator) -> None:
        table = scene.geom(TABLE)
        table.friction = [self.table_friction, 0.005, 0.0001]
        table.priority = 1
        add_box(scene.worldbody, BLOCK, [self.half] * 3, [0.85, 0.5, 0.2, 1], mass=self.mass)
        self.scale.build(scene, self.table_top)
        self.line.build(scene, self.table_top)

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
        self.mass = float(rng.uniform(*self.mass_range))
        set_masses(model, {model.body(BLOCK).id: self.mass})
        xy = self.block_xy + rng.uniform(-self.jitter, self.jitter, size=2)
        place_free(model, data, BLOCK, np.array([*xy, self.table_top + self.half]),
                   yaw_quat(rng.uniform(0, 2 * np.pi)))
        self.scale.reset(model, data, [BLOCK])
        self.line.reset()
        mujoco.mj_forward(model, data)
        self._start_clock(data)

    def _update(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        index = self.index(model)
        contacts = Contacts.read(model, data)
        self.scale.update(data, contacts, index)
        self.line.update(float(data.time), index.tcp(data), normal_force(contacts, index))

    def success(self, model: mujoco.MjModel, data: mujoco.MjData) -> bool:
        return self.scale.uses >= 1 and self.line.coverage >= self.coverage_threshold

    def metrics(self) -> dict:
        return {
            "time_s": self._elapsed,
            "success": self.scale.uses >= 1 and self.line.coverage >= self.coverage_threshold,
            "scale_uses": self.scale.uses,
            "block_mass_kg": self.mass,
            **self.line.summary(),
        }
