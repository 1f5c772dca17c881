"""Shared machinery of the task experiments (Tables II and III): a design of conditions,
paired seeded trials, intervals, paired differences and a verdict per metric.

The design crosses the device (ACE-F's leader, or a joint-copy leader like the paper's GELLO)
with the force cue (on, off), and a task's own factor where it has one (the lights, the line's
direction). A joint-copy leader has no motors to render force, so its "feedback on" cell does
not exist: the design has three device × feedback cells, which is what separates the paper's
one comparison (ACE-F with feedback vs GELLO without) into the effect of the feedback (ACE-F
on vs off, same device) and the effect of the device (ACE-F off vs joint-copy, both without
feedback). The operator's senses follow the cell: touch where the device renders a cue.

Trial i of every condition uses the same seed, so conditions meet the same task instances
(block masses, line position) and the same drawn person: comparisons are paired. Means get a
bootstrap 95 % interval, rates a Wilson interval, comparisons the bootstrap interval of the
paired difference, and each comparison the paper made a verdict (`acef.metrics.intervals`):
"agrees" or "disagrees" only when the interval excludes zero, else "inconclusive".
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import platform
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field

import numpy as np

from acef.assembly.builder import TaskOperator, build_sim_teleop
from acef.assembly.trial import run_trial
from acef.experiments import DEFAULT_TRIALS, PAPER_TRIALS
from acef.feedback.spring import FeedbackConfig
from acef.metrics.intervals import Interval, mean_interval, paired_difference, verdict, wilson

DEVICE_LABELS = {"acef": "ACE-F", "joint_copy": "Joint-copy (GELLO-like)"}


@dataclass(frozen=True)
class Condition:
    """One cell of the design: a task variant on a device with the cue on or off."""

    key: str
    label: str
    task: str
    device: str
    feedback: bool
    task_kwargs: dict = field(default_factory=dict)
    robot: str | None = None  # None: the experiment's robot

    @property
    def senses(self) -> str:
        """The operator feels the cue only where the device renders one."""
        return "force" if self.feedback else "vision"


def design(task: str, factor: dict[str, tuple[str, dict]] | None = None,
           devices: tuple[str, ...] = ("acef", "joint_copy"), robot: str | None = None,
           key_prefix: str = "") -> list[Condition]:
    """The realisable device × feedback cells (× `factor`: key suffix → (label, task
    kwargs)), in a fixed order: ACE-F on, ACE-F off, joint-copy (off)."""
    levels = factor or {"": ("", {})}
    cells = [(d, f) for d in devices for f in (True, False) if d == "acef" or not f]
    out = []
    for suffix, (label, kwargs) in levels.items():
        for device, feedback in cells:
            key = f"{key_prefix}{device}_{'on' if feedback else 'off'}" + (
                f"_{suffix}" if suffix else "")
            name = DEVICE_LABELS[device] + (f", feedback {'on' if feedback else 'off'}"
                                            if device == "acef" else "")
            out.append(Condition(key, name + (f", {label}" if label else ""), task, device,
                                 feedback, kwargs, robot))
    return out


@dataclass(frozen=True)
class Metric:
    """A column: the trial field, its title, which way is better (None: no merit by itself),
    a rate (0/1 per trial, Wilson interval) or a mean (bootstrap interval)."""

    key: str
    title: str
    better: str | None  # "min", "max" or None
    digits: int = 1
    rate: bool = False


@dataclass(frozen=True)
class Comparison:
    """Treatment − baseline on paired trials; `paper` names the paper's rows whose
    difference gives the direction the paper reports or claims (None: no verdict)."""

    treatment: str
    baseline: str
    effect: str
    paper: tuple[str, str] | None


def standard_comparisons(suffix: str = "", paper: tuple[str, str] | None = None,
                         what: str = "") -> list[Comparison]:
    """The paper's comparison (ACE-F with feedback vs GELLO) and its two parts at one level of
    the task's factor; the parts are judged against the paper's direction too, since the paper
    credits both the device (IK: no configuration to watch) and the cue (an extra sense) for
    ACE-F's advantage. `paper` names the paper's rows where they are not this level's."""
    s = f"_{suffix}" if suffix else ""
    on, off, jc = f"acef_on{s}", f"acef_off{s}", f"joint_copy_off{s}"
    rows = paper or (on, jc)
    where = f" ({what})" if what else ""
    return [Comparison(on, jc, f"paper's comparison: ACE-F with feedback vs joint-copy{where}",
                       rows),
            Comparison(on, off, f"feedback: ACE-F on vs off{where}", rows),
            Comparison(off, jc, f"device: ACE-F vs joint-copy, both without feedback{where}",
                       rows)]


__all__ = ["DEFAULT_TRIALS", "PAPER_TRIALS", "Comparison", "Condition", "Metric", "design",
           "markdown", "run_experiment", "standard_comparisons"]


def trial_seed(seed: int, i: int) -> int:
    return seed * 1000 + i


