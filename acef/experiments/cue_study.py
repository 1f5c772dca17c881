"""The force cue's parameter study: what each parameter does to the cue, with the simulated
operator, and the trade-off the defaults sit on.

One evaluation runs three scenarios with one setup: the demo (press, drag, lift, fast free
motion), press-hold-release (2–10 cm/s approaches, contact up to ~40 N) and payload holding
(0.1–0.6 kg). The study varies one parameter at a time from acef's defaults (α, K, D, v_ref,
the speed peak-hold, the workspace scale, the cap, the follower's gains), adds the previous
defaults for comparison, and sweeps α × v_ref for the onset / free-motion trade-off curve.
"""

from __future__ import annotations

import dataclasses
import os
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from acef.assembly.cue import (
    TARGETS,
    CueSetup,
    check_targets,
    cue_params,
    leader_passivity,
    reference_figures,
    reflex_note,
    run_payloads,
    run_press_hold_release,
    target_values,
    touch_clearance,
)
from acef.assembly.demo import demo_plan
from acef.assembly.runlog import run_scenario
from acef.metrics.cue import cue_report
from acef.sim.follower import SimFollower
from acef.sim.model_error import EXACT, ModelError

DEMO_SECONDS = 8.0  # as `make demo`
# The defaults before the study (main, 2026-12), kept as a row of the table.
PREVIOUS = {"alpha": 1e4, "v_ref": 0.02, "stiffness": 150.0, "damping": 4.0,
            "max_force": 4.0, "speed_hold_s": 0.15}
# parameter -> (column title, values); FeedbackConfig fields and the CueSetup's own
SWEEPS: dict[str, tuple[str, tuple[float, ...]]] = {
    "alpha": ("alpha (1/m²)", (1e4, 1e5, 1e6)),
    "stiffness": ("K (N/m)", (75.0, 150.0, 300.0, 600.0)),
    "damping": ("D (N·s/m)", (0.0, 4.0, 12.0)),
    "v_ref": ("v_ref (m/s)", (0.005, 0.02, 0.08)),
    "speed_hold_s": ("speed hold (s)", (0.0, 0.15, 0.4)),
    "max_force": ("cap (N)", (2.0, 4.0, 6.0)),
    "scale": ("workspace scale", (1.0, 1.5, 2.0)),
    "follower_gain": ("follower gains (x spec Kp)", (0.5, 1.0, 3.0)),
}
# Trade-off curves: what buys onset and what it costs. alpha x v_ref trades free motion in
# fast sweeps for onset at brisk touches; the spring K (with D scaled alongside, at the
# defaults' ratio, and at twice it) trades free motion, and passivity unless D keeps up, for
# onset at slow touches and weight discrimination.
CURVES: dict[str, list[tuple[str, dict[str, float]]]] = {
    "alpha x v_ref": [(f"alpha = {a:g}, v_ref = {v:g}", {"alpha": a, "v_ref": v})
                      for a in (1e4, 1e5, 1e6) for v in (0.002, 0.005, 0.02, 0.08)],
    **{f"K, with D = K / {ratio:g}": [(f"K = {k:g}, D = {k / ratio:g}",
                                       {"stiffness": k, "damping": k / ratio})
                                      for k in (75.0, 150.0, 300.0, 450.0, 600.0)]
       for ratio in (18.75, 9.375)},
}
SETUP_FIELDS = ("scale", "follower_gain")


def setup_with(base: CueSetup, **changes: float) -> CueSetup:
    """`base` with some FeedbackConfig fields or CueSetup fields changed."""
    own = {k: v for k, v in changes.items() if k in SETUP_FIELDS}
    cue = {k: v for k, v in changes.items() if k not in SETUP_FIELDS}
    return dataclasses.replace(base, feedback=dataclasses.replace(base.feedback, **cue), **own)


def run_demo_cue(setup: CueSetup, seconds: float = DEMO_SECONDS) -> dict:
    """The demo scenario's cue report and passivity, for any setup."""
    system = setup.build(demo_plan(seconds, touch_clearance(setup.spec())))
    log, _ = run_scenario(system, system.duration)
    fs = 1.0 / system.loop.dt
    params = cue_params(setup.feedback, setup.spec().contact_limit)
    report = cue_report(log.rendered_force, log.sensed_contact(fs), fs, params)
    report["passivity"] = leader_passivity(log, fs)
    report["reflex"] = reflex_note(system)
    report["references"] = reference_figures(log, fs, params)
    report["stages"] = system.loop.telemetry()["stages"]
    return report


