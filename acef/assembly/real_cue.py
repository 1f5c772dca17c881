"""The force cue on a real robot's adapter, measured against its emulator's physics.

The simulated operator on the simulated leader drives a real follower adapter (`acef.followers`)
through `touch_plan` (onto the table at ≈ 3 mm/s, holding still while it feels the table, then
up), in real time; the emulator behind the adapter logs the true contact force at every physics
step. The rendered cue per tick and the true force (interpolated to the tick's time, one clock:
`time.perf_counter` is shared by processes) go through the cue metrics (`acef.metrics.cue`).

Two cue sources per robot, so the figures rank the real thing above what would fool them:
`torques` / `tcp_force` / `external` (the adapter's estimate of the contact force, its
`contact_source`, rendered by the observer cue) against `tracking` (the paper's cue unchanged:
the tracking error alone, which a stiff position servo barely has; on the Panda, the lag of its
soft joint impedance).

What talks to what: xArm — the real SDK over TCP to the emulator process (wire level); UR — the
real RTDE receive interface over TCP, servoJ through the API-level stand-in; Panda — panda-py's
API on the in-process stand-in (see README "Real robots").
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Iterator
from typing import Any

import numpy as np

from acef.assembly.session import sim_operator_on
from acef.errors import AcefError, InputError
from acef.feedback.spring import FeedbackConfig
from acef.followers.wrench import CueConfig
from acef.metrics.cue import CueParams, cue_report
from acef.robots.registry import get_spec
from acef.teleop.clock import RateClock

RATE_HZ = 500.0
MAX_SECONDS = 40.0  # the plan with its pauses; a run never goes on longer
STALE_S = 0.5  # a shared, loaded host stalls the SDK's report thread past the 0.1 s default
TRACKING_ONLY = CueConfig(deadband=1e9)  # no contact estimate: the reported TCP is the FK's
SOURCES = {"xarm6": ("torques", "tracking"), "xarm7": ("torques", "tracking"),
           "ur5e": ("tcp_force", "tracking"), "panda": ("external", "tracking")}


@contextlib.contextmanager
def emulated_follower(robot: str, cue: CueConfig | None, dt: float) -> Iterator[tuple[Any, Any]]:
    """The adapter for `robot` on its emulator: (follower, truth) with truth's `record()` and
    `recorded()` (time, contact force on the robot) in the emulator."""
    spec = get_spec(robot)
    with contextlib.ExitStack() as stack:
        if robot.startswith("xarm"):
            from acef.emulators.process import EmulatorProcess, loopback_host
            from acef.followers.xarm import XArmFollower

            emu = stack.enter_context(EmulatorProcess(
                "acef.emulators.xarm:XArmEmulator", spec=robot, host=loopback_host(30003)))
            follower = XArmFollower.connect(spec, emu.address["host"],
                                            emu.address["control_port"], dt=dt, cue=cue,
                                            stale_s=STALE_S)
            truth = _Remote(emu)
        elif robot == "ur5e":
            import rtde_receive

            from acef.emulators.process import EmulatorProcess, loopback_host
            from acef.emulators.ur import RTDEControlStandIn
            from acef.followers.ur import VARIABLES, URFollower

            emu = stack.enter_context(EmulatorProcess(
                "acef.emulators.ur:UREmulator", spec=robot, host=loopback_host(30004)))
            receive = rtde_receive.RTDEReceiveInterface(emu.address["host"], 500.0, VARIABLES)
            follower = URFollower(spec, RTDEControlStandIn(emu), receive, dt, cue=cue,
                                  watchdog_hz=1.0)
            truth = _Remote(emu)
        elif robot == "panda":
            from acef.emulators import franka
            from acef.followers.franka import PandaFollower

            truth = franka.PandaStandIn(max_missed_cycles=10_000)  # a shared host stalls
            stack.callback(truth.close)
            follower = PandaFollower(spec, truth, franka.controllers, dt)
        else:
            raise InputError(f"no emulated real robot {robot!r}; valid: {', '.join(SOURCES)}")
        stack.callback(follower.close)
        yield follower, truth


class _Remote:
    """An emulator process's ground truth, called like the in-process stand-in's."""

    def __init__(self, emu: Any):
        self.emu = emu

    def record(self) -> None:
        self.emu.call("record")

    def recorded(self) -> np.ndarray:
        return self.emu.call("recorded")


def measure(robot: str, source: str, feedback: FeedbackConfig | None = None,
            rate_hz: float = RATE_HZ) -> dict:
    """One run of the touch plan on `robot` with the cue from `source`; the cue figures."""
    if source not in SOURCES.get(robot, ()):
        raise InputError(f"cue source {source!r} on {robot}: valid "
                         f"{', '.join(SOURCES.get(robot, ()))}")
    feedback = dataclasses.replace(feedback or FeedbackConfig(),
                                   mode="paper" if source == "tracking" else "observer")
    cue = TRACKING_ONLY if source == "tracking" and robot != "panda" else None
    rows: list[tuple[float, ...]] = []
    ended = "plan"
    with emulated_follower(robot, cue, 1.0 / rate_hz) as (follower, truth):
        system = sim_operator_on(follower, get_spec(robot), feedback)
        loop = system.loop
        loop.clock = RateClock(rate_hz, realtime=True)
        truth.record()
        loop.clock.start()
        duration = min(system.duration or MAX_SECONDS, MAX_SECONDS)
        try:
            for _ in range(round(duration * rate_hz)):
                tick = loop.tick()
                rows.append((time.perf_counter(),
                             *system.workspace.direction_to_robot(tick.feedback.force)))
        except AcefError as exc:  # a controller's stop ends the run; what came before counts
            ended = f"{type(exc).__name__}: {exc}"
        finally:
            loop.stop()
        true = truth.recorded()
    log = np.array(rows)
    t, rendered = log[:, 0], log[:, 1:4]
    contact = np.stack([np.interp(t, true[:, 0], true[:, k]) for k in (1, 2, 3)], axis=1)
    report = cue_report(rendered, contact, rate_hz, CueParams(cap=feedback.max_force))
    return {"robot": robot, "source": source, "ticks": len(t), "seconds": float(t[-1] - t[0]),
            "ended_by": ended, "peak_contact_n": float(np.max(np.linalg.norm(contact, axis=1))),
            "peak_rendered_n": float(np.max(np.linalg.norm(rendered, axis=1))), **report}


def format_row(r: dict) -> str:
    """One run in one line: what an operator would ask of the cue."""

    def num(value: float | None, fmt: str) -> str:
        return "n/a" if value is None else format(value, fmt)

    timing, fid, free = r["timing"], r["fidelity"], r["free_motion"]
    return (f"{r['robot']:<6} {r['source']:<9} {r['seconds']:5.1f} s  peak contact "
            f"{r['peak_contact_n']:5.1f} N, cue {r['peak_rendered_n']:4.2f} N  r_pooled "
            f"{num(r['signed_correlation']['r_pooled'], '+.2f')}  events {timing['events']}, "
            f"onset {num(timing['onset']['median_s'], '.3f')} s (missed "
            f"{timing['onset']['missed']}), release {num(timing['release']['median_s'], '.3f')}"
            f" s  in-contact r {num(fid.get('r'), '+.2f')}  free-motion p95 "
            f"{num(free.get('p95_N'), '.2f')} N  ended by {r['ended_by'][:60]}")
