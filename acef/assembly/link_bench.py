"""`acef bench link`: the link on loopback, with a robot server in its own process.

- **Round trip** at the loop's 1 kHz: the time a command takes to reach the server and its
  state to come back, less the time the server held it (`RoundTrip`); and the one-way age of
  the state each tick used. Here the leader sleeps on its socket (`LinkFollower.listen`), so
  a state's arrival is stamped when it comes, not at the next tick; the teleop loop does not
  (its clock sleeps plainly: waking for every state cost it deadlines on a loaded machine),
  so a teleop summary's round trip also holds up to one leader tick.
- **Sustained rate**: commands sent as fast as the leader side can, and how many the server
  took in (a fresh server, so its count is this phase's alone).
- **Time to the safe state**: the cable pulled three times through `FaultProxy`; how long
  after the last command the robot held, and after the last good state the leader let go.
- **Force-cue onset** over the link vs in-process, on the demo's press, both in real time:
  the force-cue metric's onset (`acef.metrics.cue.onset_release`: true contact on the robot
  above 1 N → rendered force above 0.5 N). Both forces are put on one 1 kHz grid of the
  leader's clock (`on_grid`: what was true, and what was felt, at each instant); over the link
  the contact is stamped by the robot server and moved onto the leader's clock, so the figure
  includes the state's trip back.
"""

from __future__ import annotations

import json
import math
import signal
import socket
import subprocess
import sys
import time

import numpy as np

from acef.assembly.builder import ScriptedPlan, build_sim_teleop
from acef.assembly.cue import touch_clearance
from acef.assembly.demo import demo_plan
from acef.errors import DeviceError
from acef.link.client import LinkFollower
from acef.link.proxy import FaultProxy
from acef.metrics.cue import CueParams, contact_events, onset_release
from acef.robots.registry import get_spec
from acef.robots.spec import RobotSpec
from acef.teleop.clock import RateClock

GRID_HZ = 1000.0
PRESS_S = 4.5  # the demo's plan reaches the table at ~3 s and presses until 4.5 s
ONSET_TRIALS = 3
RATE_HZ = 1000.0
PULLS = 3


