"""The data-collection half of the paper's Table III: success rate and time of demonstrations
on robosuite's Lift and Wipe (Panda) and Stack (xArm7, as in the paper), with the force cue
and without, by one simulated operator policy on ACE-F's leader.

The paper collected these with ACE-F only (no GELLO), so the design is feedback on vs off on
one device. A demonstration ends at the task's success, at a robosuite termination (Wipe: an
arm link on the table, a joint within 0.1 rad of its limit), or when the operator stops; each
failed one says why.
"""

from __future__ import annotations

from dataclasses import replace

from acef.experiments.task_tables import (
    DEFAULT_TRIALS,
    Comparison,
    Metric,
    design,
    markdown,
    run_experiment,
)

MAX_SECONDS = 40.0
TITLE = "Data collection (Table III)"
ROBOTS = {"lift": "panda", "stack": "xarm7", "wipe": "panda"}  # the paper's robot per task
CONDITIONS = [replace(c, label=f"{task.capitalize()} ({robot}), {c.label}")
              for task, robot in ROBOTS.items()
              for c in design(task, devices=("acef",), robot=robot, key_prefix=f"{task}_")]
METRICS = [
    Metric("success", "Success", "max", rate=True),
    Metric("time_s", "Time (s)", "min"),
]
PAPER = {  # Table III, Data Collection (simulation): FF = feedback on, Regular = off
    f"{task}_acef_{cue}": {"success": (rate, None), "time_s": time}
    for task, rows in {
        "lift": {"on": (0.96, (7.0, 0.7)), "off": (0.96, (8.9, 1.3))},
        "stack": {"on": (0.958, (9.5, 1.0)), "off": (0.72, (9.9, 1.5))},
        "wipe": {"on": (1.00, (6.9, 1.8)), "off": (0.76, (10.1, 3.1))},
    }.items()
    for cue, (rate, time) in rows.items()
}
COMPARISONS = [Comparison(f"{t}_acef_on", f"{t}_acef_off", f"feedback: {t}, on vs off",
                          (f"{t}_acef_on", f"{t}_acef_off")) for t in ROBOTS]


def run_collection(trials: int = DEFAULT_TRIALS, seed: int = 0, robot: str | None = None,
                   max_seconds: float = MAX_SECONDS, jobs: int = 1) -> dict:
    """Seeded, paired trials of every condition; `robot` runs every task on that robot
    instead of the paper's (None); `max_seconds` caps each (simulated s)."""
    conditions = CONDITIONS if robot is None else [replace(c, robot=robot) for c in CONDITIONS]
    return run_experiment(
        "collection", TITLE, conditions, METRICS, PAPER, COMPARISONS,
        trials=trials, seed=seed, robot=robot or "per task", max_seconds=max_seconds,
        jobs=jobs, params={"tasks": ", ".join(f"{t} on {r}" for t, r in ROBOTS.items())
                           if robot is None else f"lift, stack, wipe on {robot}"},
        notes="Time is over all demonstrations, failed ones included (capped); robosuite's "
              "contact settings (elliptic cones, impratio 20).",
    )


def format_markdown(result: dict) -> str:
    return markdown(result)
