"""The paper's ablation (Table I): four velocity terms × four stability metrics, and the cue.

Each trial is a contact-rich session by a simulated operator (approach, press, drag, lift,
fast free motion) whose hand impedance, timing, press depth and motion amplitude are drawn
from a seeded generator; every velocity term sees the same trials (paired). Two conditions,
labelled apart: the paper's formula as written (instantaneous follower speed), which acef's
defaults follow since the cue study, and acef's defaults before it (a speed peak-hold and
other parameters). Each trial also runs once with the
feedback off: the reference that the leader-only jerk anomaly is measured against.

Metrics are defined in `acef.metrics.stability` and `acef.metrics.cue`, their parameters are
printed with the table, and the ranking of the terms is recomputed under other values of
each metric's parameter (HF cutoff, anomaly k, jerk window) to show how much it depends on
them. With one trial the spread is unknown: null in JSON, never ± 0.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from acef.assembly.builder import Plan, RobotWaypoints, ScriptedPlan, build_sim_teleop
from acef.assembly.runlog import RunLog, run_scenario
from acef.experiments import DEFAULT_TRIALS
from acef.experiments.cue_study import PREVIOUS
from acef.experiments.task_tables import machine
from acef.feedback.spring import FeedbackConfig
from acef.metrics.cue import CueParams, cue_report
from acef.metrics.intervals import mean_interval, paired_difference, verdict
from acef.metrics.stability import (
    high_frequency_energy_ratio,
    leader_only_jerk_anomaly,
    max_local_jerk,
    stability_report,
)
from acef.metrics.tasks import bootstrap_mean_interval
from acef.operator.hand import HandImpedance
from acef.robots.registry import get_spec

# Table I of the paper: term -> (HF energy ratio, max local jerk, leader-only jerk anomaly %,
# feedback correlation). Units of the jerk are not stated there.
PAPER_TABLE_I = {
    "abs": (0.123, 0.00064, 0.00, 0.758),
    "v2": (0.132, 0.00219, 0.39, 0.521),
    "exp": (0.211, 0.00273, 4.59, 0.686),
    "tanh": (0.131, 0.00139, 0.81, 0.662),
}
TERMS = ("abs", "v2", "exp", "tanh")
# key, title, better, digits; the first four are Table I's columns in its order
METRICS = (
    ("hf_energy_ratio", "High Freq. Energy Ratio", "min", 3),
    ("max_local_jerk_m_s3", "Max Local Jerk (m/s³)", "min", 3),
    ("leader_only_jerk_anomaly_pct", "Leader-only Jerk Anomaly (%)", "min", 2),
    ("feedback_correlation", "Feedback Correlation (of magnitudes)", "max", 3),
    ("signed_r", "Signed r (pooled)", "max", 3),
    ("onset_ms", "Onset median (ms)", "min", 0),
    ("in_contact_r", "In-contact r", "max", 2),
    ("free_motion_rms_N", "Free-motion rms (N)", "min", 2),
)
TERM_LABELS = {"abs": "\\|v\\|", "v2": "v²", "exp": "exp(v)", "tanh": "tanh(v)"}  # md-escaped
CONDITIONS = {
    "paper": ("The paper's formula as written: instantaneous follower speed, no peak-hold; "
              "these are acef's paper-cue defaults since the cue study (alpha, K, D, v_ref "
              "and the cap are acef's: the paper gives none)",
              {"mode": "paper", "speed_hold_s": 0.0}),
    "before": ("acef's defaults before the cue study: 150 ms speed peak-hold, alpha = 1e4, "
               "v_ref = 0.02 m/s, D = 4", {"mode": "paper", **PREVIOUS}),
}
# The same sessions under the observer cue (acef's default mode, which has no velocity term):
# one row beside the terms, so Table I's metrics compare the two cue modes on paired trials.
OBSERVER_LABEL = ("The observer cue (acef's default: the follower's contact-force estimate, "
                  "no velocity term) on the same sessions")
# Each metric's parameter and the values its ranking is recomputed under.
SENSITIVITY = {
    "hf_energy_ratio": ("cutoff_hz", (2.0, 5.0, 10.0)),
    "leader_only_jerk_anomaly_pct": ("k", (3.0, 5.0, 8.0)),
    "max_local_jerk_m_s3": ("jerk_window_s", (0.05, 0.1, 0.2)),
}
DEFAULTS = {"cutoff_hz": 10.0, "k": 5.0, "jerk_window_s": 0.1}


@dataclass(frozen=True)
class Trial:
    """One simulated operator's session: the drawn parameters."""

    stiffness: float
    damping: float
    tempo: float
    depth: float
    drag: float
    sweep: float
    seed: int


