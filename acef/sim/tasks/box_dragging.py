"""The paper's simulated Box Dragging: drag a weighted block by its handle up to a hidden
obstacle and let go before the block crosses it.

Paper (Experiments, "Simulated Box Dragging"): one weighted block with a handle at one end of
the table, an invisible obstacle placed at random on the other side; graded on speed,
distance from the obstacle and success (stopped before crossing the line); in the blind
condition the lights go off for the latter half of the task. The paper gives no numbers;
ours: a 12 × 12 × 5 cm block of 1.5 kg (friction 0.4 on the table: about 6 N to drag) with a
2.4 cm square, 6 cm tall handle; it starts at y = 0.25 m (±2 cm in x and y) and is dragged
towards −y; the obstacle's near face (the line) is drawn uniformly in y ∈ [−0.25, −0.05] m,
the far half of the table. The obstacle is a low ridge (1.2 cm) across the lane: physical,
so the operator feels the block stop, but low enough that pulling on regardless drags the
block over it, which is the failure the paper grades. It is in geom group 5 with alpha 0, so
no camera renders it.

`lights_on=False` is the paper's blind condition: the scene's lights and headlight go off
once the block's leading edge crosses the middle of the table (y = `dark_from_y`, where the
obstacle's half begins), for the latter half of the drag; the cameras then show nothing and
only the force cue is left. `show_line` draws
the line on the table for lit runs (off by default, as in the paper); `obstacle_visible()`
says whether the operator can see it.
"""

from __future__ import annotations

from types import SimpleNamespace

import mujoco
import numpy as np

from acef.metrics.tasks import dragging_result, stop_distance
from acef.robots.scene import TableLayout
from acef.sim.tasks.base import Contacts, TaskBase, add_box, place_free

DIRECTION = np.array([0.0, -1.0, 0.0])
HIDDEN_GROUP = 5


