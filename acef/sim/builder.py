"""The whole system in simulation, for the free-space demo and every task alike.

`build_sim_teleop` wires the same `TeleopLoop` that runs on hardware to simulated parts: the
robot's scene (with a task's objects when one is given), the simulated leader with a simulated
operator's hand on it, and the operator's wrist IMU. Demos, tests, experiments and recordings
all exercise the real data path without a person or a robot.

The operator is either a `ScriptedPlan` (a fixed path in the robot frame, as in the demo and
the ablation) or a `TaskOperator` (the task's strategy, with or without the sense of touch).
Either way it reaches the follower only through the leader's handle, the IMU and the trigger,
or, with `hand_input="glove"` on a robot with a dexterous hand, the glove (`acef.sim.glove`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from acef.errors import InputError
from acef.feedback.spring import FeedbackConfig
from acef.ik.solver import AugmentedIK
from acef.leader.sim import SimulatedLeader
from acef.operator.hand import Hand, HandImpedance
from acef.operator.imu import SimulatedImu
from acef.operator.perception import Touch, Vision, VisionNoise
from acef.operator.reactive import ReactiveOperator
from acef.operator.script import HandScript, ReactivePause, Segment
from acef.operator.scripted import ScriptedOperator
from acef.operator.strategies import SENSES, behaviour_for
from acef.retarget.workspace import Clutch, WorkspaceMap
from acef.robots.registry import get_spec
from acef.robots.scene import build_scene, portable_scene_xml
from acef.robots.spec import RobotSpec
from acef.sim.contact import ContactForce
from acef.sim.follower import SimFollower
from acef.sim.glove import SimGloveStream, sim_glove_hand
from acef.sim.rig import SimLeaderRig, SimOperator
from acef.sim.tasks import TaskBase, make_task
from acef.teleop.interfaces import Follower
from acef.teleop.loop import TeleopLoop

LEADER_REACH_FLOOR = 0.03  # the lowest comfortable tip height above the leader's table (m)
TABLE_MARGIN = 0.08  # how far below the table top the operator must be able to press (m)
SCALE = 1.5  # leader → robot workspace scale
HAND_INPUTS = ("trigger", "glove")  # how the operator's hand drives the end effector

RobotWaypoints = list[tuple[float, np.ndarray, str, float]]  # duration, TCP point, label, grip
Plan = Callable[[np.ndarray, float], RobotWaypoints]  # (home TCP, table top) in the base frame


def start_tip(home_tcp: np.ndarray, table_top: float, scale: float) -> np.ndarray:
    """Where the operator's hand starts on the leader: high enough that the robot's home
    height above the table, plus a pressing margin, fits in the leader's downward travel."""
    height = LEADER_REACH_FLOOR + (home_tcp[2] - table_top + TABLE_MARGIN) / scale
    return np.array([0.16, 0.0, height])


@dataclass(frozen=True)
class ScriptedPlan:
    """An operator following `plan` (robot-frame waypoints), holding still while the felt
    force exceeds `pause_threshold` N if given."""

    plan: Plan
    pause_threshold: float | None = None


@dataclass(frozen=True)
class TaskOperator:
    """An operator solving the task with `senses` ("force": touch and sight; "vision")."""

    senses: str = "force"
    vision_noise: VisionNoise | None = None

    def __post_init__(self) -> None:
        if self.senses not in SENSES:
            raise InputError(f"unknown operator senses '{self.senses}'; valid: "
                             f"{', '.join(SENSES)}")


@dataclass
class SimTeleop:
    loop: TeleopLoop
    rig: SimLeaderRig
    operator: SimOperator
    follower: SimFollower
    workspace: WorkspaceMap
    contact: ContactForce
    home_tcp: np.ndarray
    feedback: FeedbackConfig
    task: TaskBase | None = None
    senses: str | None = None  # the task operator's senses; None for a scripted plan
    model_xml: str | None = None  # with `portable`: the text the follower's model came from
    glove: SimGloveStream | None = None  # with hand_input="glove": the person's glove stream

    def close(self) -> None:
        """Stop the glove stream's reader and emulator (if any)."""
        if self.glove is not None:
            self.glove.close()

    def __enter__(self) -> SimTeleop:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def duration(self) -> float | None:
        """How long the scripted plan runs (s); None for an operator that decides."""
        return self.operator.duration


