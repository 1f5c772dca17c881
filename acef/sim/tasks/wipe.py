"""robosuite's Wipe: a path of dirt markers on the table, removed by pressing the tool over them.

Numbers from robosuite 1.5.2 `environments/manipulation/wipe.py` (DEFAULT_WIPE_CONFIG) and
`models/arenas/wipe_arena.py`: a 0.5 × 0.8 m table whose top is at 0.9 m, 0.56 m in front of
the robot base; 100 markers of 0.04 m diameter on a random walk of 5 mm steps (the heading
turns by N(0, 0.5) rad with probability 0.3 per step, and again whenever a step would leave
the area), inside `coverage_factor` 0.6 of the table; table friction (0.03, 0.005, 1e-4);
contact counts from 1 N; 60 N is robosuite's excess force; robosuite's contact settings
(elliptic cones, impratio 20). Success: all markers wiped.

Terminations, as robosuite's `_check_terminated`: the arm (any robot geom but the gripper's)
touching the table, or an arm joint within 0.1 rad of its limit, ends the episode, and
markers count only on steps with neither (robosuite's reward skips wiping then). The paper
names the joint limit as Wipe's main failure (pressing so hard that the second-to-last joint
buckles). `failure` says which ended the episode.

Differences: robosuite wipes with a dedicated flat tool and counts a marker when its centre
lies under the tool's rectangle; here the robot keeps its own gripper (as in the paper's
marker-erasing task) and a marker is wiped when a robot↔table contact point lies within
`wipe_radius` of it while the robot presses with at least `contact_threshold`. The table geom
gets contact priority so that its low friction, not the finger pads' high one, applies.
"""

from __future__ import annotations

from types import SimpleNamespace

import mujoco
import numpy as np

from acef.robots.scene import TABLE, TableLayout
from acef.sim.tasks.base import Contacts, TaskBase, use_robosuite_contacts

WIPE_LAYOUT = TableLayout(table_size=(0.5, 0.8, 0.05), table_height=0.9)
JOINT_LIMIT_MARGIN = 0.1  # rad: robosuite's `check_q_limits` tolerance
ARM_COLLISION = "arm-table collision"


