"""The paper's simulated Table Mopping: press the end effector along a line, edge to edge, at
steady speed and pressure; two layouts, the line left to right or near to far.

Paper (Experiments, "Simulated Table Mopping"): graded on speed and force consistency, "the
variation in normal forces experienced by the table". Ours: the true normal force is the
vertical force of robot↔table contacts, summed every physics step and averaged over 10 ms
windows; its statistics come from `acef.metrics.tasks.force_consistency`, over all pressing
samples and again without the touchdown (the first `touchdown_s` = 0.5 s after the tool
first presses, when a landing's overshoot sets the maximum). Each trial reports the counts,
means and maxima, so an experiment can pool the max/avg ratio over a condition's trials as
the paper's single figure per condition does. Speed is the mean along-line speed while
pressing on the line.

The paper gives no numbers; ours: a 2 cm wide painted strip (no collision), left_right from
y = −0.3 to 0.3 m at x = 0, forward_backward from x = −0.25 to 0.15 m at y = 0 (the Panda's
reach with the tool pointing down). A part of the line counts as covered when the TCP passes
over it (within 3 cm sideways) while pressing with at least 1 N; success is 95 % covered.
The table gets contact priority with friction 0.5, so that the finger pads' friction of 2
does not decide the stroke.
"""

from __future__ import annotations

from types import SimpleNamespace

import mujoco
import numpy as np

from acef.errors import InputError
from acef.metrics.tasks import force_consistency, mean_sd
from acef.robots.scene import TABLE, TableLayout
from acef.sim.tasks.base import Contacts, SceneIndex, TaskBase

LINES = {
    "left_right": ((0.0, -0.3), (0.0, 0.3)),
    "forward_backward": ((-0.25, 0.0), (0.15, 0.0)),
}


class LineTracker:
    """Coverage, passes, speed and normal force of the TCP pressing along a painted line.

    Coverage is the share of `resolution`-long pieces of the line the TCP pressed on.
    """

    def __init__(
        self,
        start: tuple[float, float],
        end: tuple[float, float],
        name: str = "mop_line",
        width: float = 0.02,
        tolerance: float = 0.03,
        min_force: float = 1.0,
        resolution: float = 0.01,
        end_zone: float = 0.05,
        window: float = 0.01,
        touchdown_s: float = 0.5,
    ):
        self.start = np.asarray(start, dtype=float)
        self.end = np.asarray(end, dtype=float)
        self.name = name
        self.width = width
        self.tolerance = tolerance
        self.min_force = min_force
        self.end_zone = end_zone
        self.window = window
        self.touchdown_s = touchdown_s
        self.length = float(np.linalg.norm(self.end - self.start))
        self.axis = (self.end - self.start) / self.length
        self.covered = np.zeros(max(1, round(self.length / resolution)), dtype=bool)
        self.passes = 0
        self._last_end = -1
        self._forces: list[float] = []
        self._after_touchdown: list[float] = []
        self._first_press: float | None = None
        self._speeds: list[float] = []
        self._previous: tuple[float, np.ndarray] | None = None
        self._window_start: float | None = None
        self._impulse = 0.0
        self._steps = 0

    def build(self, scene: mujoco.MjSpec, table_top: float) -> None:
        centre = (self.start + self.end) / 2
        yaw = float(np.arctan2(self.axis[1], self.axis[0]))
        scene.worldbody.add_geom(
            name=self.name, type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[self.length / 2, self.width / 2, 0.0005],
            pos=[*centre, table_top + 0.0005], quat=[np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)],
            contype=0, conaffinity=0, group=1, rgba=[0.1, 0.3, 0.9, 1],
        )

    def reset(self) -> None:
        self.covered[:] = False
        self.passes = 0
        self._last_end = -1
        self._forces, self._after_touchdown, self._speeds = [], [], []
        self._first_press = None
        self._previous = None
        self._window_start, self._impulse, self._steps = None, 0.0, 0

    def update(self, time: float, tcp: np.ndarray, normal_force: float) -> None:
        """One physics step: TCP world position and the table's normal force on the robot (N).

        A fingertip sliding on the table chatters (contact on and off every few steps), so
        the force is averaged over `window` s (the impulse per window, as a force plate of
        100 Hz bandwidth would read it) and each window is one sample of force, coverage and
        speed.
        """
        if self._window_start is None:
            self._window_start = time
        self._impulse += normal_force
        self._steps += 1
        if time - self._window_start >= self.window - 1e-9:
            self._sample(time, tcp, self._impulse / self._steps)
            self._window_start, self._impulse, self._steps = time, 0.0, 0

    def _sample(self, time: float, tcp: np.ndarray, force: float) -> None:
        rel = tcp[:2] - self.start
        s = float(rel @ self.axis) / self.length
        lateral = abs(float(rel @ np.array([-self.axis[1], self.axis[0]])))
        on_line = -0.02 <= s <= 1.02 and lateral <= self.tolerance
        pressing = force >= self.min_force
        if pressing:
            self._forces.append(force)
            if self._first_press is None:
                self._first_press = time
            if time - self._first_press >= self.touchdown_s:
                self._after_touchdown.append(force)
        if not (on_line and pressing):
            self._previous = None
            return
        self.covered[min(int(np.clip(s, 0, 1) * self.covered.size), self.covered.size - 1)] = True
        if self._previous is not None:
            step = (tcp[:2] - self._previous[1][:2]) @ self.axis
            self._speeds.append(abs(float(step)) / (time - self._previous[0]))
        at_end = 0 if s <= self.end_zone else 1 if s >= 1 - self.end_zone else -1
        if at_end >= 0 and at_end != self._last_end:
            self.passes += int(self._last_end >= 0)
            self._last_end = at_end
        self._previous = (time, tcp.copy())

    @property
    def coverage(self) -> float:
        return float(self.covered.mean())

    def summary(self) -> dict:
        """Coverage, passes, along-line speed (mean, sd) and normal-force consistency, with and
        without the touchdown."""
        out: dict = {"coverage": self.coverage, "passes": self.passes}
        if len(self._speeds) > 1:
            out["speed_mean_m_s"], out["speed_sd_m_s"] = mean_sd(self._speeds)
        if len(self._forces) > 1:
            out["force"] = force_consistency(self._forces)
        if len(self._after_touchdown) > 1:
            out["force_after_touchdown"] = force_consistency(self._after_touchdown)
        return out


