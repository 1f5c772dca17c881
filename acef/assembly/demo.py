"""`acef demo`: the whole system on the built-in simulation, with a simulated operator.

The operator drives the follower down onto the table, presses, drags along it, lifts off and
moves fast in free space; then the follower holds payloads of 0.1–0.6 kg. The run is scored
on what the paper claims, as a haptics engineer would measure it (`acef.metrics.cue`): the
rendered force points the way the true contact force does, is felt early, grows with the
contact and with the load, free motion feels free, and the loop keeps a 1 kHz rate.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from acef.assembly.builder import RobotWaypoints, ScriptedPlan, build_sim_teleop
from acef.assembly.cue import (
    CueSetup,
    check_targets,
    cue_params,
    format_cue,
    format_targets,
    leader_passivity,
    reflex_note,
    run_payloads,
    target_values,
    touch_clearance,
)
from acef.assembly.runlog import CONTACT_WINDOW_S, RunLog, run_scenario
from acef.feedback.spring import FeedbackConfig
from acef.metrics.cue import AXES, cue_report
from acef.metrics.stability import stability_report
from acef.robots.registry import get_spec
from acef.sim.model_error import ModelError
from acef.teleop.clock import RateClock
from acef.view import Status, open_view
from acef.view.web import LOOPBACK

NOMINAL_SECONDS = 10.8


def demo_plan(seconds: float = NOMINAL_SECONDS, clearance: float = 0.0,
              depth: float = 0.005):
    """The demo's plan in the robot frame, stretched to `seconds`; the gripper stays closed.

    Depths are taken at the surface the hand touches (`clearance` above the table top:
    `acef.assembly.cue.touch_clearance`): the press goes `depth` below it and the drag 5/8 of
    that, inside a real arm's envelope on the built-in arms (5 mm: 10-25 N on their soft
    followers, under the 40 N at which a Panda's collision reflex stops; the demo's follower
    reports when its estimate passes that limit: the touch-down on the xArm 7's stiffer
    follower and the stick-slip of a finger dragged across the table still do)."""
    k = seconds / NOMINAL_SECONDS

    def plan(home: np.ndarray, table: float) -> RobotWaypoints:
        c = np.array([home[0], 0.0, table + clearance])
        side = np.array([0.0, 0.15, 0.0])
        up = np.array([0.0, 0.0, 0.15])
        mm = np.array([0.0, 0.0, 0.001])
        down = np.array([0.0, 0.0, depth])
        steps = [
            (1.0, home, "rest"),
            (1.5, c + 15 * mm, "approach"),
            (1.0, c - 1 * mm, "contact"),
            (1.0, c - down, "press"),
            (1.5, c + side - 0.625 * down, "drag"),
            (1.0, c + side + up, "lift"),
            (0.6, c - side + up, "fast"),
            (0.6, c + side + up, "fast"),
            (0.6, c - side + up, "fast"),
            (1.0, home, "home"),
        ]
        return [(d * k, np.asarray(p, dtype=float), label, 1.0) for d, p, label in steps]

    return plan


def summarise(log: RunLog, wall: float, robot: str, config: FeedbackConfig, fs: float) -> dict:
    """The run's cue figures (`cue`), the ablation's (`stability`) and the loop's timing."""
    contact = log.sensed_contact(fs)
    params = cue_params(config, get_spec(robot).contact_limit)
    contact_norm = np.linalg.norm(contact, axis=1)
    rendered_norm = np.linalg.norm(log.rendered_force, axis=1)
    in_contact = contact_norm > params.contact_on
    fast = (log.label == "fast") & ~in_contact
    delta_norm = np.linalg.norm(log.delta_ee, axis=1)
    sim_seconds = float(log.time[-1]) if log.time.size else 0.0

    def mean_over(x: np.ndarray, mask: np.ndarray) -> float | None:
        return float(x[mask].mean()) if mask.any() else None

    return {
        "robot": robot,
        "feedback": config.enabled,
        "velocity_term": config.velocity_term,
        "cue": cue_report(log.rendered_force, contact, fs, params),
        "contact_feedback_mean_N": mean_over(rendered_norm, in_contact),
        "contact_force_mean_N": mean_over(contact_norm, in_contact),
        "felt_force_contact_mean_N": mean_over(np.linalg.norm(log.felt_force, axis=1),
                                               in_contact),
        "tracking_error_mm_p95": float(np.percentile(delta_norm[fast], 95) * 1e3)
        if fast.any() else None,
        "leader_torque_max_Nm": float(np.abs(log.leader_torque).max()),
        "tick_us_median": float(np.median(log.tick_s) * 1e6),
        "tick_us_p99": float(np.percentile(log.tick_s, 99) * 1e6),
        "realtime_factor": sim_seconds / float(log.tick_s.sum()) if log.tick_s.size else 0.0,
        "wall_realtime_factor": sim_seconds / wall if wall > 0 else 0.0,
        "sim_seconds": sim_seconds,
        "wall_seconds": wall,
        "stability": stability_report(fs, log.tip, log.ee, log.rendered_force, contact),
        "params": {**dataclasses.asdict(config), "contact_window_s": CONTACT_WINDOW_S,
                   "rate_hz": fs},
    }


