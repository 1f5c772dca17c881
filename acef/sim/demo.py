"""`acef demo`: the whole system on the built-in simulation, with a simulated operator.

The operator drives the follower down onto the table, presses, drags along it, lifts off and
moves fast in free space. The run is scored on what the paper claims: the rendered force
follows the true contact force, free motion feels free, and the loop keeps a 1 kHz rate.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from acef.feedback.spring import FeedbackConfig
from acef.metrics.stability import feedback_correlation, stability_report
from acef.robots.registry import get_spec
from acef.sim.builder import RobotWaypoints, ScriptedPlan, SimTeleop, build_sim_teleop
from acef.teleop.clock import RateClock
from acef.teleop.loop import Tick
from acef.view import Status, open_view
from acef.view.web import LOOPBACK

CONTACT_WINDOW_S = 0.02  # the true force is read as a 50 Hz force sensor would
CONTACT_THRESHOLD_N = 1.0
NOMINAL_SECONDS = 10.8


def demo_plan(seconds: float = NOMINAL_SECONDS):
    """The demo's plan in the robot frame, stretched to `seconds`; the gripper stays closed."""
    k = seconds / NOMINAL_SECONDS

    def plan(home: np.ndarray, table: float) -> RobotWaypoints:
        c = np.array([home[0], 0.0, table])
        side = np.array([0.0, 0.15, 0.0])
        up = np.array([0.0, 0.0, 0.15])
        z = np.array([0.0, 0.0, 0.01])
        steps = [
            (1.0, home, "rest"),
            (1.5, c + 3 * z, "approach"),
            (1.0, c - 2 * z, "contact"),
            (1.0, c - 5 * z, "press"),
            (1.5, c + side - 4 * z, "drag"),
            (1.0, c + side + up, "lift"),
            (0.6, c - side + up, "fast"),
            (0.6, c + side + up, "fast"),
            (0.6, c - side + up, "fast"),
            (1.0, home, "home"),
        ]
        return [(d * k, np.asarray(p, dtype=float), label, 1.0) for d, p, label in steps]

    return plan


@dataclass
class RunLog:
    """Per-tick signals of a run, in the robot frame (forces in N, positions in m)."""

    time: np.ndarray
    label: np.ndarray
    rendered_force: np.ndarray
    felt_force: np.ndarray
    contact_force: np.ndarray
    factor: np.ndarray
    delta_ee: np.ndarray
    tip: np.ndarray
    ee: np.ndarray
    leader_torque: np.ndarray
    tick_s: np.ndarray


