"""The paper's Virtual Box Dragging Task (Table II): time, success and stop distance, on the
device × feedback × lights design, with one simulated operator policy on box_dragging.

The policy drags until a sense says the block is stuck: the felt pull rising (touch, where the
device renders the cue) or the block seen to stall (sight, while the lights are on); with no
sense left that could tell, it stops at a guess. In the blind condition the lights go off for
the latter half of the drag, as in the paper.
"""

from __future__ import annotations

from acef.experiments.task_tables import (
    DEFAULT_TRIALS,
    Comparison,
    Metric,
    design,
    markdown,
    run_experiment,
    standard_comparisons,
)

MAX_SECONDS = 40.0
TITLE = "Virtual Box Dragging Task (Table II)"
LIGHTS = {"lit": ("lights on", {"lights_on": True}),
          "dark": ("lights off for the latter half", {"lights_on": False})}
CONDITIONS = design("box_dragging", LIGHTS)
METRICS = [
    Metric("time_s", "Time (s)", "min"),
    Metric("success", "Success", "max", rate=True),
    Metric("stop_distance_m", "Stop distance (m, < 0 short of the line)", None, digits=4),
]
# The paper compares ACE-F lit and ACE-F in the dark with GELLO lit ("even without vision for
# the latter half"); in the dark its claim is that touch makes up for sight.
COMPARISONS = [
    *standard_comparisons("lit", what="lights on"),
    Comparison("acef_on_dark", "joint_copy_off_lit", "paper's comparison: ACE-F in the dark vs "
               "joint-copy with the lights on", ("acef_on_dark", "joint_copy_off_lit")),
    *standard_comparisons("dark", ("acef_on_dark", "joint_copy_off_lit"), "lights off")[1:],
]
PAPER = {  # Table II, Virtual Box Dragging Task; the paper gives no stop distances
    "acef_on_lit": {"time_s": (16.7, 2.5), "success": (1.00, None)},
    "acef_on_dark": {"time_s": (16.4, 2.5), "success": (0.944, None)},
    "joint_copy_off_lit": {"time_s": (21.9, 4.8), "success": (0.75, None)},
}


def run_dragging(trials: int = DEFAULT_TRIALS, seed: int = 0, robot: str = "panda",
                 max_seconds: float = MAX_SECONDS, jobs: int = 1) -> dict:
    """Seeded, paired trials of every condition; `max_seconds` caps each (simulated s)."""
    return run_experiment(
        "dragging", TITLE, CONDITIONS, METRICS, PAPER, COMPARISONS,
        trials=trials, seed=seed, robot=robot, max_seconds=max_seconds, jobs=jobs,
        params={"task": "box_dragging (1.5 kg block, 1.2 cm hidden ridge)"},
        notes="Success: released, never past the line by more than 2 mm, and within 5 cm of "
              "it. Stop distance has no better direction by itself (short is safe but fails).",
    )


def format_markdown(result: dict) -> str:
    return markdown(result)
