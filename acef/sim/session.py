"""`acef teleop` with the simulated follower: on the real leader, or on the simulated operator.

`--leader PORT` opens the Dynamixel leader through its calibration (`open_hardware_session`:
every device checked, the motors armed last); `--leader sim` puts the simulated operator on
the simulated leader and runs the demo's plan in real time. The follower is the simulated
robot, stepping `substeps_for(rate)` physics steps per tick. `leader_type="joint_copy"` is a
GELLO-style replica instead (`open_joint_copy_session`: read only, no IMU, no force cue).
"""

from __future__ import annotations

import contextlib

from acef.errors import InputError
from acef.feedback.spring import FeedbackConfig
from acef.robots.registry import get_spec
from acef.robots.scene import TableLayout
from acef.sim.builder import ScriptedPlan, build_sim_teleop
from acef.sim.demo import demo_plan
from acef.sim.follower import SimFollower, substeps_for
from acef.teleop.clock import RateClock
from acef.teleop.session import (
    SessionResult,
    drive,
    open_hardware_session,
    open_joint_copy_session,
)
from acef.view import Status, open_view
from acef.view.web import LOOPBACK

HARDWARE_RATE_HZ = 500.0  # the leader's bus tops out near 700 Hz (`acef bench bus`)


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
    leader_type: str = "acef",
) -> SessionResult:
    """Run until `seconds` (default: the simulated operator's plan, or Ctrl-C on hardware).
    `view` (`acef.view.VIEWS`): the live view; "auto" opens one for a person on the leader."""
    spec = get_spec(robot)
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
    if joint_copy:
        view = "none"
    if leader_port == "sim":
        system = build_sim_teleop(spec, ScriptedPlan(demo_plan()), feedback=feedback,
                                  device=leader_type)
        loop = system.loop
        loop.clock = RateClock(1.0 / loop.dt, realtime=True)
        live = open_view(view, loop, system.follower, person=False, host=view_host,
                         port=view_port, status=Status(mode="acef teleop: the simulated "
                                                       "operator on the simulated leader"))
        try:
            loop.clock.start()
            return drive(loop, seconds or system.duration, live and live.publish)
        finally:
            loop.stop()
            if live is not None:
                live.close()
    layout = TableLayout()
    follower = SimFollower(spec, layout, substeps=substeps_for(rate_hz, layout.timestep))
    with contextlib.ExitStack() as stack:
        if joint_copy:
            loop = open_joint_copy_session(stack, spec, follower, follower.q, leader_port,
                                           calibration, accept_slow_usb)
            return drive(loop, seconds)
        session = open_hardware_session(
            stack, spec, follower, leader_port, imu_port, imu_kind, calibration, feedback,
            trigger_id, trigger_calibration, accept_slow_usb, glove_port, hand_calibration,
        )
        live = open_view(view, session.loop, follower, person=True, host=view_host,
                         port=view_port, status=Status(mode=f"acef teleop: {spec.name} on the "
                                                       "leader arm (haptics on)"))
        if live is not None:
            stack.callback(live.close)
        return drive(session.arm(), seconds, live and live.publish)