def plot(log: RunLog, summary: dict, path: Path) -> None:
    """Signed per-axis forces (rendered on the leader and true contact, both in the robot's
    base frame) with the contact events shaded; then the factor, |Δee| and the tick time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fs = summary["params"]["rate_hz"]
    cue = summary["cue"]
    fig, axes = plt.subplots(6, 1, figsize=(10, 12), sharex=True,
                             gridspec_kw={"height_ratios": [2, 2, 2, 1, 1, 1]})
    t = log.time
    contact = log.sensed_contact(fs)
    for i, axis in enumerate(AXES):
        ax = axes[i]
        ax.plot(t, log.rendered_force[:, i], color="tab:blue", label=f"rendered {axis} (N)")
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_ylabel(f"leader {axis} (N)", color="tab:blue")
        twin = ax.twinx()
        twin.plot(t, contact[:, i], color="tab:red", alpha=0.7, label=f"true contact {axis} (N)")
        twin.set_ylabel(f"contact {axis} (N)", color="tab:red")
        for a, y in ((ax, log.rendered_force[:, i]), (twin, contact[:, i])):
            a.set_ylim(*_symmetric(y))  # zero mid-height on both axes: signs compare by eye
        r = cue["signed_correlation"][f"r_{axis}"]
        ax.set_title(f"{axis}: signed r = {'—' if r is None else f'{r:.2f}'}", fontsize=9,
                     loc="left")
    onset = cue["timing"]["onset"]["median_s"]
    pooled = cue["signed_correlation"]["r_pooled"]
    fig.suptitle(
        f"{summary['robot']}: feedback {'on' if summary['feedback'] else 'off'}, "
        f"h = {summary['velocity_term']}; onset median "
        f"{'—' if onset is None else f'{onset * 1e3:.0f} ms'}, pooled signed r = "
        f"{'—' if pooled is None else f'{pooled:.2f}'}; shaded: contact events "
        f"(> {cue['params']['contact_on']:g} N)", fontsize=10)
    axes[3].plot(t, log.factor)
    axes[3].set_ylabel("factor")
    axes[4].plot(t, np.linalg.norm(log.delta_ee, axis=1) * 1e3)
    axes[4].set_ylabel("|Δee| (mm)")
    axes[5].plot(t, log.tick_s * 1e6, lw=0.5)
    axes[5].axhline(1e6 / fs, color="k", ls="--", lw=0.8)
    axes[5].set_ylabel("tick (µs)")
    axes[5].set_xlabel("time (s)")
    for start, end in cue["event_times_s"]:
        for a in axes:
            a.axvspan(start, end, color="tab:orange", alpha=0.15, lw=0)
    for label in ("contact", "drag", "lift", "fast", "home"):
        idx = np.flatnonzero(log.label == label)
        if idx.size:
            for a in axes:
                a.axvline(t[idx[0]], color="0.8", lw=0.8)
            axes[0].text(t[idx[0]], axes[0].get_ylim()[1] * 0.75, label, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _symmetric(y: np.ndarray) -> tuple[float, float]:
    top = 1.1 * max(float(np.abs(y).max()), 1e-3)
    return -top, top


def run_demo(
    robot: str = "panda",
    seconds: float = NOMINAL_SECONDS,
    out: Path | None = None,
    feedback: FeedbackConfig | None = None,
    hand_input: str = "trigger",
    view: str = "auto",
    view_host: str = LOOPBACK,
    view_port: int = 0,
    model_error: ModelError | None = None,
) -> dict:
    """The scored demo; `hand_input="glove"` closes a dexterous hand through the glove; with a
    view (`--view web|native`) it runs in real time, to be watched. The follower's contact
    estimator is as wrong as a real arm's unless `model_error` says otherwise (`EXACT`: the
    upper bound); the summary says when its estimate passed the robot's contact limit, where a
    real arm's collision reflex would have stopped it (`reflex`)."""
    spec = get_spec(robot)
    config = feedback or FeedbackConfig()
    plan = demo_plan(seconds, touch_clearance(spec))
    with build_sim_teleop(spec, ScriptedPlan(plan), feedback=config, hand_input=hand_input,
                          model_error=model_error) as system:
        live = open_view(view, system.loop, system.follower, person=False, host=view_host,
                         port=view_port, status=Status(mode=f"acef demo: {spec.name}, simulated "
                                                       "operator on the simulated leader"))
        try:
            if live is not None:
                system.loop.clock = RateClock(1.0 / system.loop.dt, realtime=True)
                system.loop.clock.start()
            log, wall = run_scenario(system, system.duration,
                                     live.publish if live is not None else None)
            if live is not None:  # the view stays until the demo ends, not just its motion
                live.hold("demo done: measuring the cue's weight response and writing the "
                          "summary (the view closes when acef demo ends)")
            summary = summarise(log, wall, spec.name, config, 1.0 / system.loop.dt)
            summary["passivity"] = leader_passivity(log, 1.0 / system.loop.dt)
            summary["reflex"] = reflex_note(system)
            summary["contact_source"] = system.follower.contact_source
            telemetry = system.loop.telemetry()
            summary["stages"] = telemetry.pop("stages")
            summary["loop"] = telemetry
            summary["cue"]["weight"] = run_payloads(CueSetup(robot, feedback=config,
                                                             model_error=model_error))
            summary["targets"] = check_targets(target_values(
                summary["cue"], summary["cue"]["weight"], summary["passivity"]))
            if out is not None:
                out.mkdir(parents=True, exist_ok=True)
                (out / "summary.json").write_text(json.dumps(summary, indent=2))
                plot(log, summary, out / "demo.png")
        finally:
            if live is not None:
                live.close()
    return summary