class BoxDragging(TaskBase):
    name = "box_dragging"
    instructions = "Drag the block by its handle along -y; let go before the hidden line."

    def __init__(
        self,
        layout: TableLayout | None = None,
        lights_on: bool = True,
        show_line: bool = False,
        mass: float = 1.5,
        friction: float = 0.4,
        half: tuple[float, float, float] = (0.06, 0.06, 0.025),
        handle_half: tuple[float, float, float] = (0.012, 0.012, 0.03),
        start: tuple[float, float] = (0.0, 0.25),
        start_jitter: float = 0.02,
        line_range: tuple[float, float] = (-0.25, -0.05),
        obstacle_height: float = 0.012,
        cross_tolerance: float = 0.002,
        reach_tolerance: float = 0.05,
        dark_from_y: float = 0.0,
    ):
        super().__init__(layout)
        self.lights_on = lights_on
        self.show_line = show_line
        self.mass = mass
        self.friction = friction
        self.half = np.asarray(half)
        self.handle_half = np.asarray(handle_half)
        self.start = np.asarray(start)
        self.start_jitter = start_jitter
        self.line_range = line_range
        self.obstacle_height = obstacle_height
        self.cross_tolerance = cross_tolerance
        self.reach_tolerance = reach_tolerance
        self.dark_from_y = dark_from_y
        self.line_y = 0.0
        self.dark_since: float | None = None  # when the lights went out (s into the trial)
        self._lights: tuple[np.ndarray, int] | None = None
        self._trajectory: list[np.ndarray] = []
        self._released = True

    def obstacle_visible(self) -> bool:
        """Whether the operator has a visual position of the obstacle (a lit, drawn line)."""
        return self.lights_on and self.show_line

    def build(self, scene: mujoco.MjSpec, rng: np.random.Generator) -> None:
        body = add_box(scene.worldbody, "drag_block", self.half, [0.45, 0.3, 0.2, 1],
                       mass=self.mass, friction=[self.friction, 0.005, 0.0001], priority=1)
        body.add_geom(name="drag_handle", type=mujoco.mjtGeom.mjGEOM_BOX,
                      size=list(self.handle_half), pos=[0, 0, self.half[2] + self.handle_half[2]],
                      mass=0.05, rgba=[0.2, 0.2, 0.2, 1])
        # Bodies, not bare world geoms: MuJoCo's collision tree is per body and built at
        # compile time, so the obstacle moves at reset through its body's position.
        length = self.half[0] + 0.25
        obstacle = scene.worldbody.add_body(
            name="drag_obstacle", pos=[0, 0, self.table_top + self.obstacle_height / 2]
        )
        obstacle.add_geom(
            name="drag_obstacle", type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[length, 0.005, self.obstacle_height / 2], group=HIDDEN_GROUP, rgba=[1, 0, 0, 0],
        )
        line = scene.worldbody.add_body(name="drag_line", pos=[0, 0, self.table_top + 0.0005])
        line.add_geom(
            name="drag_line", type=mujoco.mjtGeom.mjGEOM_BOX, size=[length, 0.002, 0.0005],
            contype=0, conaffinity=0, group=1,
            rgba=[0.9, 0.1, 0.1, 1.0 if self.show_line else 0.0],
        )

    def brief(self) -> SimpleNamespace:
        facts = super().brief()
        facts.half, facts.handle_half = self.half.copy(), self.handle_half.copy()
        facts.far_half_y = self.dark_from_y  # the obstacle is beyond (-y): the "other side"
        return facts

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
        xy = self.start + rng.uniform(-self.start_jitter, self.start_jitter, size=2)
        place_free(model, data, "drag_block", np.array([*xy, self.table_top + self.half[2]]),
                   np.array([1.0, 0, 0, 0]))
        self.line_y = float(rng.uniform(*self.line_range))
        model.body_pos[model.body("drag_obstacle").id, 1] = self.line_y - 0.005
        model.body_pos[model.body("drag_line").id, 1] = self.line_y + 0.002
        self._switch_lights(model, on=True)
        self.dark_since = None
        mujoco.mj_forward(model, data)
        self._trajectory = [self.block_position(model, data)]
        self._released = True
        self._start_clock(data)

    def _switch_lights(self, model: mujoco.MjModel, on: bool) -> None:
        """All lights and the headlight on (as built) or off."""
        if self._lights is None:
            self._lights = (model.light_active.copy(), int(model.vis.headlight.active))
        lights, headlight = self._lights
        model.light_active[:] = lights if on else 0
        model.vis.headlight.active = headlight if on else 0

    def block_position(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        return data.xpos[model.body("drag_block").id].copy()

    def distance(self, position: np.ndarray) -> float:
        """Signed distance of the block's leading edge past the line (m; > 0: crossed)."""
        return stop_distance(position, [0.0, self.line_y, 0.0], DIRECTION, float(self.half[1]))

    def _update(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        position = self.block_position(model, data)
        self._trajectory.append(position)
        self._released = self._free(model, data)
        leading_edge = position[1] - self.half[1]
        if not self.lights_on and self.dark_since is None and leading_edge < self.dark_from_y:
            self._switch_lights(model, on=False)
            self.dark_since = self._elapsed

    def _free(self, model: mujoco.MjModel, data: mujoco.MjData) -> bool:
        """The robot has let go: nothing of it touches the block or its handle."""
        index = self.index(model)
        return not Contacts.read(model, data).touching(index.geoms_named("drag_block"),
                                                      index.robot)

    def _result(self, trajectory: list[np.ndarray], released: bool) -> dict:
        result = dragging_result(trajectory, [0.0, self.line_y, 0.0], DIRECTION,
                                 float(self.half[1]))
        result["success"] = bool(
            released
            and result["max_distance_m"] <= self.cross_tolerance
            and result["final_distance_m"] >= -self.reach_tolerance
        )
        return result

    def success(self, model: mujoco.MjModel, data: mujoco.MjData) -> bool:
        """Released, never past the line (within `cross_tolerance`), and brought close to it."""
        trajectory = [*self._trajectory, self.block_position(model, data)]
        return bool(self._result(trajectory, self._free(model, data))["success"])

    def metrics(self) -> dict:
        result = self._result(self._trajectory, self._released)
        return {
            "time_s": self._elapsed,
            "success": result["success"],
            "stop_distance_m": result["final_distance_m"],
            "max_distance_m": result["max_distance_m"],
            "released": self._released,
            "line_y_m": self.line_y,
            "lights_on": self.lights_on,
            "dark_since_s": self.dark_since,
        }
