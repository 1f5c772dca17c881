"""The paper's Virtual Stacking Task (Table II): time, scale uses, success and blunders, on the
device × feedback design, with one simulated operator policy on box_stacking.

The policy sorts the blocks by insertion and settles each comparison by what it knows (with
touch: the weights it felt, when they differ clearly) or else by a weighing on the balance;
the task counts a scale use per weighing (a pair on the pans). Nothing fixes how often either
operator weighs: it follows from the drawn masses, the felt noise and the blocks' order.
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

MAX_SECONDS = 300.0  # simulated seconds per trial before it counts as a failure
TITLE = "Virtual Stacking Task (Table II)"
CONDITIONS = design("box_stacking")
METRICS = [
    Metric("time_s", "Time (s)", "min"),
    Metric("scale_uses", "Scale uses", "min"),
    Metric("success", "Success", "max", rate=True),
    Metric("topples", "Blunders (topples)", "min", digits=2),
]
# Table II, Virtual Stacking Task: (mean, sd), sd None for a rate (as a fraction). The paper's
# rows are ACE-F (with its cue) and GELLO; it gives no blunder counts.
PAPER = {
    "acef_on": {"time_s": (102.1, 27.2), "scale_uses": (0.7, 0.5), "success": (0.90, None)},
    "joint_copy_off": {"time_s": (187.0, 121.2), "scale_uses": (2.3, 0.7),
                       "success": (0.70, None)},
}


def run_stacking(trials: int = DEFAULT_TRIALS, seed: int = 0, robot: str = "panda",
                 max_seconds: float = MAX_SECONDS, jobs: int = 1) -> dict:
    """Seeded, paired trials of every condition; `max_seconds` caps each (simulated s)."""
    return run_experiment(
        "stacking", TITLE, CONDITIONS, METRICS, PAPER, standard_comparisons(),
        trials=trials, seed=seed, robot=robot, max_seconds=max_seconds, jobs=jobs,
        params={"task": "box_stacking (4 blocks, 0.1-0.6 kg)"},
        notes="A scale use is one weighing (a pair resting on the pans); a blunder a block "
              "knocked off the tower; time runs to the end of the trial, failed ones included.",
    )


def format_markdown(result: dict) -> str:
    return markdown(result)
