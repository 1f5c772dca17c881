"""What a simulated operator perceives: camera views as snapshots, the force on the handle.

The operator never holds the simulator. What the cameras show reaches it as a `View`, a
snapshot of plain values taken by the simulation (`acef.sim.cameras`) when the operator is
about to decide: the poses of the bodies and geoms the cameras draw, the read-outs shown in the
scene, the tool, and whether the lights are on. `Vision` degrades a view as a person watching a
camera feed would: a per-object misjudgement drawn once (depth from a monocular view is the
worst) and a little jitter per look; in the dark only what was seen before remains. Touch is
the force felt at the handle, low-pass filtered as a hand feels it, judged with a Weber
fraction.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

TOOL = "robot tool"  # the name a person's misjudgement of the tool is kept under


@dataclass(frozen=True)
class VisionNoise:
    """Standard deviations of a person's visual estimates from the camera views (m, rad)."""

    lateral: float = 0.004
    depth: float = 0.006
    yaw: float = 0.05
    jitter: float = 0.001


@dataclass(frozen=True)
class Sighting:
    """A seen object: position in the robot's base frame (m) and yaw about vertical (rad)."""

    position: np.ndarray
    yaw: float


@dataclass(frozen=True)
class Shown:
    """Named things in a camera view: `index` (name → row, the same for every view of a
    scene), their positions (robot base frame), whether each is drawn now, and per row an
    extra (a body's yaw, a geom's owner body)."""

    index: dict[str, int]
    positions: np.ndarray
    shown: np.ndarray
    extra: list = field(default_factory=list)

    def get(self, name: str) -> tuple[np.ndarray, object] | None:
        row = self.index.get(name)
        if row is None or not self.shown[row]:
            return None
        return self.positions[row], self.extra[row]


NOTHING = Shown({}, np.zeros((0, 3)), np.zeros(0, dtype=bool))


@dataclass(frozen=True)
class View:
    """One snapshot of what the cameras show, in the robot's base frame (true values):
    `bodies` (yaw as the extra), named `geoms` (owner body as the extra), `readouts` (values
    displayed in the scene, e.g. a balance's tilt) and the robot's `tool`. In the dark
    nothing is shown and `tool` is None."""

    time: float
    lit: bool
    bodies: Shown = NOTHING
    geoms: Shown = NOTHING
    readouts: dict[str, float] = field(default_factory=dict)
    tool: np.ndarray | None = None


class Vision:
    """A person's noisy reading of the latest `View`; `base` is where the robot stands (world),
    which a person knows, so the task's public layout (world numbers) maps to what they see.

    `look` gives the last sighting of a body when it is not in view (moved since, perhaps);
    `sees` says whether it is in view now.
    """

    def __init__(self, base: np.ndarray, rng: np.random.Generator,
                 noise: VisionNoise | None = None):
        self.base = np.asarray(base, dtype=float).copy()
        self.rng = rng
        self.noise = noise or VisionNoise()
        self._bias: dict[str, tuple[np.ndarray, float]] = {}
        self.view = View(0.0, lit=False)
        self._last_seen: dict[str, tuple[np.ndarray, float]] = {}
        self._remembered = View(0.0, lit=False)

    def observe(self, view: View) -> None:
        """A new snapshot from the cameras; what a lit view shows is remembered as last seen."""
        if self.view.lit and not view.lit:
            b = self.view.bodies  # the lights went out: keep the last lit view's bodies
            self._last_seen.update({n: (b.positions[r].copy(), b.extra[r])
                                    for n, r in b.index.items() if b.shown[r]})
        self.view = view

    @property
    def lit(self) -> bool:
        return self.view.lit

    def sees(self, body: str) -> bool:
        return self.view.bodies.get(body) is not None

    def _bias_of(self, name: str) -> tuple[np.ndarray, float]:
        """The person's persistent misjudgement of `name` (a body or a feature)."""
        if name not in self._bias:
            n = self.noise
            offset = self.rng.normal(0.0, [n.lateral, n.lateral, n.depth])
            self._bias[name] = (offset, float(self.rng.normal(0.0, n.yaw)))
        return self._bias[name]

    def _perceive(self, name: str, position: np.ndarray, yaw: float) -> Sighting:
        offset, yaw_error = self._bias_of(name)
        jitter = self.rng.normal(0.0, self.noise.jitter, 3)
        return Sighting(position + offset + jitter, float(yaw) + yaw_error)

    def look(self, body: str) -> Sighting | None:
        """Where `body` seems to be now, or where it was last seen, or None."""
        pose = self.view.bodies.get(body) or self._last_seen.get(body)
        return None if pose is None else self._perceive(body, *pose)

    def point(self, world_point: np.ndarray, body: str) -> np.ndarray:
        """A known feature on `body` (e.g. a painted line's end, from the task's brief) as
        seen: in the robot's base frame with that body's misjudgement."""
        offset, _ = self._bias_of(body)
        return np.asarray(world_point, dtype=float) - self.base + offset

    def tcp(self) -> np.ndarray | None:
        """Where the robot's tool seems to be (in view of both cameras), None in the dark."""
        if self.view.tool is None:
            return None
        offset, _ = self._bias_of(TOOL)
        return self.view.tool + offset + self.rng.normal(0.0, self.noise.jitter, 3)

    def geom_position(self, geom: str) -> np.ndarray | None:
        """A drawn geom's position with its owner body's misjudgement, None if not in view."""
        seen = self.view.geoms.get(geom)
        if seen is None:
            return None
        position, body = seen
        return position + self._bias_of(str(body))[0]

    def surface_height(self, world_z: float, name: str = "table") -> float:
        """The seen height (robot base frame) of a still surface at `world_z` (known from the
        task's brief; remembered in the dark: it does not move)."""
        return float(self.point(np.array([0.0, 0.0, world_z]), name)[2])

    def read_sensor(self, name: str) -> float | None:
        """A read-out shown in the scene (e.g. the balance's tilt), if it can be seen now."""
        return self.view.readouts.get(name)


class Touch:
    """The force the hand feels on the handle, in the robot's axes, as a hand perceives it.

    `felt` is the low-pass filtered force (time constant `tau` s); `judge` gives a perceived
    magnitude of a held force with multiplicative Weber noise, as when comparing weights.
    `weber` is also the person's own sense of that uncertainty.
    """

    def __init__(self, to_robot: np.ndarray, rng: np.random.Generator, tau: float = 0.03,
                 weber: float = 0.08):
        self.to_robot = np.asarray(to_robot, dtype=float).reshape(3, 3)  # leader → robot axes
        self.rng = rng
        self.tau = tau
        self.weber = weber
        self.felt = np.zeros(3)

    def sense(self, felt_force_leader: np.ndarray, dt: float) -> None:
        """One physics step of the hand's sensation (leader-frame felt force in)."""
        force = self.to_robot @ felt_force_leader
        self.felt += (force - self.felt) * min(1.0, dt / self.tau)

    def judge(self, magnitude: float) -> float:
        """A perceived magnitude: the true one scaled by (1 + N(0, weber))."""
        return magnitude * (1.0 + float(self.rng.normal(0.0, self.weber)))