def _one_trial(job: tuple[Condition, str, int, float, bool]) -> tuple[str, int, dict, float]:
    condition, robot, seed, max_seconds, stop_on_success = job
    start = time.perf_counter()
    system = build_sim_teleop(
        condition.robot or robot, TaskOperator(condition.senses), condition.task,
        feedback=FeedbackConfig(enabled=condition.feedback), seed=seed,
        device=condition.device, **condition.task_kwargs,
    )
    row = _plain(run_trial(system, max_seconds, stop_on_success))
    row["seed"] = seed
    row["robot"] = condition.robot or robot
    row["wall_s"] = round(time.perf_counter() - start, 2)
    return condition.key, seed, row, row["wall_s"]


def _quiet() -> None:
    """Workers: the simulated clock's late ticks are counted in each trial's telemetry, not
    printed (a simulation runs as fast as it can, never in real time)."""
    logging.getLogger("acef.teleop").setLevel(logging.ERROR)


def run_conditions(
    conditions: list[Condition], trials: int, seed: int, robot: str, max_seconds: float,
    stop_on_success: bool = True, jobs: int = 1,
) -> tuple[dict[str, list[dict]], float]:
    """Every condition on trials 0..N-1 (in `jobs` processes); returns the per-trial results
    (in seed order, whatever the order they finished in) and the wall time."""
    start = time.perf_counter()
    work = [(c, robot, trial_seed(seed, i), max_seconds, stop_on_success)
            for c in conditions for i in range(trials)]
    if jobs > 1:
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(jobs, mp_context=context, initializer=_quiet) as pool:
            done = list(pool.map(_one_trial, work))
    else:
        done = [_one_trial(w) for w in work]
    results: dict[str, list[dict]] = {c.key: [] for c in conditions}
    for key, _, row, _ in sorted(done, key=lambda d: (d[0], d[1])):
        results[key].append(row)
    return results, time.perf_counter() - start


def _plain(value: object) -> object:
    """JSON-ready copies: numpy scalars to Python numbers, arrays to lists, NaN to None."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def values(rows: list[dict], metric: Metric) -> np.ndarray:
    """One value per trial (NaN where a trial has none), in seed order: pairs line up."""
    out = []
    for row in rows:
        v = row.get(metric.key)
        out.append(float(bool(v)) if metric.rate and v is not None
                   else np.nan if v is None else float(v))
    return np.array(out)


def estimate(rows: list[dict], metric: Metric, seed: int = 0) -> Interval:
    """A condition's rate (Wilson) or mean (bootstrap) on a metric."""
    v = values(rows, metric)
    if metric.rate:
        kept = v[np.isfinite(v)]
        return wilson(int(kept.sum()), int(kept.size))
    return mean_interval(v, seed)


def compare(results: dict[str, list[dict]], metrics: list[Metric], paper: dict[str, dict],
            comparisons: list[Comparison], labels: dict[str, str], seed: int = 0) -> list[dict]:
    """Each comparison on each metric: the paired difference with its interval, the paper's
    difference (its figures' means) and the verdict (None where the paper gives no figure)."""
    out = []
    for c in comparisons:
        for m in metrics:
            diff = paired_difference(values(results[c.treatment], m),
                                     values(results[c.baseline], m), seed)
            paper_diff = None
            if c.paper is not None and all(m.key in paper.get(k, {}) for k in c.paper):
                paper_diff = paper[c.paper[0]][m.key][0] - paper[c.paper[1]][m.key][0]
            out.append({
                "metric": m.key, "title": m.title, "effect": c.effect,
                "treatment": c.treatment, "baseline": c.baseline,
                "treatment_label": labels[c.treatment], "baseline_label": labels[c.baseline],
                "difference": diff.to_dict(), "paper_difference": paper_diff,
                "verdict": None if paper_diff is None else verdict(diff, paper_diff),
            })
    return out


