"""Shared machinery of the task experiments (Tables II and III): conditions, seeded trials,
mean ± sd cells beside the paper's figures, and one agreement line per metric.

Trial i of every condition uses the same seed, so conditions meet the same task instances
(block masses, line position) and the same drawn person: a paired comparison. The paper's
baseline was GELLO (a joint-copy leader without force feedback); ours is ACE-F with the
feedback switched off and an operator who relies on sight alone.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from acef.feedback.spring import FeedbackConfig
from acef.metrics.tasks import mean_sd, success_rate
from acef.sim.builder import TaskOperator, build_sim_teleop
from acef.sim.trial import run_trial

BASELINE_NOTE = (
    "Baseline: the paper's was GELLO (joint-copy, no force feedback) with human users; ours is "
    "ACE-F with feedback off and a simulated operator using the vision strategy. ACE-F rows: "
    "feedback on, force strategy."
)


@dataclass(frozen=True)
class Condition:
    """One row: a task variant, the operator's senses, feedback on or off."""

    key: str
    label: str
    task: str
    senses: str
    feedback: bool
    task_kwargs: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Metric:
    """A column: trial field, title, which way is better, how to print it."""

    key: str
    title: str
    better: str  # "min" or "max"
    digits: int = 1


def trial_seed(seed: int, i: int) -> int:
    return seed * 1000 + i


def run_conditions(
    conditions: list[Condition], trials: int, seed: int, robot: str, max_seconds: float,
    stop_on_success: bool = True,
) -> tuple[dict[str, list[dict]], float]:
    """Every condition on trials 0..N-1; returns the per-trial results and the wall time."""
    start = time.perf_counter()
    results: dict[str, list[dict]] = {}
    for c in conditions:
        rows = []
        for i in range(trials):
            system = build_sim_teleop(
                robot, TaskOperator(c.senses), c.task, feedback=FeedbackConfig(enabled=c.feedback),
                seed=trial_seed(seed, i), **c.task_kwargs,
            )
            rows.append(_plain(run_trial(system, max_seconds, stop_on_success)))
        results[c.key] = rows
    return results, time.perf_counter() - start


def _plain(value: object) -> object:
    """JSON-ready copies: numpy scalars to Python numbers, arrays to lists."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def cell(values: list[float]) -> dict[str, float]:
    """Mean, sample sd (NaN for one value) and count."""
    if not values:
        return {"mean": float("nan"), "sd": float("nan"), "n": 0}
    m, s = mean_sd(values)
    return {"mean": m, "sd": s, "n": len(values)}


def success_cell(rows: list[dict]) -> dict[str, float]:
    return {"mean": success_rate(r["success"] for r in rows), "sd": float("nan"),
            "n": len(rows)}


def direction(a: float, b: float, better: str) -> str:
    """Which of two conditions is better on a metric: "a", "b" or "tie"."""
    if not (np.isfinite(a) and np.isfinite(b)) or np.isclose(a, b):
        return "tie"
    return "a" if (a < b) == (better == "min") else "b"


def agreement(title: str, ours: tuple[float, float], paper: tuple[float, float],
              better: str, names: tuple[str, str]) -> dict:
    """Whether the simulation orders two conditions on a metric as the paper does."""
    here, there = direction(*ours, better), direction(*paper, better)
    label = {"a": names[0], "b": names[1], "tie": "neither"}
    return {
        "metric": title,
        "better_here": label[here],
        "better_in_paper": label[there],
        "agrees": here == there,
    }


def agreement_line(a: dict) -> str:
    verdict = "agrees with" if a["agrees"] else "DISAGREES with"
    return (f"- {a['metric']}: better here {a['better_here']}, in the paper "
            f"{a['better_in_paper']} — the simulation {verdict} the paper's direction.")


def fmt(c: dict, digits: int) -> str:
    if not np.isfinite(c["mean"]):
        return "—"
    sd = f" ± {c['sd']:.{digits}f}" if np.isfinite(c["sd"]) else ""
    return f"{c['mean']:.{digits}f}{sd}"


def paper_cell(value: tuple[float, float | None] | None) -> str:
    if value is None:
        return "n/a"
    mean, sd = value
    return f"{mean:g}" if sd is None else f"{mean:g} ± {sd:g}"


def summarise(
    experiment: str, robot: str, trials: int, seed: int, conditions: list[Condition],
    metrics: list[Metric], paper: dict[str, dict], results: dict[str, list[dict]],
    pairs: list[tuple[str, str]], params: dict,
) -> dict:
    """The table (mean ± sd per condition and metric), agreement per paired metric, params.

    `pairs` are (ACE-F condition, baseline condition) keys compared on each metric the paper
    reports for both.
    """
    table = {
        c.key: {
            m.key: success_cell(results[c.key]) if m.key == "success"
            else cell([float(r[m.key]) for r in results[c.key] if r.get(m.key) is not None])
            for m in metrics
        }
        for c in conditions
    }
    labels = {c.key: c.label for c in conditions}
    lines = [
        agreement(f"{m.title} ({labels[a]} vs {labels[b]})",
                  (table[a][m.key]["mean"], table[b][m.key]["mean"]),
                  (paper[a][m.key][0], paper[b][m.key][0]), m.better, (labels[a], labels[b]))
        for a, b in pairs for m in metrics if m.key in paper[a] and m.key in paper[b]
    ]
    return {
        "experiment": experiment, "robot": robot, "trials": trials, "seed": seed,
        "conditions": labels, "metrics": {m.key: m.title for m in metrics},
        "table": table, "paper": paper, "agreement": lines, "trials_detail": results,
        "params": params, "baseline_note": BASELINE_NOTE,
    }


def markdown(result: dict, title: str, metrics: list[Metric], notes: str = "") -> str:
    lines = [
        f"{title} on {result['robot']}, {result['trials']} trial(s) per condition "
        f"(seed {result['seed']}); ours mean ± sd, the paper's figure in brackets.",
        "",
        "| Method | " + " | ".join(m.title for m in metrics) + " |",
        "|---" * (len(metrics) + 1) + "|",
    ]
    for key, label in result["conditions"].items():
        cells = [
            f"{fmt(result['table'][key][m.key], m.digits)} "
            f"[{paper_cell(result['paper'][key].get(m.key))}]"
            for m in metrics
        ]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", *[agreement_line(a) for a in result["agreement"]], "",
              result["baseline_note"],
              "Parameters: " + ", ".join(f"{k}={v}" for k, v in result["params"].items())
              + (f". {notes}" if notes else "")]
    return "\n".join(lines)