def format_summary(summary: dict) -> str:
    s = summary
    mode = s["params"]["mode"]
    how = (f"velocity term {s['velocity_term']}" if mode == "paper"
           else f"contact estimate: {s.get('contact_source', '—')}")
    return "\n".join([
        f"robot {s['robot']}  feedback {'on' if s['feedback'] else 'off'}  cue {mode} ({how})",
        *format_cue(s["cue"], s["cue"].get("weight")),
        passivity_line(s.get("passivity") or {"min_energy_J":
                                              s["stability"]["passivity_min_energy_J"]}),
        *([f"  REFLEX: {s['reflex']}"] if s.get("reflex") else []),
        *([format_targets(s["targets"])] if "targets" in s else []),
        f"  tick median {s['tick_us_median']:.0f} µs, p99 {s['tick_us_p99']:.0f} µs, "
        f"real-time factor {s['realtime_factor']:.2f} at {s['params']['rate_hz']:.0f} Hz "
        f"({s['wall_realtime_factor']:.2f} with the demo's logging)",
        loop_line(s["loop"]),
    ])


def passivity_line(passivity: dict) -> str:
    """The leader port's passivity observer: its lowest energy, per axis where known."""
    axes = passivity.get("per_axis")
    per = ("; per axis " + ", ".join(f"{a} {v['min_energy_J'] * 1e3:.2f}"
                                     for a, v in axes.items()) + " mJ") if axes else ""
    return f"  passivity observer: min energy {passivity['min_energy_J'] * 1e3:.2f} mJ{per}"


def loop_line(loop: dict) -> str:
    """The loop's health in one line: deadlines, lateness, IK."""
    return (f"  loop: {loop['deadline_misses']} of {loop['ticks']} ticks missed their "
            f"{1e6 / loop['rate_hz']:.0f} µs deadline (worst by {loop['worst_lateness_us']:.0f}"
            f" µs), {loop['late_wakeups']} late wake-ups, {loop['ik_no_solution_ticks']} IK "
            "steps without a solution")