def draw_trials(n: int, seed: int) -> list[Trial]:
    rng = np.random.default_rng(seed)
    return [
        Trial(
            stiffness=float(rng.uniform(250, 700)),
            damping=float(rng.uniform(4, 12)),
            tempo=float(rng.uniform(0.8, 1.25)),
            depth=float(rng.uniform(0.03, 0.06)),
            drag=float(rng.uniform(0.08, 0.18)),
            sweep=float(rng.uniform(0.1, 0.18)),
            seed=int(rng.integers(1 << 30)),
        )
        for _ in range(n)
    ]


def session_plan(trial: Trial) -> Plan:
    def plan(home: np.ndarray, table: float) -> RobotWaypoints:
        k = trial.tempo
        c = np.array([home[0], 0.0, table])
        z = np.array([0.0, 0.0, 1.0])
        side = np.array([0.0, 1.0, 0.0])
        steps = [
            (0.8, home, "rest"),
            (1.2, c + 0.03 * z, "approach"),
            (0.8, c - 0.5 * trial.depth * z, "contact"),
            (0.8, c - trial.depth * z, "press"),
            (1.2, c + trial.drag * side - 0.8 * trial.depth * z, "drag"),
            (0.8, c + trial.drag * side + 0.15 * z, "lift"),
            (0.6, c - trial.sweep * side + 0.15 * z, "fast"),
            (0.6, c + trial.sweep * side + 0.15 * z, "fast"),
            (0.8, home, "home"),
        ]
        return [(d * k, p, label, 1.0) for d, p, label in steps]
    return plan


def run_session(robot: str, config: FeedbackConfig, trial: Trial) -> tuple[RunLog, float]:
    """One trial under one feedback configuration; the log and its sample rate."""
    system = build_sim_teleop(
        get_spec(robot), ScriptedPlan(session_plan(trial)), feedback=config,
        hand=HandImpedance(trial.stiffness, trial.damping), seed=trial.seed,
    )
    log, _ = run_scenario(system, system.duration)
    return log, 1.0 / system.loop.dt


def run_metrics(log: RunLog, reference: RunLog, fs: float, config: FeedbackConfig) -> dict:
    """Table I's figures and the cue's for one run, plus each sensitivity variant."""
    contact = log.sensed_contact(fs)
    stability = stability_report(fs, log.tip, log.ee, log.rendered_force, contact,
                                 reference=(reference.tip, reference.ee))
    cue = cue_report(log.rendered_force, contact, fs, CueParams(cap=config.max_force))
    onset = cue["timing"]["onset"]["median_s"]
    variants = {
        "hf_energy_ratio": [high_frequency_energy_ratio(log.rendered_force, fs, c)
                            for c in SENSITIVITY["hf_energy_ratio"][1]],
        "leader_only_jerk_anomaly_pct": [
            leader_only_jerk_anomaly(log.tip, log.ee, reference.tip, reference.ee, fs, k)
            for k in SENSITIVITY["leader_only_jerk_anomaly_pct"][1]],
        "max_local_jerk_m_s3": [max_local_jerk(log.tip, fs, w)
                                for w in SENSITIVITY["max_local_jerk_m_s3"][1]],
    }
    return {
        **{key: stability[key] for key, *_ in METRICS[:4]},
        "signed_r": cue["signed_correlation"]["r_pooled"],
        "onset_ms": None if onset is None else 1e3 * onset,
        "in_contact_r": cue["fidelity"]["r"],
        "free_motion_rms_N": cue["free_motion"]["rms_N"],
        "variants": variants,
        "params": stability["params"],
        "cue_params": cue["params"],
    }


def cell(values: list[float | None]) -> dict[str, Any]:
    """Mean and sample sd over trials; sd is None with fewer than two (spread unknown)."""
    seen = [v for v in values if v is not None]
    return {
        "mean": float(np.mean(seen)) if seen else None,
        "sd": float(np.std(seen, ddof=1)) if len(seen) > 1 else None,
        "n": len(seen),
    }


def config_for(condition: str, term: str) -> FeedbackConfig:
    return FeedbackConfig(velocity_term=term, **CONDITIONS[condition][1])