def on_grid(times: np.ndarray, values: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """`values` (rows, at non-decreasing `times`) as they stood at each instant of `grid`:
    the newest row at or before it; zero before the first."""
    index = np.searchsorted(times, grid, side="right") - 1
    out = np.zeros((grid.size, *values.shape[1:]))
    known = index >= 0
    out[known] = values[index[known]]
    return out


def cue_onset(rendered_t: np.ndarray, rendered: np.ndarray, contact_t: np.ndarray,
              contact: np.ndarray) -> float | None:
    """The force-cue metric's onset (s) of the first contact event, with both forces (N, 3)
    put on one `GRID_HZ` grid from the first rendered sample to the last; None when there is
    no contact event or the cue never came."""
    grid = np.arange(rendered_t[0], rendered_t[-1], 1.0 / GRID_HZ)
    felt, true = on_grid(rendered_t, rendered, grid), on_grid(contact_t, contact, grid)
    p = CueParams()
    true_norm, felt_norm = np.linalg.norm(true, axis=1), np.linalg.norm(felt, axis=1)
    events = contact_events(true_norm, GRID_HZ, p.contact_on, p.merge_gap_s, p.min_event_s)
    if not events:
        return None
    return onset_release(felt_norm, true_norm, GRID_HZ, events[:1], p.rendered_on)[
        "onset"]["per_event_s"][0]


class _Server:
    """`acef robot-server` in a child process on a free loopback port."""

    def __init__(self, robot: str):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            self.address = f"tcp://127.0.0.1:{s.getsockname()[1]}"
        self.process = subprocess.Popen(
            [sys.executable, "-m", "acef.cli", "robot-server", "--robot", robot, "--bind",
             self.address, "--json"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
            text=True)

    def stop(self) -> dict:
        self.process.send_signal(signal.SIGTERM)
        out, _ = self.process.communicate(timeout=60)
        if self.process.returncode != 0:
            raise DeviceError(f"the benchmark's robot server failed (exit "
                              f"{self.process.returncode})")
        return json.loads(out)


def _connect(server: _Server, spec: RobotSpec) -> LinkFollower:
    return LinkFollower(server.address, spec, RATE_HZ, connect_timeout_s=120.0).connect()


def _paced(link: LinkFollower, spec: RobotSpec, seconds: float) -> dict:
    """Home targets at 1 kHz in real time: the round trip and the state's age."""
    home, zero = np.asarray(spec.home, float), np.zeros(spec.dof)
    clock = RateClock(RATE_HZ, realtime=True, sleep=link.listen)
    step_s = np.zeros(round(seconds * RATE_HZ))
    clock.start()
    for i in range(step_s.size):
        t0 = time.perf_counter()
        link.step(home, zero, zero)
        step_s[i] = time.perf_counter() - t0
        clock.wait(step_s[i])
    return {"rtt_ms": link.round_trip.rtt.summary_ms(), "state_age_ms": link.age.summary_ms(),
            "step_us": {"median": float(np.median(step_s)) * 1e6,
                        "p99": float(np.percentile(step_s, 99)) * 1e6},
            "states": link.states.summary(), "loop": clock.summary()}


def _sustained(spec: RobotSpec, robot: str, seconds: float) -> tuple[dict, dict]:
    """The sustained rate on a fresh server; then pulled cables through a proxy, for the
    time each side takes to its safe state."""
    server = _Server(robot)
    try:
        link = _connect(server, spec)
        home, zero = np.asarray(spec.home, float), np.zeros(spec.dof)
        start = time.perf_counter()
        while time.perf_counter() - start < seconds:
            link.step(home, zero, zero)
        elapsed = time.perf_counter() - start
        sent, dropped = link.sent, link.send_dropped
        link.close()
        leader = _pull_cables(spec, server)
    finally:
        summary = server.stop()
    received = summary["commands"]["received"] - leader.pop("commands_sent")
    sustained = {"seconds": elapsed, "offered_hz": (sent + dropped) / elapsed,
                 "sent_hz": sent / elapsed, "dropped_at_send": dropped,
                 "server_received_hz": received / elapsed}
    safe = {"pulls": PULLS, "robot_holds": summary["holds"],
            "robot_worst_hold_after_ms": summary["worst_hold_after_ms"],
            "robot_budget_ms": summary["dead_time_ms"] + 20.0, **leader}
    return sustained, safe


def _pull_cables(spec: RobotSpec, server: _Server) -> dict:
    """`PULLS` pulls of 0.5 s through a proxy, the leader paced at 1 kHz holding still."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        listen = f"tcp://127.0.0.1:{s.getsockname()[1]}"
    time.sleep(0.2)  # the previous leader's commands have stopped: a new one may take over
    with FaultProxy(listen, server.address) as proxy:
        link = LinkFollower(listen, spec, RATE_HZ, connect_timeout_s=60.0).connect()
        home, zero = np.asarray(spec.home, float), np.zeros(spec.dof)
        clock = RateClock(RATE_HZ, realtime=True)
        clock.start()
        for tick in range(round((1.0 + PULLS) * RATE_HZ)):
            if tick >= 1000 and tick % 500 == 0:  # 0.5 s pulled, 0.5 s back, from 1 s on
                proxy.set(cut=tick % 1000 == 0)
            t0 = time.perf_counter()
            link.step(home, zero, zero)
            clock.wait(time.perf_counter() - t0)
        w = link.watchdog.summary()
        out = {"leader_losses": w["losses"], "leader_worst_let_go_after_ms":
               w["worst_let_go_after_ms"], "leader_budget_ms": w["stale_ms"] + w["ramp_ms"],
               "commands_sent": proxy.counts["to_robot"].forwarded}
        link.close()
    return out


def _press(spec: RobotSpec, link: LinkFollower | None) -> dict:
    """The demo's approach and press in real time; the onset of the cue and the loop's misses."""
    system = build_sim_teleop(spec, ScriptedPlan(demo_plan(clearance=touch_clearance(spec))),
                              drive=link)
    loop = system.loop
    loop.clock = RateClock(1.0 / loop.dt, realtime=True)
    n = round(PRESS_S / loop.dt)
    rendered_t, rendered = np.zeros(n), np.zeros((n, 3))
    contact_t, contact = np.zeros(n), np.zeros((n, 3))
    loop.clock.start()
    for i in range(n):
        tick = loop.tick()
        rendered_t[i] = time.perf_counter()
        rendered[i] = tick.feedback.force
        if link is None:
            contact[i] = system.contact.on_robot(system.follower.data)
            contact_t[i] = rendered_t[i]
        else:
            contact[i] = link.contact if link.contact.size else 0.0
            contact_t[i] = link.state_time
    telemetry = loop.telemetry()
    if link is not None:
        _return_home(link, loop.ik.q, spec)
    order = np.argsort(contact_t, kind="stable")  # the clock offset may be refined mid-run
    delay = cue_onset(rendered_t, rendered, contact_t[order], contact[order])
    return {"onset_ms": None if delay is None else delay * 1e3,
            "peak_contact_N": float(np.linalg.norm(contact, axis=1).max()),
            "peak_rendered_N": float(np.linalg.norm(rendered, axis=1).max()),
            "deadline_misses": telemetry["deadline_misses"], "ticks": telemetry["ticks"]}


def _return_home(link: LinkFollower, q: np.ndarray, spec: RobotSpec, seconds: float = 1.5) -> None:
    """Bring the robot server's robot back home in joint space, for the next trial."""
    home, zero = np.asarray(spec.home, float), np.zeros(spec.dof)
    clock = RateClock(RATE_HZ, realtime=True)
    clock.start()
    n = round(seconds * RATE_HZ)
    for k in range(1, n + 1):
        s = 0.5 - 0.5 * math.cos(math.pi * min(1.0, 1.2 * k / n))
        link.step(q + s * (home - q), zero, zero)
        clock.wait(0.0)


def _spread(values: list[float | None]) -> dict:
    kept = [v for v in values if v is not None]
    return {"median_ms": float(np.median(kept)) if kept else None,
            "min_ms": min(kept) if len(kept) > 1 else None,
            "max_ms": max(kept) if len(kept) > 1 else None, "runs_ms": values}


def run_link_bench(robot: str = "panda", seconds: float = 3.0,
                   trials: int = ONSET_TRIALS) -> dict:
    spec = get_spec(robot)
    sustained, safe_state = _sustained(spec, robot, seconds)
    server = _Server(robot)
    try:
        link = _connect(server, spec)
        paced = _paced(link, spec, seconds)
        runs: dict[str, list[dict]] = {"in_process": [], "link": []}
        for _ in range(trials):  # alternated, so a change in the machine's load hits both
            runs["in_process"].append(_press(spec, None))
            runs["link"].append(_press(spec, link))
        link_telemetry = link.telemetry()
        link.close()
    finally:
        server_summary = server.stop()
    onsets = {k: _spread([r["onset_ms"] for r in v]) for k, v in runs.items()}
    a, b = onsets["link"]["median_ms"], onsets["in_process"]["median_ms"]
    return {
        "robot": spec.name, "loopback": True, "rate_hz": RATE_HZ,
        "rtt_ms": paced["rtt_ms"], "state_age_ms": paced["state_age_ms"],
        "paced": paced, "sustained": sustained, "safe_state": safe_state,
        "onset": {**onsets, "link_minus_in_process_ms": None if a is None or b is None
                  else a - b, "trials": trials, "runs": runs,
                  "measure": "acef.metrics.cue.onset_release on a 1 kHz grid of the leader's "
                             "clock, CueParams defaults", "params": CueParams().as_dict()},
        "link_session": {k: link_telemetry[k] for k in ("states", "commands", "watchdog")},
        "server": {k: server_summary[k] for k in (
            "commands", "holds", "engagements", "worst_hold_after_ms", "steps", "seconds")},
        "targets": {"rtt_median_ms": 0.5, "sustained_hz": 1000.0, "onset_difference_ms": 5.0},
    }


def format_link_bench(result: dict) -> str:
    def ms(value: float | None) -> str:
        return "n/a" if value is None else f"{value:.2f} ms"

    rtt, age, s, o = result["rtt_ms"], result["state_age_ms"], result["sustained"], \
        result["onset"]
    return "\n".join([
        f"link on loopback ({result['robot']}, leader at {result['rate_hz']:.0f} Hz):",
        f"  round trip median {ms(rtt['median_ms'])}, p99 {ms(rtt['p99_ms'])} (n {rtt['n']}); "
        f"state age median {ms(age['median_ms'])}, p99 {ms(age['p99_ms'])}; the leader's "
        f"step {result['paced']['step_us']['median']:.0f} µs median",
        f"  sustained: {s['sent_hz']:.0f} commands/s sent, {s['server_received_hz']:.0f}/s "
        f"received by the server ({s['dropped_at_send']} dropped at send: the queue was full)",
        f"  pulled cable: the robot held {ms(result['safe_state']['robot_worst_hold_after_ms'])} "
        f"after the last command at worst (budget {result['safe_state']['robot_budget_ms']:.0f}"
        f" ms); the leader let go {ms(result['safe_state']['leader_worst_let_go_after_ms'])} "
        f"after the last good state (budget {result['safe_state']['leader_budget_ms']:.0f} ms)",
        f"  cue onset (median of {o['trials']}): in-process {ms(o['in_process']['median_ms'])}, "
        f"over the link {ms(o['link']['median_ms'])}, difference "
        f"{ms(o['link_minus_in_process_ms'])}",
    ])