def evaluate(setup: CueSetup, ceiling: bool = False, demo_seconds: float = DEMO_SECONDS
             ) -> dict[str, Any]:
    """The cue on all three scenarios, with the targets checked on the two with contact."""
    demo = run_demo_cue(setup, demo_seconds)
    source = SimFollower(setup.spec(), model_error=setup.model_error).contact_source
    press = run_press_hold_release(setup, ceiling=ceiling)
    weight = run_payloads(setup)
    return {
        "setup": {"robot": setup.robot, "scale": setup.scale,
                  "follower_gain": setup.follower_gain, "seed": setup.seed,
                  "feedback": dataclasses.asdict(setup.feedback),
                  "model_error": (setup.model_error or ModelError()).as_dict(),
                  "contact_source": source, "demo_seconds": demo_seconds},
        "demo": demo,
        "press_hold_release": press,
        "payloads": weight,
        "targets": {
            name: check_targets(target_values(report, weight, report["passivity"]))
            for name, report in (("demo", demo), ("press_hold_release", press))
        },
    }


# The cue modes `acef bench feedback` compares: label -> (FeedbackConfig changes, model error)
VARIANTS: dict[str, tuple[dict[str, Any], ModelError | None]] = {
    "observer (default; estimator as wrong as a real arm's)": ({}, None),
    "observer, exact model (upper bound)": ({}, EXACT),
    "paper (Δee spring)": ({"mode": "paper"}, None),
}
SCENARIOS = ("demo", "press_hold_release")


def compare(base: CueSetup, demo_seconds: float = DEMO_SECONDS,
            workers: int | None = None) -> dict[str, Any]:
    """Every cue mode on the demo, press-hold-release and the payloads, and the reference cues
    made from the default's runs, as rows of target figures (and the full reports; the
    default's PHR also scores the signals a cue could be built from: `estimator_ceiling`)."""
    setups = [dataclasses.replace(base, feedback=dataclasses.replace(base.feedback, **changes),
                                  model_error=model_error)
              for changes, model_error in VARIANTS.values()]
    with ProcessPoolExecutor(max_workers=workers or min(len(setups), os.cpu_count() or 1)) as pool:
        results = list(pool.map(_evaluate_at, [(s, demo_seconds, k == 0)
                                               for k, s in enumerate(setups)]))
    rows: dict[str, list[dict]] = {}
    for scenario in SCENARIOS:
        rows[scenario] = [_target_row(label, target_values(
            result[scenario], result["payloads"], result[scenario]["passivity"]))
            for label, result in zip(VARIANTS, results, strict=True)]
        rows[scenario] += [_target_row(f"{name} (made from the default's run)", values)
                           for name, values in results[0][scenario]["references"].items()]
    return {"robot": base.robot, "demo_seconds": demo_seconds, "rows": rows,
            "variants": dict(zip(VARIANTS, results, strict=True))}


def _evaluate_at(args: tuple[CueSetup, float, bool]) -> dict:
    return evaluate(args[0], ceiling=args[2], demo_seconds=args[1])


def _target_row(label: str, values: dict[str, float | None]) -> dict[str, Any]:
    targets = check_targets(values)
    met = [t["met"] for t in targets.values()]
    return {"label": label, "values": values, "met": {k: t["met"] for k, t in targets.items()},
            "targets_met": sum(m is True for m in met),
            "targets": sum(m is not None for m in met)}


