"""Two machines on one: a robot-server process and a teleop process on 127.0.0.1, with a
fault-injecting proxy between them (drops, delay with jitter, reordering, duplicates, a pulled
cable, `kill -9` of either side, a server restart), and junk from raw sockets.

What is asserted is what must hold whatever the timing on a loaded machine: both sides end
cleanly; the robot never followed a command older than the dead time for more than the dead
time of physics; the leader never had torque on with a follower state older than its budget
(stale + ramp); every re-engagement began with leader and robot within the bound and no
target step exceeded the speed limit. Wall-clock latencies are reported by
`acef bench link`, not asserted here.
"""

from __future__ import annotations

import contextlib
import json
import math
import signal
import socket
import subprocess
import sys
import threading
import time
from typing import ClassVar

import numpy as np
import pytest
import zmq

from acef.link.client import LinkFollower
from acef.link.messages import VERSION, decode, encode
from acef.link.proxy import FaultProxy
from acef.robots.registry import get_spec

DEAD_TIME_S = 0.1
STALE_S, RAMP_S = 0.05, 0.1  # the leader's defaults
MAX_STEP_RAD = 2.5 * 0.001 + 1e-12  # the server's speed limit for one 1 kHz step

# A teleop process with the simulated operator, who holds still at home (so that a lost link
# can be re-aligned at once) or, with "wander", moves 15 cm aside after 2.5 s of loop time,
# stays there for 1 s and comes back; for `seconds` of loop time, or with 0 until SIGINT.
TELEOP = """
import json, sys
import numpy as np
from acef.assembly.session import run_teleop

def plan(home, table):
    side = np.array([0.0, 0.15, 0.0])
    if sys.argv[3] == "still":
        return [(60.0, home, "rest", 1.0)]
    return [(2.5, home, "rest", 1.0), (0.8, home + side, "aside", 1.0),
            (1.0, home + side, "there", 1.0), (0.8, home, "back", 1.0),
            (60.0, home, "rest", 1.0)]

seconds = float(sys.argv[2]) or None  # 0: until SIGINT
result = run_teleop("panda", follower=sys.argv[1], seconds=seconds, plan=plan,
                    connect_timeout_s=60.0)
print(json.dumps(vars(result)))
"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def address(port: int) -> str:
    return f"tcp://127.0.0.1:{port}"


class Process:
    """A child process whose stderr is collected by a thread (reading it never blocks us)."""

    started: ClassVar[list[Process]] = []  # killed after each test, whatever happened

    def __init__(self, *args: str):
        self.popen = subprocess.Popen([sys.executable, *args], stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True)
        Process.started.append(self)
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.popen.stderr:
            self.lines.append(line)

    def said(self, text: str, times: int = 1) -> bool:
        return sum(text in line for line in self.lines) >= times

    def interrupt(self) -> None:
        self.popen.send_signal(signal.SIGINT)

    def finish(self, timeout: float = 120) -> dict:
        out = self.popen.stdout.read()
        self.popen.wait(timeout)
        self._reader.join(5)
        err = "".join(self.lines)
        assert self.popen.returncode == 0 and "Traceback" not in err, err
        return json.loads(out)

    def kill(self) -> None:
        """kill -9: no goodbye."""
        self.popen.kill()
        self.popen.wait()


def start_server(port: int) -> Process:
    return Process("-m", "acef.cli", "robot-server", "--robot", "panda", "--bind",
                   address(port), "--json")


def stop_server(server: Process) -> dict:
    server.popen.send_signal(signal.SIGTERM)
    return server.finish()


def start_teleop(port: int, seconds: float = 0.0, plan: str = "still") -> Process:
    return Process("-c", TELEOP, address(port), str(seconds), plan)


def finish_teleop(teleop: Process) -> dict:
    return teleop.finish()["loop"]["link"]


def wait_for(condition, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out waiting"
        time.sleep(0.01)


def wait_until_serving(port: int) -> None:
    """A leader that only says hello: the server is up once it is welcomed."""
    LinkFollower(address(port), get_spec("panda"), 1e3, connect_timeout_s=60).connect().close()


def leader_ticks(proxy: FaultProxy) -> int:
    """The commands the leader sent through the proxy, passed or not: one per tick, so the
    simulated operator's plan time in ms, however fast the loaded machine runs it."""
    counts = proxy.counts["to_robot"]
    return counts.forwarded + counts.dropped


