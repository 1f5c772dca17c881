"""What every task shares: the `Task` protocol, contact bookkeeping and object builders.

A task only adds things to the scene and reads the physics; it never drives the robot, so the
same task runs under a scripted driver, the simulated operator or a human on the leader arm.
Call order: `build` on the scene's MjSpec, compile (e.g. `SimFollower(spec, scene=scene)`),
then `reset` after every follower reset (which restores the model's default object poses),
then `step_metrics` once per physics step.
"""

from __future__ import annotations

import itertools
from types import SimpleNamespace
from typing import Protocol, runtime_checkable

import mujoco
import numpy as np

from acef.robots.model import GRIPPER_PREFIX, TCP_SITE
from acef.robots.scene import ROBOT_PREFIX, TABLE, TableLayout
from acef.sim.contact import Contacts


@runtime_checkable
class Task(Protocol):
    """The interface the teleop loop, the operator and the tests see."""

    name: str

    def build(self, scene: mujoco.MjSpec, rng: np.random.Generator) -> None:
        """Add objects, sites and sensors; draw what is structural (sizes)."""

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
        """Draw this trial's initial conditions (poses, masses) and clear the metrics."""

    def step_metrics(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Accumulate the metrics; call once per physics step."""

    def success(self, model: mujoco.MjModel, data: mujoco.MjData) -> bool: ...

    def metrics(self) -> dict: ...

    def contact_force(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """(3,) world-frame force that everything else exerts on the robot (N)."""


class SceneIndex:
    """Which geoms are the robot, its fingers, the table: found once per compiled model."""

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        tcp_body = int(model.site_bodyid[model.site(ROBOT_PREFIX + TCP_SITE).id])
        self.tcp_site = model.site(ROBOT_PREFIX + TCP_SITE).id
        robot_root = int(model.body_rootid[tcp_body])
        geom_body = model.geom_bodyid
        self.robot = model.body_rootid[geom_body] == robot_root
        self.finger = np.array([self._finger_of(int(b)) for b in geom_body])
        self.table = self.geoms_of(model.body(TABLE).id)
        self.world = geom_body == 0
        gripper = ROBOT_PREFIX + GRIPPER_PREFIX
        names = [model.body(b).name for b in range(model.nbody)]
        in_gripper = np.array([n.startswith(gripper) for n in names])
        in_robot = np.array([n.startswith(ROBOT_PREFIX) for n in names])
        self.arm = self.robot & ~in_gripper[geom_body]  # robosuite's robot model, not its gripper
        arm_body = in_robot & ~in_gripper
        self.arm_joints = np.flatnonzero(arm_body[model.jnt_bodyid] & (model.jnt_limited > 0))

    def _finger_of(self, body: int) -> int:
        """The top-most jointed gripper body above `body` (a finger), or -1 (palm, arm, world).

        Contacts on two different fingers are a grasp, whatever the gripper's geometry.
        """
        finger = -1
        gripper = ROBOT_PREFIX + GRIPPER_PREFIX
        while body > 0 and self.model.body(body).name.startswith(gripper):
            if self.model.body_jntnum[body] > 0:
                finger = body
            body = int(self.model.body_parentid[body])
        return finger

    def geoms_of(self, *bodies: int) -> np.ndarray:
        """Boolean geom mask of the given bodies."""
        return np.isin(self.model.geom_bodyid, bodies)

    def geoms_named(self, *names: str) -> np.ndarray:
        return self.geoms_of(*(self.model.body(n).id for n in names))

    def grasped(self, contacts: Contacts, obj: np.ndarray) -> bool:
        """Squeezed between two fingers: both touch it and push from opposite sides.

        robosuite's `_check_grasp` asks only for contact with both finger pads; the opposing
        pushes keep a sideways shove with closed fingertips from counting as a grasp.
        """
        pushes: dict[int, np.ndarray] = {}
        for i in contacts.between(self.robot, obj):
            g1, g2 = int(contacts.geom1[i]), int(contacts.geom2[i])
            finger_geom, sign = (g1, 1.0) if self.finger[g1] >= 0 else (g2, -1.0)
            finger = int(self.finger[finger_geom])
            if finger >= 0:  # the contact normal points from geom1 to geom2
                normal = sign * contacts.data.contact.frame[i, :3]
                pushes[finger] = pushes.get(finger, np.zeros(3)) + normal
        directions = [p / np.linalg.norm(p) for p in pushes.values() if np.linalg.norm(p) > 0]
        return any(float(a @ b) < -0.5 for a, b in itertools.combinations(directions, 2))

    def tcp(self, data: mujoco.MjData) -> np.ndarray:
        """TCP position in the world frame."""
        return data.site_xpos[self.tcp_site].copy()


class TaskBase:
    """Scene index caching, the robot's contact force, the clock and metric decimation.

    Metrics that watch for events (a block placed, a block fallen) are evaluated every `period`
    seconds of simulated time rather than every physics step: 100 Hz catches every such event
    and keeps the task's cost well below the physics'. Set `period = 0` for every step.

    `failure` names what ended an episode early (robosuite's terminations, e.g. Wipe's joint
    limit); a trial stops there. `brief()` is what an operator is told about the task: names,
    sizes and the goal, never the hidden state (masses, the obstacle) nor the simulator.
    """

    name = "task"
    instructions = ""  # one line for the person in the loop, shown in the live view
    period = 0.01

    def __init__(self, layout: TableLayout | None = None):
        self.layout = layout or TableLayout()
        self._index: SceneIndex | None = None
        self._t0 = 0.0
        self._elapsed = 0.0
        self._last_update = -np.inf
        self.failure: str | None = None

    def brief(self) -> SimpleNamespace:
        """The task's public description, a plain copy (subclasses add their facts)."""
        return SimpleNamespace(name=self.name, table_top=self.table_top)

    def index(self, model: mujoco.MjModel) -> SceneIndex:
        if self._index is None or self._index.model is not model:
            self._index = SceneIndex(model)
        return self._index

    def contact_force(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """The true external force on the robot: all robot↔non-robot contacts, world frame."""
        index = self.index(model)
        return Contacts.read(model, data).force_on(index.robot, ~index.robot)

    def step_metrics(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self._elapsed = float(data.time) - self._t0
        if data.time - self._last_update >= self.period - 1e-9:
            self._last_update = float(data.time)
            self._update(model, data)

    def finish(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """A last metric update at the end of a trial, so `metrics` describes the final state
        (the periodic update may be up to one `period` old)."""
        if data.time > self._last_update:
            self._elapsed = float(data.time) - self._t0
            self._last_update = float(data.time)
            self._update(model, data)

    def _update(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """The task's own metric update, at most once per `period`."""

    def _start_clock(self, data: mujoco.MjData) -> None:
        self._t0 = float(data.time)
        self._elapsed = 0.0
        self._last_update = -np.inf
        self.failure = None

    @property
    def table_top(self) -> float:
        return self.layout.table_top


def use_robosuite_contacts(scene: mujoco.MjSpec) -> None:
    """robosuite's contact settings (its `base.xml`): elliptic friction cones, impratio 20,
    so that grasps slip, and tools slide, as in robosuite's own tasks."""
    scene.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    scene.option.impratio = 20.0


def yaw_quat(yaw: float) -> np.ndarray:
    """wxyz quaternion of a rotation about world z."""
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def add_box(
    parent: mujoco.MjsBody,
    name: str,
    half: np.ndarray | list[float],
    rgba: list[float],
    mass: float | None = None,
    free: bool = True,
    **geom: object,
) -> mujoco.MjsBody:
    """A box body (free-floating by default) whose one geom carries the body's name.

    Without `mass` the geom uses MuJoCo's default density (1000 kg/m³, robosuite's too).
    """
    body = parent.add_body(name=name)
    if free:
        body.add_freejoint(name=name)
    box = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half), rgba=rgba,
                        **geom)
    if mass is not None:
        box.mass = mass
    return body


def place_free(
    model: mujoco.MjModel, data: mujoco.MjData, body: str, pos: np.ndarray, quat: np.ndarray
) -> None:
    """Set a free body's pose and stop it."""
    joint = model.body(body).jntadr[0]
    qadr, vadr = model.jnt_qposadr[joint], model.jnt_dofadr[joint]
    data.qpos[qadr : qadr + 3] = pos
    data.qpos[qadr + 3 : qadr + 7] = quat
    data.qvel[vadr : vadr + 6] = 0.0


def set_masses(model: mujoco.MjModel, masses: dict[int, float]) -> None:
    """Change rigid bodies' masses at run time, scaling their inertia (exact for a fixed shape).

    The constraint solver scales its softness by the bodies' inverse weights, which MuJoCo
    computes at compile time; stale ones make heavier blocks sink into and burst out of
    contacts, so they are recomputed (on scratch data: the caller's state is kept).
    """
    for body, mass in masses.items():
        model.body_inertia[body] *= mass / model.body_mass[body]
        model.body_mass[body] = mass
    mujoco.mj_setConst(model, mujoco.MjData(model))


def sample_xy(
    rng: np.random.Generator,
    x_range: tuple[float, float],
    y_range: tuple[float, float],
    radii: list[float],
    keep_out: list[tuple[float, float, float]] | None = None,
) -> np.ndarray:
    """Non-overlapping (x, y) centres for discs of `radii`, as robosuite's UniformRandomSampler.

    `keep_out` holds (x, y, r) discs to avoid (e.g. a scale). Raises after 5000 tries per object.
    """
    placed: list[tuple[float, float, float]] = list(keep_out or [])
    out = []
    for r in radii:
        for _ in range(5000):
            x, y = rng.uniform(*x_range), rng.uniform(*y_range)
            if all(np.hypot(x - px, y - py) > r + pr for px, py, pr in placed):
                break
        else:
            raise RuntimeError(f"cannot place an object of radius {r} in x {x_range}, y {y_range}")
        placed.append((x, y, r))
        out.append((x, y))
    return np.array(out)


def body_speed(model: mujoco.MjModel, data: mujoco.MjData, body: int) -> float:
    """Linear speed of a free body (m/s)."""
    vadr = model.jnt_dofadr[model.body_jntadr[body]]
    return float(np.linalg.norm(data.qvel[vadr : vadr + 3]))