TARGET_COLUMNS = (
    ("in_contact_r", "in-contact r", lambda v: f"{v:.2f}"),
    ("signed_r_min", "signed r, worst contact axis", lambda v: f"{v:.2f}"),
    ("angle_median_deg", "angle (median)", lambda v: f"{v:.0f}°"),
    ("onset_median_s", "onset", lambda v: f"{v * 1e3:.0f} ms"),
    ("release_median_s", "release", lambda v: f"{v * 1e3:.0f} ms"),
    ("share_at_cap", "at cap", lambda v: f"{100 * v:.0f} %"),
    ("free_motion_rms_N", "free rms", lambda v: f"{v:.2f} N"),
    ("weight_span_N", "0.1→0.6 kg", lambda v: f"{v:.2f} N"),
    ("passivity_min_axis_J", "passivity, worst axis", lambda v: f"{v * 1e3:.2f} mJ"),
)


def compare_markdown(result: dict[str, Any]) -> str:
    """One table per scenario: a row per cue, a column per target (bold: missed)."""
    lines = []
    for scenario in SCENARIOS:
        title = (f"demo ({result['demo_seconds']:g} s)" if scenario == "demo"
                 else "press-hold-release (2-10 cm/s)")
        lines += [f"**{title}**, {result['robot']}", "",
                  "| cue | " + " | ".join(t for _, t, _ in TARGET_COLUMNS) + " | targets met |",
                  "|---" * (len(TARGET_COLUMNS) + 2) + "|"]
        for row in result["rows"][scenario]:
            cells = []
            for key, _, fmt in TARGET_COLUMNS:
                value, met = row["values"].get(key), row["met"].get(key)
                text = "—" if value is None else fmt(value)
                cells.append(f"**{text}**" if met is False else text)
            lines.append(f"| {row['label']} | " + " | ".join(cells)
                         + f" | {row['targets_met']}/{row['targets']} |")
        lines.append("")
    lines.append("Targets: " + "; ".join(text for _, _, text in TARGETS.values()) + ".")
    return "\n".join(lines)


def row(label: str, result: dict) -> dict[str, Any]:
    """The study's figures for one evaluation."""
    press, demo, weight = result["press_hold_release"], result["demo"], result["payloads"]
    met = [t["met"] for r in result["targets"].values() for t in r.values()]
    return {
        "label": label,
        "onset_ms": _ms(press["timing"]["onset"]["median_s"]),
        "onset_max_ms": _ms(press["timing"]["onset"]["max_s"]),
        "onset_missed": press["timing"]["onset"]["missed"],
        "onset_by_speed_ms": {k: _ms(v) for k, v in press["onset_by_speed"].items()},
        "release_ms": _ms(press["timing"]["release"]["median_s"]),
        "in_contact_r": press["fidelity"]["r"],
        "slope_N_per_N": press["fidelity"]["slope_N_per_N"],
        "share_at_cap": press["fidelity"]["share_at_cap"],
        "free_rms_N": press["free_motion"]["rms_N"],
        "demo_onset_ms": _ms(demo["timing"]["onset"]["median_s"]),
        "demo_free_rms_N": demo["free_motion"]["rms_N"],
        "demo_free_away_rms_N": demo["free_motion"]["rms_away_N"],
        "weight_span_N": weight["span_N"],
        "passivity_min_mJ": 1e3 * min(press["passivity"]["min_energy_J"],
                                      demo["passivity"]["min_energy_J"]),
        "targets_met": sum(m is True for m in met),
        "targets": len(met),
    }


def _ms(x: float | None) -> float | None:
    return None if x is None else 1e3 * x


def run_study(robot: str = "panda", base: CueSetup | None = None,
              workers: int | None = None) -> dict:
    """One-at-a-time sweeps from the defaults, the previous defaults, and the alpha x v_ref
    grid; the evaluations run in `workers` processes (default: one per CPU)."""
    base = base or CueSetup(robot)
    points: list[tuple[str, str, dict[str, float]]] = [("rows", "defaults", {}),
                                                       ("rows", "previous defaults", PREVIOUS)]
    for name, (title, values) in SWEEPS.items():
        current = getattr(base, name) if name in SETUP_FIELDS else getattr(base.feedback, name)
        points += [("rows", f"{title} = {v:g}", {name: v}) for v in values if v != current]
    points += [(curve, label, changes) for curve, entries in CURVES.items()
               for label, changes in entries]
    setups = {repr(setup_with(base, **changes)): setup_with(base, **changes)
              for _, _, changes in points}
    keys = list(setups)
    with ProcessPoolExecutor(max_workers=workers or os.cpu_count()) as pool:
        results = dict(zip(keys, pool.map(_evaluate_with_ceiling,
                                          [(setups[k], k == keys[0]) for k in keys]),
                           strict=True))
    out: dict[str, list[dict]] = {"rows": [], **{curve: [] for curve in CURVES}}
    for table, label, changes in points:
        result = results[repr(setup_with(base, **changes))]
        out[table].append({**row(label, result), "changes": changes})
    return {"robot": robot, "defaults": dataclasses.asdict(base.feedback),
            "scale": base.scale, "follower_gain": base.follower_gain, "rows": out["rows"],
            "curves": {curve: {"points": out[curve], "pareto": pareto(out[curve])}
                       for curve in CURVES},
            "estimator_ceiling": results[keys[0]]["press_hold_release"]["estimator_ceiling"]}


