"""The paper's ablation (Table I): four velocity terms × four stability metrics.

Each trial is a contact-rich session by a simulated operator (approach, press, drag, lift,
fast free motion) whose hand impedance, timing, press depth and motion amplitude are drawn
from a seeded generator; every velocity term sees the same trials. The metrics are defined in
`acef.metrics.stability` and their parameters are printed with the table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from acef.feedback.factor import VELOCITY_TERMS
from acef.feedback.spring import FeedbackConfig
from acef.metrics.tasks import mean_sd
from acef.operator.hand import HandImpedance
from acef.robots.registry import get_spec
from acef.sim.builder import Plan, RobotWaypoints, ScriptedPlan, build_sim_teleop
from acef.sim.demo import summarise
from acef.sim.runlog import run_scenario

# Table I of the paper: term -> (HF energy ratio, max local jerk, leader-only jerk anomaly %,
# feedback correlation). Units of the jerk are not stated there.
PAPER_TABLE_I = {
    "abs": (0.123, 0.00064, 0.00, 0.758),
    "v2": (0.132, 0.00219, 0.39, 0.521),
    "exp": (0.211, 0.00273, 4.59, 0.686),
    "tanh": (0.131, 0.00139, 0.81, 0.662),
}
METRICS = (
    ("hf_energy_ratio", "High Freq. Energy Ratio", "min"),
    ("max_local_jerk_m_s3", "Max Local Jerk", "min"),
    ("leader_only_jerk_anomaly_pct", "Leader-only Jerk Anomaly (%)", "min"),
    ("feedback_correlation", "Feedback Correlation", "max"),
)
TERM_LABELS = {"abs": "\\|v\\|", "v2": "v²", "exp": "exp(v)", "tanh": "tanh(v)"}  # md-escaped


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


def run_trial(robot: str, term: str, trial: Trial) -> dict:
    spec = get_spec(robot)
    config = FeedbackConfig(velocity_term=term)
    system = build_sim_teleop(
        spec, ScriptedPlan(session_plan(trial)), feedback=config,
        hand=HandImpedance(trial.stiffness, trial.damping), seed=trial.seed,
    )
    log, wall = run_scenario(system, system.duration)
    summary = summarise(log, wall, spec.name, config, 1.0 / system.loop.dt)
    return summary["stability"]


def run_ablation(robot: str = "panda", trials: int = 3, seed: int = 0) -> dict:
    drawn = draw_trials(trials, seed)
    results: dict[str, list[dict]] = {term: [] for term in VELOCITY_TERMS}
    for trial in drawn:
        for term in VELOCITY_TERMS:
            results[term].append(run_trial(robot, term, trial))
    table = {
        term: {key: mean_sd([r[key] for r in rows]) for key, _, _ in METRICS}
        for term, rows in results.items()
    }
    return {
        "robot": robot,
        "trials": trials,
        "seed": seed,
        "table": {
            term: {key: {"mean": m, "sd": s} for key, (m, s) in row.items()}
            for term, row in table.items()
        },
        "agreement": agreement(table),
        "params": results["v2"][0]["params"] if results["v2"] else {},
        "trial_parameters": [t.__dict__ for t in drawn],
    }


def agreement(table: dict[str, dict[str, tuple[float, float]]]) -> dict[str, dict]:
    """Per metric: the best term in the paper and here, and whether they agree."""
    out = {}
    for i, (key, _, sense) in enumerate(METRICS):
        pick = min if sense == "min" else max
        ours = pick(table, key=lambda t: table[t][key][0])
        paper = pick(PAPER_TABLE_I, key=lambda t: PAPER_TABLE_I[t][i])
        out[key] = {"best_here": ours, "best_in_paper": paper, "agrees": ours == paper}
    return out


def format_markdown(result: dict) -> str:
    lines = [
        f"Ablation on {result['robot']}, {result['trials']} simulated operators (seed "
        f"{result['seed']}); ours: mean ± sd, paper's Table I in brackets.",
        "",
        "| Feedback param | " + " | ".join(title for _, title, _ in METRICS) + " |",
        "|---" * (len(METRICS) + 1) + "|",
    ]
    for term in ("abs", "v2", "exp", "tanh"):
        cells = []
        for i, (key, _, _) in enumerate(METRICS):
            cell = result["table"][term][key]
            sd = cell["sd"] if np.isfinite(cell["sd"]) else 0.0
            cells.append(f"{cell['mean']:.3g} ± {sd:.2g} [{PAPER_TABLE_I[term][i]:g}]")
        lines.append(f"| {TERM_LABELS[term]} | " + " | ".join(cells) + " |")
    lines.append("")
    for key, title, _ in METRICS:
        a = result["agreement"][key]
        verdict = "agrees with" if a["agrees"] else "DISAGREES with"
        lines.append(
            f"- {title}: best here {TERM_LABELS[a['best_here']]}, paper "
            f"{TERM_LABELS[a['best_in_paper']]} — the simulation {verdict} the paper."
        )
    p = result["params"]
    lines.append("")
    lines.append(
        "Parameters: " + ", ".join(f"{k}={v}" for k, v in p.items())
        + "; jerk in m/s³ (the paper's unit is not stated); correlation against the true contact"
        " force averaged over 20 ms."
    )
    return "\n".join(lines)