def assert_robot_safe(server: dict) -> None:
    assert server["worst_steps_following_stale"] <= round(DEAD_TIME_S / 0.001) + 1
    assert server["worst_target_step_rad"] <= MAX_STEP_RAD
    assert server["rejected"]["busy"] == 0


def assert_leader_safe(link: dict) -> None:
    """The good state the leader's torque was on with was never older than the budget, until
    the next tick: beyond it only by that tick's lateness (a stalled process cannot let go; on
    hardware the motors' bus watchdog does). Ages from the states' stamps, not from the
    watchdog's own bookkeeping; a tick that left the torque on did so a period early."""
    armed, budget = link["armed_state_age"], (STALE_S + RAMP_S) * 1e3
    period = 1.0  # ms: the simulated leader ticks at its 1 kHz physics rate
    assert armed["at_tick_worst_ms"] + period < budget, (armed, link["watchdog"])
    late = max(0.0, armed["leader_gap_ms"] - period)
    assert armed["worst_ms"] - late < budget, armed
    assert link["leader_stops"] == link["watchdog"]["losses"]


@pytest.fixture(autouse=True)
def no_process_outlives_its_test():
    yield
    while Process.started:
        process = Process.started.pop()
        if process.popen.poll() is None:
            process.kill()


@pytest.fixture
def ports():
    return free_port(), free_port()


def test_cli_teleop_over_a_lossy_jittery_link(ports):
    """`acef teleop --follower` through drops, delay with jitter, reordering, duplicates."""
    server_port, proxy_port = ports
    server = start_server(server_port)
    wait_until_serving(server_port)  # the CLI gives a server 5 s, a loaded machine may need more
    with FaultProxy(address(proxy_port), address(server_port), seed=1) as proxy:
        proxy.set(drop=0.1, delay_s=0.002, jitter_s=0.002, duplicate=0.05, reorder=0.05)
        teleop = subprocess.run(
            [sys.executable, "-m", "acef.cli", "teleop", "--follower", address(proxy_port),
             "--seconds", "3", "--json"], capture_output=True, text=True, timeout=180)
    summary = stop_server(server)
    assert teleop.returncode == 0 and "Traceback" not in teleop.stderr, teleop.stderr
    link = json.loads(teleop.stdout)["loop"]["link"]
    for side, counts in (("server", summary["commands"]), ("leader", link["states"])):
        assert counts["duplicates"] > 0 and counts["reordered"] > 0 and counts["lost"] > 0, side
    assert link["rtt"]["n"] > 0 and link["rtt"]["median_ms"] > 2.0  # the proxy's delay shows
    assert summary["engagements"] >= 1
    assert_robot_safe(summary)
    assert_leader_safe(link)


def test_pulled_cable_both_sides_go_safe_and_the_operator_re_engages(ports):
    server_port, proxy_port = ports
    server = start_server(server_port)
    with FaultProxy(address(proxy_port), address(server_port)) as proxy:
        teleop = start_teleop(proxy_port, 7.0, plan="wander")
        for cut, back in ((500, 1000), (2600, 3200)):  # plan times (ms) of pull and return
            wait_for(lambda at=cut: leader_ticks(proxy) >= at)
            proxy.set(cut=True)
            wait_for(lambda at=back: leader_ticks(proxy) >= at)
            proxy.set()
        link = finish_teleop(teleop)
    summary = stop_server(server)
    # first pull: the operator rests, so leader and robot agree at once when the cable is back;
    # second pull: the operator moves on, and the robot waits until the hand comes back
    assert summary["holds"] >= 2 and summary["engagements"] >= 3
    assert summary["worst_align_wait_rad"] > summary["align_bound_rad"]
    assert link["watchdog"]["losses"] >= 2 and link["watchdog"]["recoveries"] >= 2
    assert link["robot_mode"] == "follow"
    assert_robot_safe(summary)
    assert_leader_safe(link)