def _evaluate_with_ceiling(args: tuple[CueSetup, bool]) -> dict:
    return evaluate(args[0], ceiling=args[1])


def pareto(points: list[dict]) -> list[str]:
    """Labels of the points no other point beats on both PHR onset and free-motion rms."""
    def key(p: dict) -> tuple[float, float]:
        onset = p["onset_ms"] if p["onset_ms"] is not None else float("inf")
        return onset, p["free_rms_N"]

    def beats(q: dict, p: dict) -> bool:
        (qo, qf), (po, pf) = key(q), key(p)
        return qo <= po and qf <= pf and (qo, qf) != (po, pf)

    return [p["label"] for p in points if not any(beats(q, p) for q in points)]


COLUMNS = (
    ("onset_ms", "PHR onset median (ms)", 0), ("onset_by_speed_ms", "at 2/5/10 cm/s (ms)", 0),
    ("release_ms", "release (ms)", 0), ("in_contact_r", "in-contact r", 2),
    ("slope_N_per_N", "slope (N/N)", 3), ("share_at_cap", "at cap", 2),
    ("free_rms_N", "PHR free rms (N)", 2), ("demo_onset_ms", "demo onset (ms)", 0),
    ("demo_free_rms_N", "demo free rms (N)", 2), ("weight_span_N", "0.1→0.6 kg (N)", 2),
    ("passivity_min_mJ", "passivity min (mJ)", 3),
)


def _cell(value: float | dict | None, digits: int) -> str:
    if isinstance(value, dict):
        return "/".join(_cell(value.get(f"{v} cm/s"), digits) for v in (2, 5, 10))
    return "—" if value is None else f"{value:.{digits}f}"


def _table(rows: list[dict]) -> list[str]:
    lines = ["| setting | " + " | ".join(t for _, t, _ in COLUMNS) + " | targets met |",
             "|---" * (len(COLUMNS) + 2) + "|"]
    for r in rows:
        lines.append(f"| {r['label']} | " + " | ".join(_cell(r[k], d) for k, _, d in COLUMNS)
                     + f" | {r['targets_met']}/{r['targets']} |")
    return lines


def format_markdown(study: dict) -> str:
    d = study["defaults"]
    lines = [
        f"Cue parameter study on {study['robot']} (simulated operator, seed 0; PHR = "
        "press-hold-release at 2-10 cm/s; demo: 8 s). Defaults: " + ", ".join(
            f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in d.items())
        + f", scale={study['scale']:g}, follower gains x{study['follower_gain']:g}. One "
        "parameter changed per row.",
        "",
        *_table(study["rows"]),
        "",
        *[line for name, curve in study["curves"].items() for line in (
            "", f"Trade-off, {name} (* marks the Pareto front of PHR onset and PHR free-motion "
            "rms):", "",
            *_table([{**p, "label": p["label"] + (" *" if p["label"] in curve["pareto"] else "")}
                     for p in curve["points"]]))],
        "",
        "What limits in-contact r on PHR (an uncapped linear renderer of each signal, i.e. the "
        "best any gain reaches): " + "; ".join(
            f"{name}: in-contact r {_cell(c['in_contact_r'], 2)}, pooled signed r "
            f"{_cell(c['pooled_r'], 2)}" for name, c in study["estimator_ceiling"].items()),
    ]
    return "\n".join(lines)