class Wipe(TaskBase):
    name = "wipe"
    instructions = "Wipe the markings off the table, pressing along them."

    def __init__(
        self,
        layout: TableLayout | None = None,
        num_markers: int = 100,
        line_width: float = 0.04,
        coverage_factor: float = 0.6,
        table_friction: tuple[float, float, float] = (0.03, 0.005, 0.0001),
        contact_threshold: float = 1.0,
        excess_force: float = 60.0,
        wipe_radius: float = 0.03,
        success_fraction: float = 1.0,
        joint_limit_margin: float = JOINT_LIMIT_MARGIN,
    ):
        super().__init__(layout or WIPE_LAYOUT)
        self.num_markers = num_markers
        self.line_width = line_width
        self.area = self.layout.table_size[:2]
        self.coverage_factor = coverage_factor
        self.table_friction = table_friction
        self.contact_threshold = contact_threshold
        self.excess_force = excess_force
        self.wipe_radius = wipe_radius
        self.success_fraction = success_fraction
        self.joint_limit_margin = joint_limit_margin
        self.markers = np.zeros((num_markers, 2))
        self.wiped = np.zeros(num_markers, dtype=bool)
        self._geoms = np.zeros(0, dtype=int)
        self._excess_s = 0.0
        self._max_force = 0.0
        self._previous = 0.0

    def brief(self) -> SimpleNamespace:
        facts = super().brief()
        facts.num_markers = self.num_markers
        return facts

    def build(self, scene: mujoco.MjSpec, rng: np.random.Generator) -> None:
        use_robosuite_contacts(scene)
        table = scene.geom(TABLE)
        table.friction = list(self.table_friction)
        table.priority = 1
        for i in range(self.num_markers):
            scene.worldbody.add_geom(
                name=f"marker{i}", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                size=[self.line_width / 2, 0.001, 0], pos=[0, 0, self.table_top + 0.001],
                contype=0, conaffinity=0, group=1, rgba=[0.35, 0.25, 0.1, 1],
            )

    def _limits(self) -> np.ndarray:
        return np.array(self.area) / 2 * self.coverage_factor - self.line_width / 2

    def _path(self, rng: np.random.Generator) -> np.ndarray:
        """robosuite's WipeArena random walk (one cluster)."""
        limit = self._limits()
        direction = rng.uniform(-np.pi, np.pi)
        pos = np.array([rng.uniform(-limit[0], limit[0]), rng.uniform(-limit[1], limit[1])])
        path = []
        for _ in range(self.num_markers):
            path.append(pos)
            if rng.uniform(0, 1) > 0.7:
                direction += rng.normal(0, 0.5)
            new = pos + 0.005 * np.array([np.sin(direction), np.cos(direction)])
            while np.any(np.abs(new) >= limit):
                direction += rng.normal(0, 0.5)
                new = pos + 0.005 * np.array([np.sin(direction), np.cos(direction)])
            pos = new
        return np.array(path)

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
        self._geoms = np.array([model.geom(f"marker{i}").id for i in range(self.num_markers)])
        self.markers = self._path(rng)
        model.geom_pos[self._geoms, :2] = self.markers
        model.geom_rgba[self._geoms, 3] = 1.0
        self.wiped[:] = False
        self._excess_s = 0.0
        self._max_force = 0.0
        mujoco.mj_forward(model, data)
        self._start_clock(data)
        self._previous = float(data.time)

    def unsafe(self, model: mujoco.MjModel, data: mujoco.MjData, contacts: Contacts) -> str | None:
        """What robosuite terminates a Wipe episode for, now: an arm link on the table, or an
        arm joint within `joint_limit_margin` of its limit; None when neither."""
        index = self.index(model)
        if contacts.touching(index.arm, ~index.robot):
            return ARM_COLLISION
        joints = index.arm_joints
        q = data.qpos[model.jnt_qposadr[joints]]
        low, high = model.jnt_range[joints, 0], model.jnt_range[joints, 1]
        near = (q <= low + self.joint_limit_margin) | (q >= high - self.joint_limit_margin)
        if near.any():
            joint = model.joint(int(joints[np.argmax(near)])).name.removeprefix("robot/")
            return f"joint limit ({joint})"
        return None

    def _update(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        # time since the last update: updates run every `period`, not every physics step
        elapsed, self._previous = float(data.time) - self._previous, float(data.time)
        if self.failure is not None:
            return
        index = self.index(model)
        contacts = Contacts.read(model, data)
        force = float(np.linalg.norm(contacts.force_on(index.robot, index.table)))
        self._max_force = max(self._max_force, force)
        if force > self.excess_force:
            self._excess_s += elapsed
        self.failure = self.unsafe(model, data, contacts)
        if self.failure is not None or force < self.contact_threshold:
            return
        points = contacts.points(contacts.between(index.robot, index.table))[:, :2]
        gap = np.linalg.norm(self.markers[:, None, :] - points[None, :, :], axis=2)
        newly = ~self.wiped & np.any(gap <= self.wipe_radius, axis=1)
        if newly.any():
            self.wiped |= newly
            model.geom_rgba[self._geoms[newly], 3] = 0.0  # robosuite hides wiped markers too

    @property
    def wiped_fraction(self) -> float:
        return float(self.wiped.mean())

    def success(self, model: mujoco.MjModel, data: mujoco.MjData) -> bool:
        return self.failure is None and self.wiped_fraction >= self.success_fraction

    def metrics(self) -> dict:
        return {
            "time_s": self._elapsed,
            "success": self.failure is None and self.wiped_fraction >= self.success_fraction,
            "wiped_fraction": self.wiped_fraction,
            "max_force_N": self._max_force,
            "excess_force_s": self._excess_s,
            "failure": self.failure,
        }