def test_server_killed_and_restarted_the_leader_survives_and_reconnects(ports):
    server_port, _ = ports
    server = start_server(server_port)
    teleop = start_teleop(server_port)
    wait_for(lambda: server.said("ramping in"))
    time.sleep(1.0)
    server.kill()
    server = start_server(server_port)
    wait_for(lambda: server.said("ramping in"))
    time.sleep(1.0)
    teleop.interrupt()
    link = finish_teleop(teleop)
    summary = stop_server(server)
    assert link["server_restarts"] == 1 and link["watchdog"]["losses"] >= 1
    assert link["watchdog"]["recoveries"] >= 1 and link["robot_mode"] == "follow"
    assert summary["sessions"] == 1 and summary["engagements"] >= 1
    assert_robot_safe(summary)
    assert_leader_safe(link)


def test_leader_killed_the_robot_holds_and_a_new_leader_takes_over(ports):
    server_port, _ = ports
    server = start_server(server_port)
    first = start_teleop(server_port)
    wait_for(lambda: server.said("ramping in"))
    time.sleep(0.5)
    first.kill()
    second = start_teleop(server_port)
    wait_for(lambda: server.said("ramping in", times=2))
    time.sleep(1.0)
    second.interrupt()
    link = finish_teleop(second)
    summary = stop_server(server)
    assert summary["holds"] >= 1 and summary["sessions"] == 2 and summary["engagements"] >= 2
    assert link["robot_mode"] == "follow"
    assert_robot_safe(summary)
    assert_leader_safe(link)


def test_junk_from_raw_sockets_is_refused_counted_and_the_server_keeps_serving(ports):
    server_port, _ = ports
    server = start_server(server_port)
    spec = get_spec("panda")
    context = zmq.Context()
    raw = context.socket(zmq.DEALER)
    raw.connect(address(server_port))
    try:
        wait_until_serving(server_port)
        hello = encode("hello", 0, 1.0, robot="panda", client="x", rate_hz=1e3)
        junk = {
            "malformed": [b"\xc1\xc1", b"\x93\x01\x02\x03", b"not msgpack at all"],
            "truncated": [hello[:-4], hello[:3]],
            "oversized": [encode("hello", 0, 1.0, robot="p" * 5000, client="x", rate_hz=1e3)],
            "version": [hello.replace(bytes([0xa1, ord("v"), VERSION]),
                                      bytes([0xa1, ord("v"), VERSION + 1]))],
            "no_session": [encode("cmd", 0, 1.0, q=np.zeros(7), qd=np.zeros(7),
                                  qdd=np.zeros(7), grip=0.0)],
        }
        for messages in junk.values():
            for message in messages:
                raw.send(message)
        replies = []
        deadline = time.monotonic() + 30
        while len(replies) < 2 and time.monotonic() < deadline:
            if raw.poll(100):
                replies.append(decode(raw.recv()))
        assert sorted(r["code"] for r in replies) == ["no_session", "version"]
        assert all(r.kind == "refuse" for r in replies)
        link = LinkFollower(address(server_port), spec, 1000.0, connect_timeout_s=60).connect()
        rejected = link.welcome["rejected"]
        for reason, messages in junk.items():
            assert rejected[reason] == len(messages), (reason, rejected)
        link.close()
        with socket.create_connection(("127.0.0.1", server_port)) as tcp:  # not even ZeroMQ
            tcp.sendall(b"GET / HTTP/1.1\r\n\r\n" + bytes(range(256)) * 4)
        link = LinkFollower(address(server_port), spec, 1000.0, connect_timeout_s=60).connect()
        q = np.asarray(spec.home, float)
        for _ in range(200):
            link.step(q, np.zeros(7), np.zeros(7))
            time.sleep(0.001)
        assert link.states.newest > 100 and link.mode in ("ramp", "follow")  # still serving
        link.close()
    finally:
        raw.close(linger=0)
        context.term()
        summary = stop_server(server)
    assert summary["engagements"] >= 1