def machine() -> dict:
    return {"cpus": os.cpu_count(), "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "load_average": [round(x, 2) for x in os.getloadavg()]}


def summarise(
    experiment: str, title: str, robot: str, trials: int, seed: int,
    conditions: list[Condition], metrics: list[Metric], paper: dict[str, dict],
    results: dict[str, list[dict]], comparisons: list[Comparison], params: dict,
    wall_seconds: float, jobs: int = 1, pooled: dict | None = None, notes: str = "",
) -> dict:
    """The whole result: design, intervals per condition and metric, comparisons with
    verdicts, the paper's figures, every trial, parameters, wall time and machine."""
    labels = {c.key: c.label for c in conditions}
    return {
        "experiment": experiment, "title": title, "robot": robot, "trials": trials,
        "seed": seed,
        "design": {c.key: {"label": c.label, "device": c.device, "feedback": c.feedback,
                           "senses": c.senses, "task": c.task, "task_kwargs": c.task_kwargs,
                           "robot": c.robot or robot} for c in conditions},
        "conditions": labels,
        "metrics": {m.key: {"title": m.title, "better": m.better, "rate": m.rate,
                            "digits": m.digits} for m in metrics},
        "table": {c.key: {m.key: estimate(results[c.key], m, seed).to_dict() for m in metrics}
                  for c in conditions},
        "pooled": pooled or {},
        "comparisons": compare(results, metrics, paper, comparisons, labels, seed),
        "paper": {k: {m: list(v) for m, v in row.items()} for k, row in paper.items()},
        "params": params, "notes": notes,
        "cue": {k: v for k, v in asdict(FeedbackConfig()).items() if k != "enabled"},
        "wall_seconds": round(wall_seconds, 1), "jobs": jobs, "machine": machine(),
        "trials_detail": results,
    }


def run_experiment(
    experiment: str, title: str, conditions: list[Condition], metrics: list[Metric],
    paper: dict[str, dict], comparisons: list[Comparison], *, trials: int, seed: int,
    robot: str, max_seconds: float, jobs: int = 1, stop_on_success: bool = True,
    params: dict | None = None, notes: str = "", flatten=None, pool=None,
) -> dict:
    """Run the design and summarise it; `flatten` maps a trial row to one with the metric
    fields, `pool` the results to condition-level figures (e.g. a pooled ratio)."""
    results, wall = run_conditions(conditions, trials, seed, robot, max_seconds,
                                   stop_on_success, jobs)
    if flatten is not None:
        results = {k: [flatten(r) for r in rows] for k, rows in results.items()}
    return summarise(experiment, title, robot, trials, seed, conditions, metrics, paper,
                     results, comparisons, {"max_seconds": max_seconds, **(params or {})},
                     wall, jobs, pool(results) if pool is not None else None, notes)


# --- text ------------------------------------------------------------------------------------


def fmt_interval(cell: dict, digits: int, rate: bool = False) -> str:
    """"est [low, high]" (rates in %); "—" without a value; bounds omitted when unknown."""
    if cell.get("estimate") is None:
        return "—"
    k = 100.0 if rate else 1.0
    text = f"{k * cell['estimate']:.{0 if rate else digits}f}"
    if cell.get("low") is not None and cell.get("high") is not None:
        d = 0 if rate else digits
        text += f" [{k * cell['low']:.{d}f}, {k * cell['high']:.{d}f}]"
    return text + (" %" if rate else "")


def paper_cell(value: list | tuple | None, rate: bool = False) -> str:
    """The paper's (mean, sd or None); rates are stored as fractions, printed in %."""
    if value is None:
        return "—"
    k = 100.0 if rate else 1.0
    mean, sd = k * value[0], value[1] if len(value) > 1 else None
    text = f"{mean:g}" if sd is None else f"{mean:g} ± {sd:g}"
    return text + (" %" if rate else "")


def markdown(result: dict) -> str:
    """The table beside the paper's figures, then every comparison with its verdict."""
    metrics = result["metrics"]
    lines = [
        f"{result['title']} on {result['robot']}: {result['trials']} paired trial(s) per "
        f"condition (seed {result['seed']}); ours: estimate [95 % interval] (means: bootstrap, "
        "rates: Wilson); the paper's figure in parentheses.",
        "",
        "| Condition | " + " | ".join(m["title"] for m in metrics.values()) + " |",
        "|---" * (len(metrics) + 1) + "|",
    ]
    for key, label in result["conditions"].items():
        cells = [f"{fmt_interval(result['table'][key][k], m['digits'], m['rate'])} "
                 f"({paper_cell(result['paper'].get(key, {}).get(k), m['rate'])})"
                 for k, m in metrics.items()]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    if result.get("pooled"):
        lines += ["", *[f"- {line}" for line in result["pooled"].get("lines", [])]]
    lines += ["", "| Metric | Comparison | Difference [95 % CI] (paired) | Paper | Verdict |",
              "|---|---|---|---|---|"]
    for c in result["comparisons"]:
        m = metrics[c["metric"]]
        paper = c["paper_difference"]
        k, digits = (100.0, 0) if m["rate"] else (1.0, m["digits"])
        paper_text = "—" if paper is None else f"{k * paper:+.{digits}f}"
        difference = fmt_interval(c["difference"], m["digits"], m["rate"])
        lines.append(f"| {m['title']} | {c['effect']} | {difference} | {paper_text} | "
                     f"{c['verdict'] or 'no paper figure'} |")
    lines += ["", f"Wall time {result['wall_seconds']:.0f} s with {result['jobs']} process(es) on "
              f"{result['machine']['cpus']} CPU(s) ({result['machine']['processor']}, load "
              f"{result['machine']['load_average'][0]}). Parameters: "
              + ", ".join(f"{k}={v}" for k, v in result["params"].items())
              + (f". {result['notes']}" if result["notes"] else "")]
    if "cue" in result:  # the cue's parameters change its conditions' results
        lines += ["", "The cue: " + ", ".join(f"{k}={v:g}" if isinstance(v, float)
                                               else f"{k}={v}" for k, v in result["cue"].items())]
    return "\n".join(lines)
