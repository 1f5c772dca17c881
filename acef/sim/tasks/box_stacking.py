"""The paper's simulated Box Stacking: weigh four look-alike blocks, stack heaviest to lightest.

Paper (Experiments, "Simulated Box Stacking"): four blocks of randomised weights and a balance
scale; graded on speed, number of scale uses, number of times a block was knocked off the
tower, and success (all four stacked in order). The paper gives no sizes or masses; ours:
5 cm cubes (the Panda hand opens 8 cm), masses uniform in [0.1, 0.6] kg with at least 0.05 kg
between any two (so a balance can tell every pair apart), drawn at each reset; blocks placed
without overlap in x ∈ [-0.15, 0.15], y ∈ [-0.25, 0.0] (discs of 5 cm radius, leaving room for
the fingers), random yaw; the scale to the robot's left.

A scale use is one weighing (a pair of blocks resting on the two pans, see `BalanceScale`).
A block is "in the tower" once it rests on another block untouched; knocking it off (it then
touches the table, the floor or a pan without being held) is a topple. Blocks falling within
0.5 s of each other are one topple: one knock, one blunder.
"""

from __future__ import annotations

import itertools
from types import SimpleNamespace

import mujoco
import numpy as np

from acef.robots.scene import TableLayout
from acef.sim.tasks.balance import BalanceScale
from acef.sim.tasks.base import (
    Contacts,
    TaskBase,
    add_box,
    body_speed,
    place_free,
    sample_xy,
    set_masses,
    yaw_quat,
)

COLOURS = ([0.85, 0.2, 0.2, 1], [0.2, 0.7, 0.25, 1], [0.2, 0.35, 0.85, 1], [0.9, 0.8, 0.2, 1])


def draw_masses(rng: np.random.Generator, n: int, low: float, high: float, gap: float
                ) -> np.ndarray:
    """`n` masses in [low, high] that differ pairwise by at least `gap` (rejection sampling)."""
    for _ in range(10000):
        masses = rng.uniform(low, high, size=n)
        if n < 2 or np.min(np.diff(np.sort(masses))) >= gap:
            return masses
    raise ValueError(f"cannot draw {n} masses in [{low}, {high}] that differ by {gap}")