def test_the_wrong_robot_is_refused_in_one_line(ports):
    server_port, _ = ports
    server = start_server(server_port)
    wait_until_serving(server_port)
    result = subprocess.run(
        [sys.executable, "-m", "acef.cli", "teleop", "--robot", "xarm7", "--follower",
         address(server_port), "--seconds", "1"], capture_output=True, text=True, timeout=120)
    stop_server(server)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "drives 'panda'" in result.stderr and "--robot panda" in result.stderr


def test_a_bad_bind_address_is_one_line_and_no_hang():
    result = subprocess.run([sys.executable, "-m", "acef.cli", "robot-server", "--robot",
                             "panda", "--seconds", "1", "--bind", "udp://127.0.0.1:5555"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert "is not tcp://HOST:PORT" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("options, says", [
    (("--view", "web"), "--view web draws a follower simulated in this process"),
    (("--leader", "/dev/null", "--glove", "14043"), "does not travel over the link"),
])
def test_what_the_link_cannot_carry_is_refused_in_one_line(options, says):
    result = subprocess.run([sys.executable, "-m", "acef.cli", "teleop", "--follower",
                             address(free_port()), "--seconds", "1", *options],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert says in result.stderr


def test_no_server_is_one_clear_error():
    with pytest.raises(Exception, match="no robot server answered") as err:
        LinkFollower(address(free_port()), get_spec("panda"), 1e3,
                     connect_timeout_s=0.3).connect()
    assert type(err.value).__name__ == "DeviceError"


def test_hardware_leader_lets_go_and_is_re_armed_over_a_pulled_cable(ports, tmp_path):
    """The real Dynamixel driver on the XM430 emulator, the robot on a robot-server process:
    a pulled cable turns the motors' torque off (the registers say so), and once the robot
    follows again the loop re-arms them through the driver's own checks."""
    from acef.assembly.builder import ScriptedPlan, scripted_operator, start_tip
    from acef.devices.calibration import LeaderCalibration
    from acef.devices.leader_hw import open_leader
    from acef.emulators.dynamixel import DynamixelEmulator
    from acef.emulators.leader_plant import LeaderPlant
    from acef.ik import AugmentedIK
    from acef.leader.sim import SimulatedLeader
    from acef.retarget import Clutch, WorkspaceMap
    from acef.robots.scene import TableLayout
    from acef.teleop.clock import RateClock
    from acef.teleop.loop import TeleopLoop
    from acef.teleop.session import FixedOrientation

    server_port, proxy_port = ports
    server = start_server(server_port)
    spec = get_spec("panda")
    ik = AugmentedIK(spec)
    home_tcp = ik.tcp_pose()[0]
    sim = SimulatedLeader(timestep=0.001)
    start = sim.arm.pose_for_tip(start_tip(home_tcp, TableLayout().table_top_in_base, 1.5))
    sim.reset(start)
    workspace = WorkspaceMap.anchored(sim.arm.fk(start), home_tcp, 1.5)
    operator = scripted_operator(ScriptedPlan(lambda home, table: [(60.0, home, "rest", 1.0)]),
                                 workspace, sim.arm.fk(start), 0.0, home_tcp)
    offsets = (0.3, 1.0, 2.0)
    plant = LeaderPlant(sim, offsets=offsets, directions=(1, 1, 1),
                        tip_force=lambda s: operator.force(s.tip_position, s.tip_velocity,
                                                           0.001))
    path = LeaderCalibration(
        ids=(1, 2, 3), offsets=tuple(o % (2 * math.pi) for o in offsets), directions=(1, 1, 1),
        leader_spec=sim.arm.spec.name, model_numbers=(1020,) * 3, baud=4_000_000,
    ).save(tmp_path / "leader.json")
    with contextlib.ExitStack() as stack:
        proxy = stack.enter_context(FaultProxy(address(proxy_port), address(server_port)))
        # the link first: the leader's bus watchdog runs from the moment it is armed
        link = LinkFollower(address(proxy_port), spec, 1000.0, connect_timeout_s=60)
        stack.callback(link.close)
        link.connect()
        emulator = stack.enter_context(DynamixelEmulator((1, 2, 3), plant, lockstep_s=0.001))
        leader = stack.enter_context(open_leader(
            emulator.port, calibration_path=path, install_signal_handlers=False,
            latency_ms=10.0, max_failures=50, fault_budget_s=2.0))
        loop = TeleopLoop.anchored(leader, sim.arm, FixedOrientation(), link, ik,
                                   Clutch(workspace))
        loop.clock = RateClock(1000.0, realtime=True)
        loop.clock.start()

        def tick_until(condition) -> None:
            deadline = time.monotonic() + 60
            while not condition():
                assert time.monotonic() < deadline
                loop.tick()

        def torque(value: int) -> bool:
            """The motors' Torque Enable registers are `value`."""
            return all(emulator.register(i, "torque_enable") == value for i in (1, 2, 3))

        # a broadcast Torque Enable has no reply: the emulator applies it a moment later, so
        # the loop ticks on (keeping the bus watchdog fed) until the registers show it
        tick_until(lambda: link.mode == "follow" and torque(1))
        proxy.set(cut=True)
        tick_until(lambda: loop.leader_off)
        assert link.lost()
        tick_until(lambda: torque(0))
        proxy.set()
        tick_until(lambda: not loop.leader_off)
        tick_until(lambda: torque(1) and link.cue_gain() == 1.0)
        assert not link.lost()
        loop.stop()
        wait_for(lambda: torque(0), timeout=5.0)
        telemetry = loop.telemetry()["link"]
    summary = stop_server(server)
    assert telemetry["leader_stops"] == 1 and telemetry["watchdog"]["recoveries"] == 1
    assert summary["holds"] == 1
    assert_robot_safe(summary)
    assert_leader_safe(telemetry)


def test_the_leader_learns_the_contact_source_and_gets_the_estimate_with_the_state(ports):
    """The robot server's welcome names where its contact estimate comes from; the estimate
    travels with every state: zero in free motion, up (+z, on the robot) once the leader
    drives the robot into the table."""
    from acef.ik.solver import AugmentedIK
    from acef.robots.scene import TableLayout

    server_port, _ = ports
    server = start_server(server_port)
    spec = get_spec("panda")
    link = LinkFollower(address(server_port), spec, 1e3, connect_timeout_s=60).connect()
    try:
        assert link.contact_source.startswith("simulated follower: momentum observer")
        assert link.telemetry()["server"]["contact_source"] == link.contact_source
        ik = AugmentedIK(spec)
        ik.reset(link.q)
        position, quat = ik.tcp_pose()
        table = TableLayout().table_top_in_base
        below = table - 0.02
        free, pressed = [], []
        tick = 0.001
        for _ in range(round(6.0 / tick)):
            if link.mode == "follow":
                position[2] = max(below, position[2] - 0.1 * tick)
            q = ik.step(position, quat, tick)
            link.step(q, np.zeros(spec.dof))
            force = link.contact_force().copy()
            if position[2] > table + 0.03:
                free.append(force)
            elif position[2] == below:
                pressed.append(force)
            time.sleep(tick)
    finally:
        link.close()
    assert stop_server(server)["contact_source"] == link.contact_source
    free, pressed = np.array(free), np.array(pressed)
    assert len(pressed) > 1000  # a second and more at the bottom
    held = np.median(pressed[-500:], axis=0)
    moving = np.percentile(np.linalg.norm(free, axis=1), 95)  # the model error in free motion
    assert held[2] > 10.0 and held[2] > 2 * moving, (held, moving)
    assert held[2] > 3 * np.abs(held[:2]).max()  # mostly the table's normal force
