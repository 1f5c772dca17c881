"""The closed loop on a real-robot follower: the simulated operator on the simulated leader
drives the xArm adapter, which drives the emulated controller through the real SDK. At first
contact the operator feels the cue built from the arm's joint torques; without the cue it
feels nothing (so it is the cue, not something else, that reaches the hand)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from acef.assembly.session import run_teleop, sim_operator_on
from acef.cli.main import main
from acef.emulators.process import EmulatorProcess, loopback_host
from acef.feedback.spring import FeedbackConfig
from acef.followers.guard import ControllerFault
from acef.followers.xarm import XArmFollower
from acef.robots.registry import get_spec
from acef.teleop.clock import RateClock

RATE_HZ = 500.0
SPEC = get_spec("xarm7")


def _run_until_contact(feedback: FeedbackConfig) -> tuple[np.ndarray, np.ndarray]:
    """Ticks in real time until 0.4 s after the arm first touches the table (or 30 s);
    returns the felt force per tick with its time, the emulator's true contact force, and
    what ended the run."""
    host = loopback_host(30003)
    with EmulatorProcess("acef.emulators.xarm:XArmEmulator", spec="xarm7",
                         host=host) as emu:
        with XArmFollower.connect(SPEC, host, emu.address["control_port"], dt=1 / RATE_HZ,
                                  stale_s=1.0) as follower:
            system = sim_operator_on(follower, SPEC, feedback)
            loop = system.loop
            loop.clock = RateClock(RATE_HZ, realtime=True)
            emu.call("record")
            loop.clock.start()
            rows, touched = [], None
            ended = "time"
            try:
                for i in range(round(30.0 * RATE_HZ)):
                    loop.tick()
                    now = time.perf_counter()
                    rows.append((now, np.linalg.norm(system.operator.hand.felt_force)))
                    if touched is None and i % 25 == 0 and np.linalg.norm(
                            emu.call("status")["contact_force"]) > 5.0:  # the physics knows
                        touched = now
                    if touched is not None and now - touched > 0.4:
                        ended = "contact"
                        break
            except ControllerFault as exc:  # a hard bounce after the contact we test
                ended = str(exc)
            finally:
                loop.stop()
        truth = emu.call("recorded")
    return np.array(rows), truth, ended


@pytest.mark.parametrize("cue", [True, False])
def test_the_operator_feels_the_contact_through_the_cue(cue):
    felt, truth, ended = _run_until_contact(FeedbackConfig(enabled=cue))
    contact = truth[truth[:, 3] > 5.0]
    assert contact.size, f"the arm never touched the table (ended by {ended})"
    first = contact[0, 0]
    before = felt[felt[:, 0] < first - 0.2, 1]
    approach = felt[(felt[:, 0] > first - 1.2) & (felt[:, 0] < first - 0.2), 1]  # same speed
    after = felt[(felt[:, 0] > first) & (felt[:, 0] < first + 0.4), 1]
    assert before.size > 1000 and after.size > 10, ended
    if cue:
        # contact: the hand is pushed back (the observer cue renders 4 N at the 40 N limit,
        # so the first 5-10 N of a touch are a few tenths of a newton); just before: it is not
        assert after.max() > 0.25, ended
        assert np.percentile(approach, 95) < 0.5 * after.max()
    else:  # the leader's own dynamics only, the same in contact as before it
        assert after.max() < 0.2 and after.max() < before.max() + 0.05


def test_acef_teleop_runs_on_the_emulated_xarm(capsys):
    host = loopback_host(30003)
    with EmulatorProcess("acef.emulators.xarm:XArmEmulator", spec="xarm7",
                         host=host) as emu:
        code = main(["teleop", "--robot", "xarm7", "--backend", "xarm", "--ip", host,
                     "--port", str(emu.address["control_port"]), "--seconds", "2"])
        status = emu.call("status")
    out = capsys.readouterr().out
    assert code == 0 and "stopped by time" in out
    assert status["servo_commands"] > 100 and status["state"] == 4  # streamed, then stopped


@pytest.mark.parametrize("mode", ["observer", "paper"])
def test_the_summary_names_the_cue_mode_and_the_contact_source(mode):
    host = loopback_host(30003)
    with EmulatorProcess("acef.emulators.xarm:XArmEmulator", spec="xarm7",
                         host=host) as emu:
        result = run_teleop("xarm7", seconds=0.5, feedback=FeedbackConfig(mode=mode),
                            backend="xarm", robot_ip=host,
                            robot_port=emu.address["control_port"])
    assert result.cue.startswith(f"cue: {mode} mode; contact source: momentum observer on "
                                 "the reported joint torques"), result.cue