def normal_force(contacts: Contacts, index: SceneIndex) -> float:
    """Vertical force of the table on the robot (N, ≥ 0 when pressing)."""
    return float(contacts.force_on(index.robot, index.table)[2])


class TableMopping(TaskBase):
    name = "table_mopping"
    instructions = "Press along the painted line from edge to edge, at a steady speed and pressure."
    period = 0.0

    def __init__(
        self,
        layout: TableLayout | None = None,
        direction: str = "left_right",
        table_friction: float = 0.5,
        coverage_threshold: float = 0.95,
    ):
        super().__init__(layout)
        if direction not in LINES:
            raise InputError(f"direction must be one of {sorted(LINES)}, got '{direction}'")
        self.direction = direction
        self.table_friction = table_friction
        self.coverage_threshold = coverage_threshold
        self.line = LineTracker(*LINES[direction])

    def brief(self) -> SimpleNamespace:
        facts = super().brief()
        facts.line = SimpleNamespace(start=self.line.start.copy(), end=self.line.end.copy())
        return facts

    def build(self, scene: mujoco.MjSpec, rng: np.random.Generator) -> None:
        table = scene.geom(TABLE)
        table.friction = [self.table_friction, 0.005, 0.0001]
        table.priority = 1
        self.line.build(scene, self.table_top)

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
        """Nothing is random here: the line is the layout; only the metrics restart."""
        self.line.reset()
        self._start_clock(data)

    def _update(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        index = self.index(model)
        force = normal_force(Contacts.read(model, data), index)
        self.line.update(float(data.time), index.tcp(data), force)

    def success(self, model: mujoco.MjModel, data: mujoco.MjData) -> bool:
        return self.line.coverage >= self.coverage_threshold

    def metrics(self) -> dict:
        return {
            "time_s": self._elapsed,
            "success": self.line.coverage >= self.coverage_threshold,
            "direction": self.direction,
            **self.line.summary(),
        }
