"""The issue's end to end: `acef robot-server --backend xarm` (its own process) drives the
emulated xArm through the real SDK, and the leader side (`LinkFollower`, the simulated operator
on the simulated leader) runs the closed loop over ZeroMQ on 127.0.0.1. At first contact the
operator feels the cue built from the arm's joint torques, carried over the link; however the
server ends (SIGTERM, or the collision error of an arm held pressing on the table: one line,
exit 2), the arm is stopped."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time

import numpy as np

from acef.assembly.session import sim_operator_on
from acef.emulators.process import EmulatorProcess, loopback_host
from acef.link.client import LinkFollower
from acef.robots.registry import get_spec
from acef.teleop.clock import RateClock

SPEC = get_spec("xarm7")
# a shared, loaded machine stalls processes past the 100 ms dead time; a hold would then wait
# for the simulated operator to come back, which it does not (test_link_processes tests that)
RATE_HZ = 1000.0  # the simulated leader's physics rate, as `acef teleop --follower` runs it


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _robot_server(emu: EmulatorProcess, host: str, bind: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "acef.cli", "robot-server", "--robot", "xarm7", "--backend",
         "xarm", "--ip", host, "--port", str(emu.address["control_port"]), "--bind", bind,
         "--dead-time-ms", "1000", "--json"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_robot_server_on_the_emulated_xarm_carries_the_torque_cue_to_the_operator():
    """Collision detection off (the arm is held pressing on the table on purpose): the
    session ends by our SIGTERM alone, so its outcome is one: exit 0 and the summary."""
    host = loopback_host(30003)
    bind = f"tcp://127.0.0.1:{_free_port()}"
    with EmulatorProcess("acef.emulators.xarm:XArmEmulator", spec="xarm7", host=host,
                         collision_torque=1e9) as emu:
        server = _robot_server(emu, host, bind)
        try:
            link = LinkFollower(bind, SPEC, RATE_HZ, connect_timeout_s=60.0).connect()
            try:
                assert link.table_top_in_base is None  # a real robot: the touch plan
                assert link.contact_source.startswith("momentum observer on the reported")
                system = sim_operator_on(link, SPEC)
                loop = system.loop
                loop.clock = RateClock(RATE_HZ, realtime=True)
                emu.call("record")
                loop.clock.start()
                felt, touched = [], None
                for i in range(round(30.0 * RATE_HZ)):
                    loop.tick()
                    now = time.perf_counter()
                    felt.append((now, np.linalg.norm(system.operator.hand.felt_force)))
                    if touched is None and i % 50 == 0 and np.linalg.norm(
                            emu.call("status")["contact_force"]) > 5.0:
                        touched = now
                    if touched is not None and now - touched > 1.0:
                        break
                loop.stop()
            finally:
                link.close()
            commanded = emu.call("status")["servo_commands"]
            server.send_signal(signal.SIGTERM)
            out, err = server.communicate(timeout=60)
        finally:
            if server.poll() is None:
                server.kill()
                print(server.communicate()[1][-3000:])  # shown if the test failed
        status, truth = emu.call("status"), emu.call("recorded")
    felt = np.array(felt)
    contact = truth[np.linalg.norm(truth[:, 1:4], axis=1) > 5.0]
    assert contact.size, "the arm never touched the table"
    first = contact[0, 0]
    approach = felt[(felt[:, 0] > first - 1.2) & (felt[:, 0] < first - 0.2), 1]
    after = felt[(felt[:, 0] > first) & (felt[:, 0] < first + 1.0), 1]
    assert approach.size > 100 and after.size > 10
    assert after.max() > 0.5  # contact: the hand is pushed back, through the link
    assert np.percentile(approach, 95) < 0.5 * after.max()  # just before: it is not
    assert commanded > 500 and status["state"] == 4  # streamed, then stopped
    assert status["error_code"] == 0, status
    assert server.returncode == 0 and "Traceback" not in err, err
    summary = json.loads(out)
    assert summary["backend"] == "xarm" and summary["sessions"] == 1
    assert summary["robot_commands"]["fault"] is None


def test_a_collision_error_mid_session_ends_the_server_in_one_line_and_the_leader_lets_go():
    """The controller's collision error (C31) while the leader streams: the server stops the
    arm and exits 2 on its own with the error in words; the leader's cue fades out."""
    host = loopback_host(30003)
    bind = f"tcp://127.0.0.1:{_free_port()}"
    with EmulatorProcess("acef.emulators.xarm:XArmEmulator", spec="xarm7", host=host) as emu:
        server = _robot_server(emu, host, bind)
        try:
            link = LinkFollower(bind, SPEC, RATE_HZ, connect_timeout_s=60.0).connect()
            try:
                loop = sim_operator_on(link, SPEC).loop
                loop.clock = RateClock(RATE_HZ, realtime=True)
                loop.clock.start()
                deadline = time.monotonic() + 60.0
                while emu.call("status")["servo_commands"] < 200:  # the arm follows
                    assert time.monotonic() < deadline, "the arm never followed"
                    for _ in range(50):
                        loop.tick()
                emu.call("raise_error", 31)
                while server.poll() is None or not loop.leader_off:
                    assert time.monotonic() < deadline, "the server did not stop by itself"
                    loop.tick()
                loop.stop()
            finally:
                link.close()
            out, err = server.communicate(timeout=60)
        finally:
            if server.poll() is None:
                server.kill()
                print(server.communicate()[1][-3000:])  # shown if the test failed
        status = emu.call("status")
    assert server.returncode == 2, err
    assert "Traceback" not in err, err
    errors = [line for line in err.splitlines() if line.startswith("acef: error:")]
    assert len(errors) == 1 and errors[0].startswith("acef: error: controller error C31"), err
    assert status["state"] == 4 and status["error_code"] == 31  # stopped, the error latched
    assert out == ""  # no summary: the session ended in an error


def test_a_real_backend_is_refused_in_words_without_its_address_or_for_another_robot(capsys):
    from acef.cli.main import main

    assert main(["robot-server", "--robot", "xarm7", "--backend", "xarm"]) == 2
    assert "needs the robot's address: --ip IP" in capsys.readouterr().err
    assert main(["robot-server", "--robot", "panda", "--backend", "xarm", "--ip", "x"]) == 2
    assert "drives xarm6, xarm7, not panda" in capsys.readouterr().err
