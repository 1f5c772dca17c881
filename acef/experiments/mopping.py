"""The paper's Virtual Mopping Task (Table II): normal force, max/avg force ratio and speed on
both line layouts, on the device × feedback design, with one simulated operator policy.

The policy presses along the line edge to edge and back; where it feels the cue it keeps the
felt pressure steady, else it holds a depth chosen by sight. Forces are the table's true
normal force (10 ms windows, in contact). The paper gives one max/avg ratio per condition,
so ours is pooled the same way (the largest force of all its trials over their mean force),
with and without the touchdown (a landing's overshoot sets most maxima); the verdicts use the
per-trial ratios, which pair. A lower mean force is no merit by itself (pressing is the task),
and speed is reported because the paper grades it, though it prints no figure.
"""

from __future__ import annotations

from acef.experiments.task_tables import (
    DEFAULT_TRIALS,
    Metric,
    design,
    markdown,
    run_experiment,
    standard_comparisons,
)

MAX_SECONDS = 30.0
TITLE = "Virtual Mopping Task (Table II)"
DIRECTIONS = {d: (d.replace("_", "-"), {"direction": d})
              for d in ("left_right", "forward_backward")}
CONDITIONS = design("table_mopping", DIRECTIONS)
METRICS = [
    Metric("normal_force_N", "Normal force (N)", None),
    Metric("max_over_mean", "Max/avg force ratio", "min", 2),
    Metric("max_over_mean_after_touchdown", "Max/avg, after touchdown", "min", 2),
    Metric("speed_mean_m_s", "Speed (m/s)", None, 3),
    Metric("success", "Coverage >= 95 %", "max", rate=True),
]
PAPER = {  # Table II, Virtual Mopping Task: normal force mean ± sd, the max/avg ratio
    f"{who}_{d}": {"normal_force_N": force, "max_over_mean": (ratio, None),
                   "max_over_mean_after_touchdown": (ratio, None)}
    for d, rows in {
        "left_right": {"acef_on": ((196.8, 55.9), 4.59), "joint_copy_off": ((231.9, 69.6), 7.19)},
        "forward_backward": {"acef_on": ((229.0, 146.8), 7.19),
                             "joint_copy_off": ((251.7, 183.1), 9.73)},
    }.items()
    for who, (force, ratio) in rows.items()
}


def _flatten(row: dict) -> dict:
    force, after = row.get("force", {}), row.get("force_after_touchdown", {})
    return {**row, "normal_force_N": force.get("mean_N"),
            "max_over_mean": force.get("max_over_mean"),
            "max_over_mean_after_touchdown": after.get("max_over_mean")}


def _pooled_ratio(rows: list[dict], key: str) -> float | None:
    forces = [r[key] for r in rows if r.get(key)]
    total = sum(f["n"] for f in forces)
    if not total:
        return None
    return max(f["max_N"] for f in forces) / (sum(f["mean_N"] * f["n"] for f in forces) / total)


def pool(results: dict[str, list[dict]]) -> dict:
    """Per condition, the max/avg ratio over all its trials' samples, as the paper's one figure."""
    values = {k: {"max_over_mean": _pooled_ratio(rows, "force"),
                  "max_over_mean_after_touchdown": _pooled_ratio(rows, "force_after_touchdown")}
              for k, rows in results.items()}
    lines = [f"Pooled max/avg ratio, {k}: {v['max_over_mean']:.2f} with the touchdown, "
             f"{v['max_over_mean_after_touchdown']:.2f} without"
             for k, v in values.items() if None not in v.values()]
    return {"values": values, "lines": lines}


def run_mopping(trials: int = DEFAULT_TRIALS, seed: int = 0, robot: str = "panda",
                max_seconds: float = MAX_SECONDS, jobs: int = 1) -> dict:
    """Seeded, paired trials of every condition; `max_seconds` caps each (simulated s)."""
    return run_experiment(
        "mopping", TITLE, CONDITIONS, METRICS, PAPER,
        [c for d, (label, _) in DIRECTIONS.items() for c in standard_comparisons(d, what=label)],
        trials=trials, seed=seed, robot=robot, max_seconds=max_seconds, jobs=jobs,
        stop_on_success=False, flatten=_flatten, pool=pool,
        params={"task": "table_mopping (one stroke each way)", "touchdown_s": 0.5},
        notes="The paper's units and scale of force differ from this simulation's: compare "
              "directions, not values.",
    )


def format_markdown(result: dict) -> str:
    return markdown(result)
