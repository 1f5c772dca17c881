"""`acef teleop`: on the real leader, or on the simulated operator; the follower in-process
or on a robot server.

`--leader PORT` opens the Dynamixel leader through its calibration (`open_hardware_session`:
every device checked, the motors armed last); `--leader sim` puts the simulated operator on
the simulated leader and runs the demo's plan in real time. The follower is the simulated
robot in this process, stepping `substeps_for(rate)` physics steps per tick; with `backend` a
real robot in this process (`acef.followers`: `xarm`, `ur`, `panda` at `robot_ip`); or with
`follower="tcp://HOST:PORT"` the robot of an `acef robot-server` (`acef.link.LinkFollower`):
the IK stays here, next to the leader, and sends joint targets.

A real robot (in this process or behind a robot server: its table height is not known) must
stand at its home for the simulated operator (the first target is there); the real leader's
workspace is anchored where the robot stands. On a real robot the simulated operator follows
`touch_plan` (onto the table slowly) and holds still while it feels more than `REAL_PAUSE_N`:
a position-servoed arm pushes as hard as its motors allow, and would stop on a collision error.
`leader_type="joint_copy"` is a GELLO-style replica instead (`open_joint_copy_session`: read
only, no IMU, no force cue). Every result's `cue` line names the cue mode and where the
follower's contact force comes from (`acef.teleop.session.cue_line`).
"""

from __future__ import annotations

import contextlib

import numpy as np

from acef.assembly.builder import Plan, RobotWaypoints, ScriptedPlan, SimTeleop, build_sim_teleop
from acef.assembly.cue import touch_clearance
from acef.assembly.demo import demo_plan
from acef.errors import InputError
from acef.feedback.spring import FeedbackConfig
from acef.followers import open_follower
from acef.link.client import CONNECT_TIMEOUT_S, LinkFollower
from acef.robots.registry import get_spec
from acef.robots.scene import TableLayout
from acef.robots.spec import RobotSpec
from acef.sim.follower import SimFollower, substeps_for
from acef.teleop.clock import RateClock
from acef.teleop.interfaces import Follower
from acef.teleop.session import (
    SessionResult,
    drive,
    open_hardware_session,
    open_joint_copy_session,
)
from acef.view import Status, open_view
from acef.view.web import LOOPBACK

HARDWARE_RATE_HZ = 500.0  # the leader's bus tops out near 700 Hz (`acef bench bus`)
REAL_PAUSE_N = 0.5  # felt force (N) at which the simulated operator holds still on a real robot


def sim_operator_on(follower: Follower, spec: RobotSpec,
                    feedback: FeedbackConfig | None = None) -> SimTeleop:
    """The simulated operator on the simulated leader, driving `follower` (a real robot) on
    `touch_plan`, holding still while it feels more than `REAL_PAUSE_N`. The simulated
    follower of the returned system only lends the operator its scene to plan in."""
    return build_sim_teleop(spec, ScriptedPlan(touch_plan, pause_threshold=REAL_PAUSE_N),
                            feedback=feedback, drive=follower)


def touch_plan(home: np.ndarray, table: float) -> RobotWaypoints:
    """For a real, stiff robot: down to the table fast, onto it at ≈ 3 mm/s, then up."""
    c = np.array([home[0], 0.0, table])
    z = np.array([0.0, 0.0, 0.01])
    steps = [(1.0, home, "rest"), (3.0, c + 2 * z, "approach"), (16.0, c - 2 * z, "contact"),
             (2.0, c + 10 * z, "lift"), (2.0, home, "home")]
    return [(d, np.asarray(p, dtype=float), label, 1.0) for d, p, label in steps]