def run_ablation(robot: str = "panda", trials: int = DEFAULT_TRIALS, seed: int = 0) -> dict:
    """Every trial under each formula and term, plus its feedback-free reference. The
    `conditions`, `table` and `comparisons` keys (the paper's formula; one column per term)
    are what `acef experiment report` reads, as for the task experiments."""
    start = time.perf_counter()
    drawn = draw_trials(trials, seed)
    rows: dict[str, dict[str, list[dict]]] = {c: {t: [] for t in TERMS} for c in CONDITIONS}
    observer: list[dict] = []
    for trial in drawn:
        reference, _ = run_session(robot, FeedbackConfig(enabled=False), trial)
        for condition in CONDITIONS:
            for term in TERMS:
                config = config_for(condition, term)
                log, fs = run_session(robot, config, trial)
                rows[condition][term].append(run_metrics(log, reference, fs, config))
        log, fs = run_session(robot, FeedbackConfig(), trial)
        observer.append(run_metrics(log, reference, fs, FeedbackConfig()))
    tables = {
        c: {t: {key: cell([r[key] for r in runs]) for key, *_ in METRICS}
            for t, runs in by_term.items()}
        for c, by_term in rows.items()
    }
    first = rows["paper"][TERMS[0]][0]
    paper = rows["paper"]
    return {
        "experiment": "ablation",
        "title": "Ablation (Table I)",
        "robot": robot,
        "trials": trials,
        "seed": seed,
        "formulas": {c: {"label": label, "feedback": config_for(c, "v2").__dict__}
                     for c, (label, _) in CONDITIONS.items()},
        "tables": tables,
        "observer": {"label": OBSERVER_LABEL, "feedback": FeedbackConfig().__dict__,
                     "table": {key: cell([r[key] for r in observer]) for key, *_ in METRICS},
                     "per_trial": [{k: v for k, v in r.items()
                                    if k not in ("params", "cue_params")} for r in observer]},
        "agreement": {c: agreement(rows[c]) for c in CONDITIONS},
        "sensitivity": sensitivity(rows),
        "conditions": {t: TERM_LABELS[t].replace("\\", "") for t in TERMS},
        "metrics": {key: {"title": title, "better": better, "rate": False, "digits": digits}
                    for key, title, better, digits in METRICS[:4]},
        "table": {t: {key: mean_interval([r[key] for r in paper[t]], seed).to_dict()
                      for key, *_ in METRICS[:4]} for t in TERMS},
        "paper": {t: {key: [PAPER_TABLE_I[t][i], None] for i, (key, *_) in
                      enumerate(METRICS[:4])} for t in TERMS},
        "comparisons": comparisons(paper, seed),
        "params": first["params"],
        "cue_params": first["cue_params"],
        "trial_parameters": [t.__dict__ for t in drawn],
        "per_trial": {c: {t: [{k: v for k, v in r.items() if k not in ("params", "cue_params")}
                              for r in runs] for t, runs in by_term.items()}
                      for c, by_term in rows.items()},
        "wall_seconds": round(time.perf_counter() - start, 1),
        "jobs": 1,
        "machine": machine(),
    }


def comparisons(by_term: dict[str, list[dict]], seed: int = 0) -> list[dict]:
    """Per Table-I metric, the paper's best term against each other term on the same sessions
    (the paper's formula): the paired difference, its interval, the verdict against the
    paper's difference."""
    out = []
    for i, (key, title, better, _) in enumerate(METRICS[:4]):
        pick = min if better == "min" else max
        best = pick(PAPER_TABLE_I, key=lambda t: PAPER_TABLE_I[t][i])
        for other in (t for t in TERMS if t != best):
            diff = paired_difference([r[key] for r in by_term[best]],
                                     [r[key] for r in by_term[other]], seed)
            paper = PAPER_TABLE_I[best][i] - PAPER_TABLE_I[other][i]
            out.append({"metric": key, "title": title, "treatment": best, "baseline": other,
                        "effect": f"paper's comparison: {TERM_LABELS[best]} vs "
                                  f"{TERM_LABELS[other]}",
                        "difference": diff.to_dict(), "paper_difference": paper,
                        "verdict": verdict(diff, paper)})
    return out


def _ranking(means: dict[str, float | None], better: str) -> list[str]:
    """Terms best first; a term without a value ranks last."""
    sign = 1.0 if better == "min" else -1.0
    return sorted(means, key=lambda t: np.inf if means[t] is None else sign * means[t])


def agreement(by_term: dict[str, list[dict]]) -> dict[str, dict]:
    """Per Table-I metric: the best term here and in the paper, and a verdict from the paired
    difference between them (same trials): agrees when the paper's best is best here and its
    lead over the runner-up has an interval that excludes zero; disagrees when another term
    beats it with such an interval; else inconclusive (always so with one trial)."""
    out = {}
    for i, (key, _, better, _) in enumerate(METRICS[:4]):
        means = {t: cell([r[key] for r in runs])["mean"] for t, runs in by_term.items()}
        order = _ranking(means, better)
        paper_best = _ranking({t: v[i] for t, v in PAPER_TABLE_I.items()}, better)[0]
        rival = order[1] if order[0] == paper_best else order[0]
        sign = 1.0 if better == "min" else -1.0
        diffs = [sign * (b[key] - a[key]) for a, b in zip(by_term[paper_best], by_term[rival],
                                                          strict=True)
                 if a[key] is not None and b[key] is not None]  # > 0: the paper's best is better
        interval = bootstrap_mean_interval(diffs)
        if interval is None or interval[0] <= 0.0 <= interval[1]:
            verdict = "inconclusive"
        else:
            verdict = "agrees" if interval[0] > 0.0 else "disagrees"
        out[key] = {"best_here": order[0], "best_in_paper": paper_best, "versus": rival,
                    "paired_difference_interval": interval, "verdict": verdict}
    return out


