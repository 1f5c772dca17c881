"""Scenarios that measure the force cue: press-hold-release and payload holding.

Press-hold-release: the simulated operator lowers the follower onto the table at a given
approach speed (2, 5 and 10 cm/s where the hand touches), presses to a depth that gives up to
~40 N, holds, lifts off and waits in free air; each press is one contact event for onset,
release and proportionality.
Payloads: the follower holds still in free air while a load its controller does not know
hangs on the TCP (0.1–0.6 kg, the stacking task's premise); the rendered vertical force per
load gives the weight discrimination.

Both run the real loop through `build_sim_teleop`, the demo's logging (`run_scenario`) and the
cue metrics (`acef.metrics.cue`), with the follower's contact estimator as wrong as a real
arm's (`acef.sim.model_error`; `EXACT` for the upper bound); a scenario whose contact estimate
passes the robot's contact limit, where a real arm's collision reflex would stop it, says so
(`reflex`; `CueSetup.reflex` makes the follower stop there too).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from acef.assembly.builder import (
    SCALE,
    Plan,
    RobotWaypoints,
    ScriptedPlan,
    SimTeleop,
    build_sim_teleop,
)
from acef.assembly.runlog import RunLog, run_scenario
from acef.feedback.spring import FeedbackConfig
from acef.metrics.cue import (
    CueParams,
    cue_report,
    in_contact_fidelity,
    reference_cues,
    signed_correlation,
    weight_discrimination,
)
from acef.metrics.stability import passivity_observer
from acef.operator.hand import HandImpedance
from acef.operator.script import min_jerk
from acef.robots.registry import get_spec
from acef.robots.scene import TABLE
from acef.robots.spec import RobotSpec
from acef.sim.follower import SimFollower
from acef.sim.model_error import ModelError

GRAVITY = 9.81
# (approach speed at the surface in m/s, depth of the target below it in m): each speed
# with a light (~10 N) and a firm (~25 N) press on the Panda, under its 40 N contact limit
PRESSES = ((0.02, 0.004), (0.10, 0.008), (0.05, 0.004), (0.02, 0.008), (0.10, 0.004),
           (0.05, 0.008))
HOVER = 0.015  # each press starts this far above the table (m)
PAYLOADS_KG = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6)
PAYLOAD_HOLD_S = 1.2  # per payload; the mean is taken over its second half


@dataclass(frozen=True)
class CueSetup:
    """Everything a cue scenario varies: the cue's parameters, the workspace scale, the
    follower's PD gains (a factor on the spec's Kp; Kd by its square root, as the soft
    controller scales them), the operator's hand, how wrong the follower's contact estimator
    is (None: as a real arm's) and whether it stops at its collision reflex."""

    robot: str = "panda"
    feedback: FeedbackConfig = field(default_factory=FeedbackConfig)
    scale: float = SCALE
    follower_gain: float = 1.0
    hand: HandImpedance | None = None
    seed: int = 0
    model_error: ModelError | None = None
    reflex: bool = False

    def spec(self) -> RobotSpec:
        spec = get_spec(self.robot)
        if self.follower_gain == 1.0:
            return spec
        return dataclasses.replace(spec, kp=spec.kp * self.follower_gain,
                                   kd=spec.kd * np.sqrt(self.follower_gain))

    def build(self, plan: Plan) -> SimTeleop:
        return build_sim_teleop(self.spec(), ScriptedPlan(plan), feedback=self.feedback,
                                hand=self.hand, seed=self.seed, scale=self.scale,
                                model_error=self.model_error, reflex=self.reflex)


def crossing_duration(above: float, below: float, speed: float) -> float:
    """Duration of a minimum-jerk move from `above` over a surface to `below` under it that
    crosses the surface at `speed` (m/s)."""
    length = above + below
    lo, hi = 0.0, 1.0
    for _ in range(60):  # the phase at which the move reaches the surface
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if min_jerk(mid)[0] < above / length else (lo, mid)
    return length * min_jerk(lo)[1] / speed


def touch_clearance(spec: RobotSpec) -> float:
    """How far above the table top the TCP is when the hand first touches it, in the home
    orientation (the fingertips reach below the TCP): the gap between the table and the
    nearest geom of the TCP's body or the bodies it carries."""
    follower = SimFollower(spec)
    model, data = follower.model, follower.data
    table = int(model.body_geomadr[model.body(TABLE).id])
    hand = {int(model.site_bodyid[follower.index.tcp_site])}
    for body in range(model.nbody):  # parents come before their children
        if int(model.body_parentid[body]) in hand:
            hand.add(body)
    touching = (model.geom_contype | model.geom_conaffinity) > 0
    geoms = [g for g in range(model.ngeom) if touching[g] and int(model.geom_bodyid[g]) in hand]
    gap = min(mujoco.mj_geomDistance(model, data, g, table, 1.0, None) for g in geoms)
    return float(follower.tcp_position()[2] - follower.table_top_in_base - gap)


def press_hold_release_plan(presses: tuple[tuple[float, float], ...] = PRESSES,
                            clearance: float = 0.0) -> Plan:
    """The presses, with depths and speeds taken at the surface the TCP touches at
    (`clearance` above the table top: `touch_clearance`)."""
    def plan(home: np.ndarray, table: float) -> RobotWaypoints:
        c = np.array([home[0], 0.0, table + clearance])
        z = np.array([0.0, 0.0, 1.0])
        steps = [(1.0, home, "rest"), (1.2, c + HOVER * z, "hover")]
        for speed, depth in presses:
            at = f"{speed * 100:g} cm/s"
            steps += [
                (0.4, c + HOVER * z, "hover"),
                (crossing_duration(HOVER, depth, speed), c - depth * z, f"press {at}"),
                (0.8, c - depth * z, f"hold {at}"),
                (crossing_duration(depth, HOVER, speed), c + HOVER * z, f"release {at}"),
            ]
        steps.append((0.6, c + HOVER * z, "hover"))
        return [(d, np.asarray(p, dtype=float), label, 1.0) for d, p, label in steps]
    return plan


def cue_params(config: FeedbackConfig, contact_limit: float | None = None) -> CueParams:
    """The metrics' thresholds for this cue: its cap, and proportionality judged up to the
    follower's contact limit (the config's, the robot's, or the metrics' 40 N)."""
    limit = config.contact_limit if config.contact_limit is not None else contact_limit
    return CueParams(cap=config.max_force,
                     **({"proportional_up_to": limit} if limit is not None else {}))


def reference_figures(log: RunLog, fs: float, params: CueParams) -> dict[str, dict]:
    """The target figures of the cues this run's cue must beat (`reference_cues`: an on/off
    indicator and mirrored copies, made from this run's cue and judged on its contact)."""
    contact = log.sensed_contact(fs)
    return {name: target_values(cue_report(signal, contact, fs, params))
            for name, signal in reference_cues(log.rendered_force, contact, params).items()}


def reflex_note(system: SimTeleop) -> str | None:
    """What the follower's reflex did in this run, in words (None: it did not trip)."""
    reflex = system.follower.reflex
    return None if reflex is None else str(reflex)


def run_press_hold_release(setup: CueSetup | None = None,
                           presses: tuple[tuple[float, float], ...] = PRESSES,
                           ceiling: bool = False) -> dict:
    """The press-hold-release scenario's cue report, with the presses it made (and, with
    `ceiling`, what limits any cue computed from Δee: `estimator_ceiling`)."""
    setup = setup or CueSetup()
    system = setup.build(press_hold_release_plan(presses, touch_clearance(setup.spec())))
    log, _ = run_scenario(system, system.duration)
    fs = 1.0 / system.loop.dt
    report = cue_report(log.rendered_force, log.sensed_contact(fs), fs,
                        cue_params(setup.feedback, setup.spec().contact_limit))
    report["reflex"] = reflex_note(system)
    reflex = system.follower.reflex
    report["reflex_during"] = (None if reflex is None
                               else str(log.label[min(round(reflex.time * fs), len(log) - 1)]))
    report["references"] = reference_figures(log, fs, cue_params(setup.feedback,
                                                                 setup.spec().contact_limit))
    report["presses"] = [{"approach_m_s": v, "depth_m": d} for v, d in presses]
    report["onset_by_speed"] = onset_by_speed(report, log.label, fs)
    report["passivity"] = leader_passivity(log, fs)
    if ceiling:
        report["estimator_ceiling"] = estimator_ceiling(system, log, fs)
    return report


def onset_by_speed(report: dict, labels: np.ndarray, fs: float) -> dict[str, float | None]:
    """Median onset delay of the events that began during each approach speed's presses
    ("2 cm/s": …); a speed whose events all missed gets None."""
    by_speed: dict[str, list[float | None]] = {}
    for (start, _), onset in zip(report["event_times_s"], report["timing"]["onset"]["per_event_s"],
                                 strict=True):
        label = str(labels[min(round(start * fs), len(labels) - 1)])
        speed = label.split(" ", 1)[1] if " " in label else "other"
        by_speed.setdefault(speed, []).append(onset)
    return {speed: (float(np.median([d for d in delays if d is not None]))
                    if any(d is not None for d in delays) else None)
            for speed, delays in by_speed.items()}


def leader_passivity(log: RunLog, fs: float) -> dict[str, float]:
    """The passivity observer at the leader's handle: the hand's force on the device is
    minus the rendered force, the port velocity the tip's."""
    return passivity_observer(-log.rendered_force, np.gradient(log.tip, 1.0 / fs, axis=0), fs)


def estimator_ceiling(system: SimTeleop, log: RunLog, fs: float) -> dict:
    """What limits the cue: the in-contact fidelity of the signals it could be computed from,
    each rendered linearly and without a cap (the best any gain could do):

    - `delta_ee`: the tracking error the paper's cue is built on, −Δee;
    - `joint_statics`: the contact force the follower's joint PD balances at rest,
      F = −(Jᵀ)⁺·Kp·(q* − q) (a sensorless estimate that knows the controller's gains);
    - `observer`: the follower's momentum-observer estimate, the observer cue's input.
    """
    follower = system.follower
    data = mujoco.MjData(follower.model)
    jac = np.zeros((3, follower.model.nv))
    kp = follower.controller.kp
    statics = np.zeros((len(log.q), 3))
    for i, (q_target, q) in enumerate(zip(log.q_target, log.q, strict=True)):
        data.qpos[follower.index.qpos] = q
        mujoco.mj_kinematics(follower.model, data)
        mujoco.mj_comPos(follower.model, data)
        mujoco.mj_jacSite(follower.model, data, jac, None, follower.index.tcp_site)
        statics[i] = -np.linalg.lstsq(jac[:, follower.index.dof].T, kp * (q_target - q),
                                      rcond=None)[0]
    contact = log.sensed_contact(fs)
    params = CueParams()
    out = {}
    for name, signal in (("delta_ee", -log.delta_ee), ("joint_statics", statics),
                         ("observer", log.contact_estimate)):
        fidelity = in_contact_fidelity(signal, contact, math.inf, params.contact_on,
                                       params.proportional_up_to, fs=fs,
                                       min_s=params.min_fidelity_s)
        out[name] = {"in_contact_r": fidelity["r"],
                     "pooled_r": signed_correlation(signal, contact)["r_pooled"]}
    return out


def run_payloads(setup: CueSetup | None = None,
                 masses_kg: tuple[float, ...] = PAYLOADS_KG) -> dict:
    """Weight discrimination: the follower holds still 10 cm above the table while each
    payload in turn hangs on its TCP (an external force the controller does not model)."""
    setup = setup or CueSetup()

    def plan(home: np.ndarray, table: float) -> RobotWaypoints:
        hold = np.array([home[0], 0.0, table + 0.10])
        return [(1.0, home, "rest", 1.0), (1.0, hold, "hold", 1.0),
                (PAYLOAD_HOLD_S * len(masses_kg) + 0.5, hold, "hold", 1.0)]

    system = setup.build(plan)
    follower = system.follower
    body = follower.model.site_bodyid[follower.index.tcp_site]
    run_scenario(system, 2.5)
    down = []
    for mass in masses_kg:
        follower.data.xfrc_applied[body, 2] = -mass * GRAVITY
        log, _ = run_scenario(system, PAYLOAD_HOLD_S)
        settled = log.rendered_force[len(log.rendered_force) // 2:]
        down.append(-float(settled[:, 2].mean()))
    return weight_discrimination(masses_kg, down)


PASSIVITY_TOLERANCE_J = 1e-3  # the observer may dip this far below zero (numerical energy)
# Issue 24's targets for the default cue: figure -> (bound, "max" or "min", what it says)
TARGETS: dict[str, tuple[float, str, str]] = {
    "in_contact_r": (0.85, "min", "in-contact r ≥ 0.85 (contact 1 N to the contact limit)"),
    "signed_r_min": (0.8, "min", "signed r ≥ 0.8 on every axis that carries contact"),
    "angle_median_deg": (20.0, "max", "cue-to-contact angle ≤ 20° (median, in contact)"),
    "onset_median_s": (0.020, "max", "onset ≤ 20 ms (median over contact events)"),
    "release_median_s": (0.050, "max", "release ≤ 50 ms (median)"),
    "share_at_cap": (0.10, "max", "≤ 10 % of in-contact samples at the cap below the limit"),
    "free_motion_rms_N": (0.2, "max", "free-motion rms ≤ 0.2 N (every non-contact sample)"),
    "weight_span_N": (1.0, "min", "≥ 1 N between the 0.1 kg and the 0.6 kg payload"),
    "passivity_min_axis_J": (-PASSIVITY_TOLERANCE_J, "min",
                             "passivity observer ≥ -1 mJ on every axis"),
}


def target_values(cue: dict, weight: dict | None = None,
                  passivity: dict | None = None) -> dict[str, float | None]:
    """The figures the targets bound, from a cue report (with its `contact_axes`), the payload
    scenario and the leader's passivity observer (its per-axis energies)."""
    signed = [cue["signed_correlation"][f"r_{a}"] for a in cue.get("contact_axes", [])]
    return {
        "in_contact_r": cue["fidelity"]["r"],
        "signed_r_min": (None if not signed or any(r is None for r in signed)
                         else min(signed)),
        "angle_median_deg": cue["direction"]["angle_median_deg"],
        "onset_median_s": cue["timing"]["onset"]["median_s"],
        "release_median_s": cue["timing"]["release"]["median_s"],
        "share_at_cap": cue["fidelity"]["share_at_cap"],
        "free_motion_rms_N": cue["free_motion"]["rms_N"],
        "weight_span_N": weight["span_N"] if weight else None,
        "passivity_min_axis_J": (min(a["min_energy_J"] for a in passivity["per_axis"].values())
                                 if passivity else None),
    }


def check_targets(values: dict[str, float | None]) -> dict[str, dict]:
    """Each target with its figure and whether it is met (None: not measured in this run)."""
    out = {}
    for key, (bound, sense, text) in TARGETS.items():
        value = values.get(key)
        met = None if value is None else (value <= bound if sense == "max" else value >= bound)
        out[key] = {"value": value, "bound": bound, "met": met, "target": text}
    return out


def _ms(x: float | None) -> str:
    return "—" if x is None else f"{x * 1e3:.0f} ms"


def _num(x: float | None, digits: int = 2) -> str:
    return "—" if x is None else f"{x:.{digits}f}"


def format_cue(cue: dict, weight: dict | None = None) -> list[str]:
    """The cue figures as summary lines, each with the samples it rests on."""
    s, t, f, m, lag, d = (cue[k] for k in ("signed_correlation", "timing", "fidelity",
                                            "free_motion", "lag", "direction"))
    p = cue["params"]
    lag_note = (" — ON THE BOUND of the search window: the true lag lies outside it"
                if lag["at_bound"] else "")
    fidelity = (f"r {_num(f['r'])} over {f['samples_used']} samples "
                f"({f['samples_used'] / p['fs']:.2f} s), slope "
                f"{_num(f['slope_N_per_N'], 3)} N/N below the cap"
                if f["r"] is not None else f"r — ({f.get('r_reason') or 'undefined'})")
    angle = (f"{_num(d['angle_median_deg'], 0)}° median, {_num(d['angle_p95_deg'], 0)}° p95 "
             f"over {d['samples']} samples" if d["angle_median_deg"] is not None
             else f"— ({d['reason']})")
    lines = [
        f"  cue direction (robot base frame): signed r x {_num(s['r_x'])}, y {_num(s['r_y'])}, "
        f"z {_num(s['r_z'])}; pooled {_num(s['r_pooled'])}; contact on "
        f"{', '.join(cue['contact_axes']) or 'no axis'}; angle to the contact {angle}",
        f"  cue timing over {t['events']} contact events (contact > {p['contact_on']:g} N → "
        f"rendered > {p['rendered_on']:g} N): onset median {_ms(t['onset']['median_s'])}, "
        f"max {_ms(t['onset']['max_s'])}, {t['onset']['missed']} missed; release median "
        f"{_ms(t['release']['median_s'])}, max {_ms(t['release']['max_s'])}",
        f"  in contact up to {p['proportional_up_to']:g} N: {fidelity}; "
        f"{_pct(f['share_at_cap'])} at the {p['cap']:g} N cap ({_pct(f['share_at_cap_all'])} of "
        f"all contact, which peaks at {f['contact_max_N']:.0f} N)",
        f"  free motion ({m['samples']} non-contact samples): rms {_num(m['rms_N'])} N, p95 "
        f"{_num(m['p95_N'])} N; rms {_num(m['rms_away_N'])} N more than "
        f"{p['settle_s'] * 1e3:.0f} ms from contact",
        f"  lag: best {_ms(lag['lag_s'])} (pooled r {_num(lag['r'])}) in "
        f"[{lag['window_s'][0] * 1e3:.0f}, {lag['window_s'][1] * 1e3:.0f}] ms{lag_note}",
    ]
    if cue.get("reflex"):
        lines.append(f"  REFLEX: {cue['reflex']}")
    if weight is not None:
        step = weight["min_step_kg"]
        lines.append(
            f"  weight: {weight['slope_N_per_kg']:.2f} N/kg, {weight['span_N']:.2f} N between "
            f"{min(weight['masses_kg']):g} and {max(weight['masses_kg']):g} kg; "
            f"{weight['step_N']:g} N needs "
            + ("a heavier load (the cue does not grow with mass)" if step is None
               else f"{step:.2f} kg"))
    return lines


def format_targets(targets: dict[str, dict]) -> str:
    marks = {True: "met", False: "MISSED", None: "not measured"}
    return "  targets: " + "; ".join(f"{t['target']}: {marks[t['met']]}"
                                     for t in targets.values())


def _pct(x: float | None) -> str:
    return "—" if x is None else f"{100 * x:.0f} %"