def run_teleop(
    robot: str,
    leader_port: str = "sim",
    imu_port: str = "sim",
    imu_kind: str | None = None,
    seconds: float | None = None,
    rate_hz: float = HARDWARE_RATE_HZ,
    calibration: str | None = None,
    feedback: FeedbackConfig | None = None,
    trigger_id: int | None = None,
    trigger_calibration: str | None = None,
    accept_slow_usb: bool = False,
    glove_port: int | None = None,
    hand_calibration: str | None = None,
    view: str = "auto",
    view_host: str = LOOPBACK,
    view_port: int = 0,
    follower: str = "sim",
    plan: Plan | None = None,
    connect_timeout_s: float = CONNECT_TIMEOUT_S,
    backend: str = "sim",
    robot_ip: str | None = None,
    robot_port: int | None = None,
    leader_type: str = "acef",
) -> SessionResult:
    """Run until `seconds` (default: the simulated operator's plan, or Ctrl-C on hardware).

    `view` (`acef.view.VIEWS`): the live view; "auto" opens one for a person on the leader.
    `follower`: "sim" (in this process) or a robot server's tcp://HOST:PORT; `backend`: a real
    robot in this process (no live view with either: the view draws a follower simulated in
    this process). `plan`: the simulated operator's (default: the demo's; `touch_plan` on a
    real robot).
    """
    spec = get_spec(robot)
    layout = TableLayout()
    joint_copy = leader_type == "joint_copy"
    if joint_copy and (imu_port != "sim" or trigger_id is not None):
        raise InputError("--imu and --trigger-id are not used with a joint-copy leader: its "
                         "wrist joints give the tool's orientation, and its gripper stays open")
    if joint_copy and feedback is not None and feedback.enabled:
        raise InputError("a joint-copy leader has no motors to render force feedback; "
                         "use --feedback off with --leader-type joint-copy")
    if joint_copy and (glove_port is not None or view not in ("auto", "none")):
        raise InputError("--glove and --view are not available with a joint-copy leader yet; "
                         "leave them out (or --view none)")
    if joint_copy and leader_port == "sim" and (follower != "sim" or backend != "sim"):
        raise InputError("the simulated joint-copy operator drives the simulated robot; with "
                         "--follower or --backend give the replica's port (--leader PORT)")
    if follower != "sim" and backend != "sim":
        raise InputError("--follower tcp://... and --backend both name the robot: use --backend "
                         "on the robot PC's `acef robot-server`, --follower on the leader PC")
    if follower != "sim" and glove_port is not None:
        raise InputError("--glove drives a dexterous hand, which does not travel over the "
                         "link yet: leave out --follower (the robot in this process)")
    if follower != "sim" or backend != "sim" or joint_copy:
        if view not in ("auto", "none"):
            raise InputError(f"--view {view} draws a follower simulated in this process, not "
                             "a real or remote robot: leave --view out")
        view = "none"
    with contextlib.ExitStack() as stack:
        real: Follower | None = None
        rate = 1.0 / layout.timestep if leader_port == "sim" else rate_hz
        if follower != "sim":
            link = LinkFollower(follower, spec, rate, connect_timeout_s=connect_timeout_s)
            stack.callback(link.close)
            link.connect()
            real = link
        elif backend != "sim":
            robot_arm = open_follower(backend, spec, robot_ip, robot_port, 1.0 / rate)
            stack.callback(robot_arm.close)
            real = robot_arm
        if leader_port == "sim":
            if plan is None and real is not None and real.table_top_in_base is None:
                system = sim_operator_on(real, spec, feedback)  # a real robot
            else:
                plan = plan or demo_plan(clearance=touch_clearance(spec))
                system = build_sim_teleop(spec, ScriptedPlan(plan),
                                          feedback=feedback, device=leader_type, drive=real)
            loop = system.loop
            loop.clock = RateClock(1.0 / loop.dt, realtime=True)
            live = open_view(view, loop, system.follower, person=False, host=view_host,
                             port=view_port, status=Status(mode="acef teleop: the simulated "
                                                           "operator on the simulated leader"))
            if live is not None:
                stack.callback(live.close)
            stack.callback(loop.stop)  # first on the way out: the leader's torque off
            loop.clock.start()
            return drive(loop, seconds or system.duration, live and live.publish)
        sim = None if real is not None else \
            SimFollower(spec, layout, substeps=substeps_for(rate_hz, layout.timestep))
        if joint_copy:
            robot = real or sim
            loop = open_joint_copy_session(stack, spec, robot, robot.q, leader_port,
                                           calibration, accept_slow_usb)
            return drive(loop, seconds)
        session = open_hardware_session(
            stack, spec, real or sim, leader_port, imu_port, imu_kind, calibration, feedback,
            trigger_id, trigger_calibration, accept_slow_usb, glove_port, hand_calibration,
            start_q=None if real is None else real.q,
        )
        live = open_view(view, session.loop, sim, person=True, host=view_host,
                         port=view_port, status=Status(mode=f"acef teleop: {spec.name} on the "
                                                       "leader arm (haptics on)"))
        if live is not None:
            stack.callback(live.close)
        return drive(session.arm(), seconds, live and live.publish)