class BoxStacking(TaskBase):
    name = "box_stacking"
    instructions = "Weigh the four blocks on the scale, then stack them heaviest to lightest."

    def __init__(
        self,
        layout: TableLayout | None = None,
        n_blocks: int = 4,
        half: float = 0.025,
        mass_range: tuple[float, float] = (0.1, 0.6),
        min_mass_gap: float = 0.05,
        x_range: tuple[float, float] = (-0.15, 0.15),
        y_range: tuple[float, float] = (-0.25, 0.0),
        scale: BalanceScale | None = None,
        topple_merge_s: float = 0.5,
        rest_speed: float = 0.05,
    ):
        super().__init__(layout)
        self.blocks = [f"block{i}" for i in range(n_blocks)]
        self.half = half
        self.mass_range = mass_range
        self.min_mass_gap = min_mass_gap
        self.x_range = x_range
        self.y_range = y_range
        self.scale = scale or BalanceScale()
        self.topple_merge_s = topple_merge_s
        self.rest_speed = rest_speed
        self.masses = np.zeros(n_blocks)
        self.topples = 0
        self._in_tower = dict.fromkeys(self.blocks, False)
        self._last_topple = -np.inf
        self._success = False
        self._masks: dict[str, np.ndarray] = {}

    def brief(self) -> SimpleNamespace:
        facts = super().brief()
        facts.blocks, facts.half = list(self.blocks), self.half
        facts.scale = SimpleNamespace(pan_names=self.scale.pan_names, prefix=self.scale.prefix,
                                      pan_half_thickness=self.scale.pan_half_thickness)
        return facts

    def build(self, scene: mujoco.MjSpec, rng: np.random.Generator) -> None:
        for i, name in enumerate(self.blocks):
            add_box(scene.worldbody, name, [self.half] * 3, COLOURS[i % len(COLOURS)],
                    mass=float(np.mean(self.mass_range)))
        self.scale.build(scene, self.table_top)

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
        self.masses = draw_masses(rng, len(self.blocks), *self.mass_range, self.min_mass_gap)
        radius = np.sqrt(2) * self.half + 0.015
        xy = sample_xy(rng, self.x_range, self.y_range, [radius] * len(self.blocks),
                       keep_out=[self.scale.keep_out()])
        set_masses(model, {model.body(n).id: float(m) for n, m in zip(self.blocks, self.masses,
                                                                   strict=True)})
        for name, p in zip(self.blocks, xy, strict=True):
            pos = np.array([*p, self.table_top + self.half])
            place_free(model, data, name, pos, yaw_quat(rng.uniform(0, 2 * np.pi)))
        self.scale.reset(model, data, self.blocks)
        index = self.index(model)
        self._masks = {n: index.geoms_named(n) for n in self.blocks}
        mujoco.mj_forward(model, data)
        self.topples = 0
        self._in_tower = dict.fromkeys(self.blocks, False)
        self._last_topple = -np.inf
        self._success = False
        self._start_clock(data)

    def order(self) -> list[str]:
        """Block names from heaviest (bottom) to lightest (top): the goal."""
        return [self.blocks[i] for i in np.argsort(-self.masses)]

    def _update(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        index = self.index(model)
        contacts = Contacts.read(model, data)
        self.scale.update(data, contacts, index)
        masks = self._masks
        ground = index.table | index.world | self.scale.pans()
        fell = False
        for name, mask in masks.items():
            if index.grasped(contacts, mask):
                self._in_tower[name] = False
            elif self._in_tower[name]:
                if contacts.touching(mask, ground):
                    self._in_tower[name] = False
                    fell = True
            elif self._on_block(model, data, contacts, name, masks) and not contacts.touching(
                mask, index.robot
            ) and body_speed(model, data, model.body(name).id) < self.rest_speed:
                self._in_tower[name] = True
        if fell:
            if data.time - self._last_topple > self.topple_merge_s:
                self.topples += 1
            self._last_topple = float(data.time)
        self._success = self._stacked(model, data, contacts, masks)

    def _on_block(self, model: mujoco.MjModel, data: mujoco.MjData, contacts: Contacts,
                  name: str, masks: dict[str, np.ndarray]) -> bool:
        """Resting on top of another block (touching it, centre higher by most of a block)."""
        z = data.xpos[model.body(name).id][2]
        return any(
            contacts.touching(masks[name], masks[other])
            and z - data.xpos[model.body(other).id][2] > 1.5 * self.half
            for other in self.blocks if other != name
        )

    def _stacked(self, model: mujoco.MjModel, data: mujoco.MjData, contacts: Contacts,
                 masks: dict[str, np.ndarray]) -> bool:
        index = self.index(model)
        order = self.order()
        if not contacts.touching(masks[order[0]], index.table):
            return False
        for below, above in itertools.pairwise(order):
            lo, hi = data.xpos[model.body(below).id], data.xpos[model.body(above).id]
            if not (contacts.touching(masks[below], masks[above])
                    and hi[2] - lo[2] > 1.5 * self.half
                    and np.linalg.norm(hi[:2] - lo[:2]) < self.half):
                return False
        return all(
            not contacts.touching(masks[n], index.robot)
            and body_speed(model, data, model.body(n).id) < self.rest_speed
            for n in self.blocks
        )

    def success(self, model: mujoco.MjModel, data: mujoco.MjData) -> bool:
        return self._stacked(model, data, Contacts.read(model, data), self._masks)

    def metrics(self) -> dict:
        return {
            "time_s": self._elapsed,
            "success": self._success,
            "scale_uses": self.scale.uses,
            "scale_placements": self.scale.placements,
            "topples": self.topples,
            "masses_kg": self.masses.tolist(),
        }
