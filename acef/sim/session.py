"""`acef teleop`: on the real leader, or on the simulated operator; the follower in-process
or on a robot server.

`--leader PORT` opens the Dynamixel leader through its calibration (`open_hardware_session`:
every device checked, the motors armed last); `--leader sim` puts the simulated operator on
the simulated leader and runs the demo's plan in real time. The follower is the simulated
robot in this process, stepping `substeps_for(rate)` physics steps per tick, or with
`follower="tcp://HOST:PORT"` the robot of an `acef robot-server` (`acef.link.LinkFollower`):
the IK stays here, next to the leader, and sends joint targets.
"""

from __future__ import annotations

import contextlib

from acef.feedback.spring import FeedbackConfig
from acef.link.client import CONNECT_TIMEOUT_S, LinkFollower
from acef.robots.registry import get_spec
from acef.robots.scene import TableLayout
from acef.sim.builder import Plan, ScriptedPlan, build_sim_teleop
from acef.sim.demo import demo_plan
from acef.sim.follower import SimFollower, substeps_for
from acef.teleop.clock import RateClock
from acef.teleop.session import SessionResult, drive, open_hardware_session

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
    follower: str = "sim",
    plan: Plan | None = None,
    connect_timeout_s: float = CONNECT_TIMEOUT_S,
) -> SessionResult:
    """Run until `seconds` (default: the simulated operator's plan, or Ctrl-C on hardware).

    `follower`: "sim" (in this process) or a robot server's tcp://HOST:PORT. `plan`: the
    simulated operator's (default: the demo's).
    """
    spec = get_spec(robot)
    layout = TableLayout()
    with contextlib.ExitStack() as stack:
        link = None
        if follower != "sim":
            rate = 1.0 / layout.timestep if leader_port == "sim" else rate_hz
            link = LinkFollower(follower, spec, rate, connect_timeout_s=connect_timeout_s)
            stack.callback(link.close)
            link.connect()
        if leader_port == "sim":
            system = build_sim_teleop(spec, ScriptedPlan(plan or demo_plan()),
                                      feedback=feedback, drive=link)
            loop = system.loop
            loop.clock = RateClock(1.0 / loop.dt, realtime=True)
            stack.callback(loop.stop)
            loop.clock.start()
            return drive(loop, seconds or system.duration)
        driven = link if link is not None else \
            SimFollower(spec, layout, substeps=substeps_for(rate_hz, layout.timestep))
        session = open_hardware_session(
            stack, spec, driven, leader_port, imu_port, imu_kind, calibration, feedback,
            trigger_id, trigger_calibration, accept_slow_usb,
            start_q=None if link is None else link.q,
        )
        return drive(session.arm(), seconds)