def build_sim_teleop(
    robot: RobotSpec | str,
    operator: ScriptedPlan | TaskOperator,
    task: TaskBase | str | None = None,
    *,
    feedback: FeedbackConfig | None = None,
    seed: int = 0,
    scale: float = SCALE,
    hand: HandImpedance | None = None,
    imu_noise_rad: float = 0.002,
    portable: bool = False,
    hand_input: str = "trigger",
    drive: Follower | None = None,
    **task_kwargs: object,
) -> SimTeleop:
    """A seeded simulation: the task draws its instance, the operator its person and noise.

    `hand_input="glove"` drives a dexterous hand from the person's glove (close the returned
    system, or use it as a context manager, to stop the glove's stream).

    With `portable` the follower simulates the model compiled from the scene's portable MJCF
    (`model_xml`), the text a dataset stores, so replays of a recording are exact. With
    `drive` the loop drives that follower instead (a robot server's, `acef.link`): the
    simulated one then only lends the operator its scene to plan in.
    """
    spec = get_spec(robot) if isinstance(robot, str) else robot
    if isinstance(task, str):
        task = make_task(task, **task_kwargs)
    if isinstance(operator, TaskOperator) and task is None:
        raise InputError("a task operator needs a task; give a ScriptedPlan for free space")
    if hand_input not in HAND_INPUTS:
        raise InputError(f"unknown hand input '{hand_input}'; valid: {', '.join(HAND_INPUTS)}")
    if hand_input == "glove" and spec.hand is None:
        raise InputError(f"robot '{spec.name}' has no dexterous hand for the glove; use a robot "
                         "with a [hand] in its spec, e.g. panda-inspire")
    task_rng, person_rng, glove_rng = (
        np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(3))
    scene = build_scene(spec)
    if task is not None:
        task.build(scene, task_rng)
    model_xml = None
    if portable:
        model_xml = portable_scene_xml(spec, scene)
        scene = mujoco.MjSpec.from_string(model_xml)
    follower = SimFollower(spec, scene=scene)
    if task is not None:
        task.reset(follower.model, follower.data, task_rng)
    ik = AugmentedIK(spec)
    home_tcp = ik.tcp_pose()[0]
    leader = SimulatedLeader(timestep=float(follower.model.opt.timestep))
    arm = leader.arm
    leader_home = arm.pose_for_tip(start_tip(home_tcp, follower.table_top_in_base, scale))
    leader.reset(leader_home)
    workspace = WorkspaceMap.anchored(arm.fk(leader_home), home_tcp, scale)
    clutch = Clutch(workspace)
    config = feedback or FeedbackConfig()
    if isinstance(operator, ScriptedPlan):
        person: SimOperator = scripted_operator(operator, workspace, arm.fk(leader_home),
                                                follower.table_top_in_base, home_tcp, hand)
        imu_seed = seed
    else:
        person = ReactiveOperator(
            Hand(hand), arm, clutch, arm.fk(leader_home),
            Vision(follower.model, follower.data, follower.base, person_rng,
                   operator.vision_noise, lit=bool(getattr(task, "lights_on", True))),
            Touch(workspace, person_rng), behaviour_for(task, operator.senses), person_rng,
        )
        imu_seed = int(person_rng.integers(1 << 30))
    rig = SimLeaderRig(leader, person)
    imu = SimulatedImu(rig.orientation, lambda: leader.time, noise_rad=imu_noise_rad,
                       seed=imu_seed)
    glove, stream = (sim_glove_hand(spec, person.grip, lambda: leader.time, glove_rng)
                     if hand_input == "glove" else (None, None))
    loop = TeleopLoop.anchored(rig, arm, imu, follower if drive is None else drive, ik, clutch,
                               config, gripper_input=glove or rig,
                               simulated=[rig] if stream is None else [rig, stream],
                               hand_input=glove)
    return SimTeleop(
        loop, rig, person, follower, workspace, ContactForce(follower.model), home_tcp, config,
        task, operator.senses if isinstance(operator, TaskOperator) else None, model_xml, stream,
    )


def scripted_operator(operator: ScriptedPlan, workspace: WorkspaceMap, start: np.ndarray,
                      table_top: float, home_tcp: np.ndarray,
                      hand: HandImpedance | None = None) -> ScriptedOperator:
    """The plan in the robot frame, turned into hand targets on the leader through the
    inverse workspace map, as a person aims at where they want the robot to go."""
    segments = [
        Segment(d, workspace.rotation.T @ (p - workspace.offset) / workspace.scale, label, grip)
        for d, p, label, grip in operator.plan(home_tcp, table_top)
    ]
    pause = ReactivePause(operator.pause_threshold) if operator.pause_threshold else None
    return ScriptedOperator(Hand(hand), HandScript(start, segments), pause)