def sensitivity(rows: dict[str, dict[str, list[dict]]]) -> dict[str, dict]:
    """Per metric: the ranking of the terms under each value of its parameter, per condition,
    and whether the best term (and the whole order) stays the same."""
    out = {}
    better = {key: b for key, _, b, _ in METRICS}
    for key, (param, values) in SENSITIVITY.items():
        per_condition = {}
        for condition, by_term in rows.items():
            orders = {
                str(v): _ranking({t: float(np.mean([r["variants"][key][j] for r in runs]))
                                  for t, runs in by_term.items()}, better[key])
                for j, v in enumerate(values)
            }
            ranked = list(orders.values())
            per_condition[condition] = {
                "rankings": orders,
                "same_best": len({o[0] for o in ranked}) == 1,
                "same_order": all(o == ranked[0] for o in ranked),
            }
        out[key] = {"parameter": param, "values": list(values),
                    "default": DEFAULTS[param], **per_condition}
    return out


def _fmt(c: dict, digits: int) -> str:
    if c["mean"] is None:
        return "—"
    mean = f"{c['mean']:.{digits}f}" if abs(c["mean"]) >= 10 ** -digits or c["mean"] == 0 \
        else f"{c['mean']:.2g}"
    return mean if c["sd"] is None else f"{mean} ± {c['sd']:.{max(digits, 1)}g}"


def format_markdown(result: dict) -> str:
    spread = ("mean ± sd over operators" if result["trials"] > 1
              else "one operator, so the spread is unknown (null in --json)")
    lines = [
        f"Ablation on {result['robot']}, {result['trials']} simulated operator(s) (seed "
        f"{result['seed']}), the same operators for every term; {spread}; the paper's Table I "
        "in brackets. The anomaly is against a feedback-free run of the same motion. The "
        "terms run the paper's cue (`--cue paper`); the last row of the first table is "
        + (result["observer"]["label"].lower() if "observer" in result else "absent") + ".",
    ]
    titles = [title for _, title, _, _ in METRICS]
    for condition, (label, _) in CONDITIONS.items():
        lines += ["", f"**{label}**", "",
                  "| Feedback param | " + " | ".join(titles) + " |",
                  "|---" * (len(METRICS) + 1) + "|"]
        table = result["tables"][condition]
        for term in TERMS:
            cells = [_fmt(table[term][key], digits)
                     + (f" [{PAPER_TABLE_I[term][i]:g}]" if i < 4 else "")
                     for i, (key, _, _, digits) in enumerate(METRICS)]
            lines.append(f"| {TERM_LABELS[term]} | " + " | ".join(cells) + " |")
        if condition == "paper" and "observer" in result:
            cells = [_fmt(result["observer"]["table"][key], digits)
                     for key, _, _, digits in METRICS]
            lines.append("| observer cue (no term) | " + " | ".join(cells) + " |")
        lines.append("")
        for key, title, _, _ in METRICS[:4]:
            a = result["agreement"][condition][key]
            interval = a["paired_difference_interval"]
            why = ("one trial, no interval" if interval is None else
                   f"paired difference {TERM_LABELS[a['best_in_paper']]} vs "
                   f"{TERM_LABELS[a['versus']]}, 95 % interval [{interval[0]:.3g}, "
                   f"{interval[1]:.3g}]")
            lines.append(f"- {title}: best here {TERM_LABELS[a['best_here']]}, paper "
                         f"{TERM_LABELS[a['best_in_paper']]} — {a['verdict']} ({why}).")
    lines += ["", "Ranking sensitivity (best first; each metric recomputed at other values of "
              "its parameter):"]
    for key, s in result["sensitivity"].items():
        title = next(t for k, t, _, _ in METRICS if k == key)
        for condition in CONDITIONS:
            c = s[condition]
            ranks = "; ".join(f"{s['parameter']}={v}: "
                              + " > ".join(TERM_LABELS[t] for t in order)
                              for v, order in c["rankings"].items())
            stable = ("order unchanged" if c["same_order"] else
                      "best unchanged, order changes" if c["same_best"] else "BEST CHANGES")
            lines.append(f"- {title}, {condition}: {ranks} — {stable}")
    p = result["params"]
    cue = result["cue_params"]
    lines += ["", "Parameters: " + ", ".join(f"{k}={v}" for k, v in p.items())
              + "; cue: " + ", ".join(f"{k}={v}" for k, v in cue.items())
              + "; jerk in m/s³ (the paper's unit is not stated); the true contact force is "
              "averaged over 20 ms."]
    return "\n".join(lines)