def smoothed(signal: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average along time (the first axis)."""
    if window <= 1:
        return signal
    kernel = np.ones(window) / window
    pad = [(window // 2, window - 1 - window // 2)] + [(0, 0)] * (signal.ndim - 1)
    padded = np.pad(signal, pad, mode="edge")
    return np.apply_along_axis(lambda s: np.convolve(s, kernel, mode="valid"), 0, padded)


def run_scenario(system: SimTeleop, seconds: float,
                 on_tick: Callable[[Tick], None] | None = None) -> tuple[RunLog, float]:
    """Tick the loop for `seconds` of simulated time; returns the log and the wall time.
    `on_tick` (e.g. a live view's `publish`) sees every tick."""
    loop, rig = system.loop, system.rig
    n = round(seconds / loop.dt)
    cols = {name: np.zeros((n, 3)) for name in (
        "rendered", "felt", "contact", "delta", "tip", "ee", "torque")}
    factor, stamps, work, labels = np.zeros(n), np.zeros(n), np.zeros(n), []
    start = time.perf_counter()
    for i in range(n):
        tick = loop.tick()
        if on_tick is not None:
            on_tick(tick)
        stamps[i] = tick.time
        cols["rendered"][i] = system.workspace.direction_to_robot(tick.feedback.force)
        cols["felt"][i] = system.workspace.direction_to_robot(system.operator.hand.felt_force)
        cols["contact"][i] = system.contact.on_robot(system.follower.data)
        cols["delta"][i] = tick.feedback.delta_ee
        cols["tip"][i] = tick.tip
        cols["ee"][i] = tick.ee
        cols["torque"][i] = tick.leader_torque
        factor[i] = tick.feedback.factor
        work[i] = tick.work_s
        labels.append(rig.label)
    wall = time.perf_counter() - start
    log = RunLog(
        stamps, np.array(labels), cols["rendered"], cols["felt"], cols["contact"], factor,
        cols["delta"], cols["tip"], cols["ee"], cols["torque"], work,
    )
    return log, wall


def summarise(log: RunLog, wall: float, robot: str, config: FeedbackConfig, fs: float) -> dict:
    window = max(1, round(CONTACT_WINDOW_S * fs))
    contact = smoothed(log.contact_force, window)
    contact_norm = np.linalg.norm(contact, axis=1)
    rendered_norm = np.linalg.norm(log.rendered_force, axis=1)
    in_contact = contact_norm > CONTACT_THRESHOLD_N
    free = (log.label == "fast") & ~in_contact
    r, lag = feedback_correlation(log.rendered_force, contact, fs)
    delta_norm = np.linalg.norm(log.delta_ee, axis=1)
    stability = stability_report(fs, log.tip, log.ee, log.rendered_force, contact)
    sim_seconds = float(log.time[-1]) if log.time.size else 0.0
    return {
        "robot": robot,
        "feedback": config.enabled,
        "velocity_term": config.velocity_term,
        "feedback_correlation": float(r),
        "feedback_lag_s": float(lag),
        "contact_feedback_mean_N": float(rendered_norm[in_contact].mean()) if in_contact.any()
        else 0.0,
        "contact_force_mean_N": float(contact_norm[in_contact].mean()) if in_contact.any()
        else 0.0,
        "free_motion_feedback_rms_N": float(np.sqrt(np.mean(rendered_norm[free] ** 2)))
        if free.any() else 0.0,
        "tracking_error_mm_p95": float(np.percentile(delta_norm[free], 95) * 1e3)
        if free.any() else 0.0,
        "felt_force_contact_mean_N": float(np.linalg.norm(log.felt_force, axis=1)[in_contact]
                                           .mean()) if in_contact.any() else 0.0,
        "leader_torque_max_Nm": float(np.abs(log.leader_torque).max()),
        "tick_us_median": float(np.median(log.tick_s) * 1e6),
        "tick_us_p99": float(np.percentile(log.tick_s, 99) * 1e6),
        "realtime_factor": sim_seconds / float(log.tick_s.sum()) if log.tick_s.size else 0.0,
        "wall_realtime_factor": sim_seconds / wall if wall > 0 else 0.0,
        "sim_seconds": sim_seconds,
        "wall_seconds": wall,
        "stability": stability,
        "params": {
            "alpha": config.alpha, "v_ref_m_s": config.v_ref, "stiffness_N_m": config.stiffness,
            "damping_N_s_m": config.damping, "max_force_N": config.max_force,
            "contact_window_s": CONTACT_WINDOW_S, "contact_threshold_N": CONTACT_THRESHOLD_N,
            "rate_hz": fs,
        },
    }


def plot(log: RunLog, summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(10, 9), sharex=True)
    t = log.time
    contact = np.linalg.norm(smoothed(log.contact_force, 20), axis=1)
    ax = axes[0]
    ax.plot(t, np.linalg.norm(log.rendered_force, axis=1), label="rendered on leader (N)")
    ax.set_ylabel("leader force (N)")
    twin = ax.twinx()
    twin.plot(t, contact, color="tab:red", alpha=0.6, label="true contact at follower (N)")
    twin.set_ylabel("contact force (N)")
    ax.set_title(
        f"{summary['robot']}: feedback {'on' if summary['feedback'] else 'off'}, "
        f"h = {summary['velocity_term']}, r = {summary['feedback_correlation']:.2f}"
    )
    ax.legend(loc="upper left")
    twin.legend(loc="upper right")
    axes[1].plot(t, log.factor)
    axes[1].set_ylabel("feedback factor")
    axes[2].plot(t, np.linalg.norm(log.delta_ee, axis=1) * 1e3)
    axes[2].set_ylabel("|Δee| (mm)")
    axes[3].plot(t, log.tick_s * 1e6, lw=0.5)
    axes[3].axhline(1e6 / summary["params"]["rate_hz"], color="k", ls="--", lw=0.8)
    axes[3].set_ylabel("tick (µs)")
    axes[3].set_xlabel("time (s)")
    for label in ("contact", "drag", "lift", "fast", "home"):
        idx = np.flatnonzero(log.label == label)
        if idx.size:
            for a in axes:
                a.axvline(t[idx[0]], color="0.8", lw=0.8)
            axes[0].text(t[idx[0]], axes[0].get_ylim()[1] * 0.9, label, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_demo(
    robot: str = "panda",
    seconds: float = NOMINAL_SECONDS,
    out: Path | None = None,
    feedback: FeedbackConfig | None = None,
    hand_input: str = "trigger",
    view: str = "auto",
    view_host: str = LOOPBACK,
    view_port: int = 0,
) -> dict:
    """The scored demo; `hand_input="glove"` closes a dexterous hand through the glove; with a
    view (`--view web|native`) it runs in real time, to be watched."""
    spec = get_spec(robot)
    config = feedback or FeedbackConfig()
    with build_sim_teleop(spec, ScriptedPlan(demo_plan(seconds)), feedback=config,
                          hand_input=hand_input) as system:
        live = open_view(view, system.loop, system.follower, person=False, host=view_host,
                         port=view_port, status=Status(mode=f"acef demo: {spec.name}, simulated "
                                                       "operator on the simulated leader"))
        try:
            if live is not None:
                system.loop.clock = RateClock(1.0 / system.loop.dt, realtime=True)
                system.loop.clock.start()
            log, wall = run_scenario(system, system.duration,
                                     live.publish if live is not None else None)
        finally:
            if live is not None:
                live.close()
    summary = summarise(log, wall, spec.name, config, 1.0 / system.loop.dt)
    telemetry = system.loop.telemetry()
    summary["stages"] = telemetry.pop("stages")
    summary["loop"] = telemetry
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
        plot(log, summary, out / "demo.png")
    return summary


def format_summary(summary: dict) -> str:
    s = summary
    return "\n".join([
        f"robot {s['robot']}  feedback {'on' if s['feedback'] else 'off'}  "
        f"velocity term {s['velocity_term']}",
        f"  feedback correlation r = {s['feedback_correlation']:.3f} "
        f"(lag {s['feedback_lag_s'] * 1e3:.0f} ms)",
        f"  in contact: rendered {s['contact_feedback_mean_N']:.2f} N for "
        f"{s['contact_force_mean_N']:.1f} N at the follower",
        f"  fast free motion: rendered rms {s['free_motion_feedback_rms_N']:.2f} N, "
        f"tracking error p95 {s['tracking_error_mm_p95']:.1f} mm",
        f"  tick median {s['tick_us_median']:.0f} µs, p99 {s['tick_us_p99']:.0f} µs, "
        f"real-time factor {s['realtime_factor']:.2f} at {s['params']['rate_hz']:.0f} Hz "
        f"({s['wall_realtime_factor']:.2f} with the demo's logging)",
        loop_line(s["loop"]),
    ])


def loop_line(loop: dict) -> str:
    """The loop's health in one line: deadlines, lateness, IK."""
    return (f"  loop: {loop['deadline_misses']} of {loop['ticks']} ticks missed their "
            f"{1e6 / loop['rate_hz']:.0f} µs deadline (worst by {loop['worst_lateness_us']:.0f}"
            f" µs), {loop['late_wakeups']} late wake-ups, {loop['ik_no_solution_ticks']} IK "
            "steps without a solution")
