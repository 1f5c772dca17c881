"""The whole system in simulation, for the free-space demo and every task alike.

`build_sim_teleop` wires the same `TeleopLoop` that runs on hardware to simulated parts: the
robot's scene (with a task's objects when one is given), the simulated leader with a simulated
operator's hand on it, and the operator's wrist IMU. Demos, tests, experiments and recordings
all exercise the real data path without a person or a robot.

The operator is either a `ScriptedPlan` (a fixed path in the robot frame, as in the demo and
the ablation) or a `TaskOperator` (the task's strategy, with or without the sense of touch).
Either way it reaches the follower only through the leader's handle, the IMU and the trigger,
and sees the scene only through camera snapshots (`SceneCameras`), never the simulator;
or, with `hand_input="glove"` on a robot with a dexterous hand, the glove (`acef.assembly.glove`).

`device` picks the leader: "acef" (the 3-DoF leader, IK, the force cue: `TeleopLoop`) or
"joint_copy" (a GELLO-style scaled replica of the robot, passive, its joints copied to the
follower: `JointCopyLoop`). The hand follows the same robot-frame intentions on either, since
the replica's scale is ACE-F's workspace scale inverted, so a comparison sees the device, not
the plan.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from acef.assembly.glove import SimGloveStream, sim_glove_hand
from acef.errors import InputError
from acef.feedback.spring import FeedbackConfig
from acef.ik.solver import AugmentedIK
from acef.leader.replica import ReplicaSpec, SimulatedReplica
from acef.leader.sim import SimulatedLeader
from acef.operator.hand import Hand, HandImpedance
from acef.operator.imu import SimulatedImu
from acef.operator.perception import Touch, Vision, VisionNoise
from acef.operator.reactive import ReactiveOperator, anywhere, arm_reach
from acef.operator.script import HandScript, ReactivePause, Segment
from acef.operator.scripted import ScriptedOperator
from acef.operator.strategies import SENSES, behaviour_for
from acef.retarget.workspace import Clutch, WorkspaceMap
from acef.robots.registry import get_spec
from acef.robots.scene import build_scene, portable_scene_xml
from acef.robots.spec import RobotSpec
from acef.sim.cameras import SceneCameras
from acef.sim.contact import ContactForce
from acef.sim.follower import SimFollower
from acef.sim.model_error import ModelError
from acef.sim.rig import JointCopyRig, SimLeaderRig, SimOperator
from acef.sim.tasks import TaskBase, make_task
from acef.teleop.interfaces import Follower
from acef.teleop.joint_copy import JointCopyLoop
from acef.teleop.loop import TeleopLoop

LEADER_REACH_FLOOR = 0.03  # the lowest comfortable tip height above the leader's table (m)
TABLE_MARGIN = 0.08  # how far below the table top the operator must be able to press (m)
SCALE = 1.5  # leader → robot workspace scale
DEVICES = ("acef", "joint_copy")  # the leader: ACE-F's 3-DoF arm, or a joint-copy replica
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
    loop: TeleopLoop | JointCopyLoop
    rig: SimLeaderRig | JointCopyRig
    operator: SimOperator
    follower: SimFollower
    workspace: WorkspaceMap
    contact: ContactForce
    home_tcp: np.ndarray
    feedback: FeedbackConfig
    task: TaskBase | None = None
    senses: str | None = None  # the task operator's senses; None for a scripted plan
    model_xml: str | None = None  # with `portable`: the text the follower's model came from
    device: str = "acef"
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
    device: str = "acef",
    hand_input: str = "trigger",
    drive: Follower | None = None,
    model_error: ModelError | None = None,
    reflex: bool = False,
    **task_kwargs: object,
) -> SimTeleop:
    """A seeded simulation: the task draws its instance, the operator its person and noise.

    `hand_input="glove"` drives a dexterous hand from the person's glove (close the returned
    system, or use it as a context manager, to stop the glove's stream).

    With `portable` the follower simulates the model compiled from the scene's portable MJCF
    (`model_xml`), the text a dataset stores, so replays of a recording are exact. A
    joint-copy device renders no force: its feedback is off, and asking for it is an error.
    With `drive` the loop drives that follower instead (a robot server's, `acef.link`): the
    simulated one then only lends the operator its scene to plan in. `model_error`: how the
    follower's contact estimator is wrong (default: as a real arm's; `EXACT`: the upper
    bound). The follower notes when its contact estimate first passes the spec's
    `contact_limit` (`SimFollower.reflex`); with `reflex` it also stops there, as a real arm.
    """
    if device not in DEVICES:
        raise InputError(f"unknown device '{device}'; valid: {', '.join(DEVICES)}")
    spec = get_spec(robot) if isinstance(robot, str) else robot
    if isinstance(task, str):
        task = make_task(task, **task_kwargs)
    if isinstance(operator, TaskOperator) and task is None:
        raise InputError("a task operator needs a task; give a ScriptedPlan for free space")
    if device == "joint_copy" and feedback is not None and feedback.enabled:
        raise InputError("a joint-copy leader has no motors to render force feedback; "
                         "use feedback off with device joint_copy")
    if hand_input not in HAND_INPUTS:
        raise InputError(f"unknown hand input '{hand_input}'; valid: {', '.join(HAND_INPUTS)}")
    if hand_input == "glove" and spec.hand is None:
        raise InputError(f"robot '{spec.name}' has no dexterous hand for the glove; use a robot "
                         "with a [hand] in its spec, e.g. panda-inspire")
    if drive is not None and device != "acef":
        raise InputError("the simulated operator drives a remote robot through ACE-F's leader; "
                         "use device acef")
    if hand_input == "glove" and device != "acef":
        raise InputError("the glove drives a dexterous hand on ACE-F's leader; use device acef")
    task_seed, person_seed, glove_seed, follower_seed = np.random.SeedSequence(seed).spawn(4)
    task_rng, person_rng, glove_rng = (
        np.random.default_rng(s) for s in (task_seed, person_seed, glove_seed))
    layout = task.layout if task is not None else None
    scene = build_scene(spec, layout)
    if task is not None:
        task.build(scene, task_rng)
    model_xml = None
    if portable:
        model_xml = portable_scene_xml(spec, scene)
        scene = mujoco.MjSpec.from_string(model_xml)
    follower = SimFollower(spec, layout, scene=scene, model_error=model_error,
                           stop_on_reflex=reflex,
                           seed=int(follower_seed.generate_state(1)[0]))
    if task is not None:
        task.reset(follower.model, follower.data, task_rng)
    config = feedback or FeedbackConfig(enabled=device == "acef")
    if device == "acef":
        parts = _acef_leader(spec, follower, scale, config,
                             glove_rng if hand_input == "glove" else None, drive)
    else:
        parts = _joint_copy_leader(spec, follower, scale, config)
    home_tcp = parts.home_tcp
    person: SimOperator
    if isinstance(operator, ScriptedPlan):
        person = scripted_operator(operator, parts.workspace, parts.start,
                                   follower.table_top_in_base, home_tcp, hand)
        imu_seed, cameras = seed, None
    else:
        person = ReactiveOperator(
            Hand(hand), parts.workspace, parts.reach, parts.start,
            Vision(follower.base, person_rng, operator.vision_noise),
            Touch(parts.workspace.rotation, person_rng), behaviour_for(task, operator.senses),
            person_rng, clutch=parts.clutch,
        )
        imu_seed = int(person_rng.integers(1 << 30))
        cameras = SceneCameras(follower.model, follower.data, follower.base)
    loop, rig, stream = parts.wire(person, cameras, imu_seed, imu_noise_rad)
    return SimTeleop(
        loop, rig, person, follower, parts.workspace, ContactForce(follower.model), home_tcp,
        config, task, operator.senses if isinstance(operator, TaskOperator) else None,
        model_xml, device, stream,
    )


@dataclass
class _LeaderParts:
    """A device's side of the system before the operator is on it: where the hand starts,
    the map it aims through, its reach and clutch, and how to wire the loop."""

    home_tcp: np.ndarray
    workspace: WorkspaceMap
    start: np.ndarray
    reach: Callable[[np.ndarray], bool]
    clutch: Clutch | None
    wire: Callable[[SimOperator, SceneCameras | None, int, float],
                   tuple[TeleopLoop | JointCopyLoop, SimLeaderRig | JointCopyRig,
                         SimGloveStream | None]]


def _acef_leader(spec: RobotSpec, follower: SimFollower, scale: float,
                 config: FeedbackConfig, glove_rng: np.random.Generator | None,
                 drive: Follower | None) -> _LeaderParts:
    """ACE-F's leader at its start pose; with `glove_rng`, the person's glove drives the hand;
    with `drive`, the loop drives that follower rather than the simulated one."""
    ik = AugmentedIK(spec)
    home_tcp = ik.tcp_pose()[0]
    leader = SimulatedLeader(timestep=float(follower.model.opt.timestep))
    arm = leader.arm
    leader_home = arm.pose_for_tip(start_tip(home_tcp, follower.table_top_in_base, scale))
    leader.reset(leader_home)
    workspace = WorkspaceMap.anchored(arm.fk(leader_home), home_tcp, scale)
    clutch = Clutch(workspace)

    def wire(person: SimOperator, cameras: SceneCameras | None, imu_seed: int,
             imu_noise_rad: float) -> tuple[TeleopLoop, SimLeaderRig, SimGloveStream | None]:
        rig = SimLeaderRig(leader, person, cameras)
        imu = SimulatedImu(rig.orientation, lambda: leader.time, noise_rad=imu_noise_rad,
                           seed=imu_seed)
        glove, stream = (sim_glove_hand(spec, person.grip, lambda: leader.time, glove_rng)
                         if glove_rng is not None else (None, None))
        loop = TeleopLoop.anchored(rig, arm, imu, follower if drive is None else drive, ik,
                                   clutch, config,
                                   gripper_input=glove or rig,
                                   simulated=[rig] if stream is None else [rig, stream],
                                   hand_input=glove)
        return loop, rig, stream

    return _LeaderParts(home_tcp, workspace, arm.fk(leader_home), arm_reach(arm), clutch, wire)


def _joint_copy_leader(spec: RobotSpec, follower: SimFollower, scale: float,
                       config: FeedbackConfig) -> _LeaderParts:
    """The replica at the robot's pose, as a person sets a GELLO arm before starting."""
    home_tcp = follower.tcp_position()
    replica = SimulatedReplica(spec, ReplicaSpec(scale=1.0 / scale),
                               timestep=float(follower.model.opt.timestep))
    replica.reset(follower.q)
    start = replica.handle_position
    workspace = WorkspaceMap.anchored(start, home_tcp, scale)

    def wire(person: SimOperator, cameras: SceneCameras | None, imu_seed: int,
             imu_noise_rad: float) -> tuple[JointCopyLoop, JointCopyRig, None]:
        rig = JointCopyRig(replica, person, cameras)
        loop = JointCopyLoop(rig, follower, follower.q, replica.kinematics.handle_pose,
                             replica.spec.scale, gripper_input=rig, simulated=[rig])
        return loop, rig, None

    return _LeaderParts(home_tcp, workspace, start, anywhere, None, wire)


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
