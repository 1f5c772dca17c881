"""The glove profile end to end: seeded can-lift trials with a dexterous hand.

Position from the leader, orientation from the IMU, fingers from the glove (over loopback UDP),
the force cue on the wrist position: a simulated person (`CanLift.operator_plan`, its hand
closure scripted) grasps a slim can and holds it up. `acef demo --hand glove` runs this.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from acef.assembly.builder import ScriptedPlan, build_sim_teleop
from acef.assembly.trial import run_trial
from acef.feedback.spring import FeedbackConfig
from acef.metrics.intervals import wilson
from acef.robots.registry import get_spec
from acef.sim.tasks.can_lift import CanLift

TASK = "can_lift"


def can_lift_trial(robot: str, seed: int, feedback: FeedbackConfig | None = None,
                   hand_input: str = "glove") -> dict[str, Any]:
    """One seeded trial: the task's draw, the person (fingers, aim) and the IMU noise."""
    task = CanLift()
    rng = np.random.default_rng(seed)
    plan = ScriptedPlan(lambda home, table: task.operator_plan(home, table, rng))
    with build_sim_teleop(get_spec(robot), plan, task, feedback=feedback, seed=seed,
                          hand_input=hand_input) as system:
        started = time.perf_counter()
        result = run_trial(system, system.duration + 1.0)
        result["wall_s"] = time.perf_counter() - started
        result["seed"] = seed
        result["stages"] = system.loop.times.summary()
    return result


def run_can_lift(robot: str = "panda-inspire", trials: int = 1, seed: int = 0,
                 feedback: FeedbackConfig | None = None, hand_input: str = "glove"
                 ) -> dict[str, Any]:
    """`trials` seeded trials (seeds `seed`, `seed + 1`, …): success rate with its 95 %
    Wilson interval, each trial's outcome, and the tick of the last one."""
    results = [can_lift_trial(robot, seed + k, feedback, hand_input) for k in range(trials)]
    successes = sum(bool(r["success"]) for r in results)
    interval = wilson(successes, trials)
    return {
        "robot": robot, "task": TASK, "hand_input": hand_input, "trials": trials,
        "seed": seed, "successes": successes, "success_rate": successes / trials,
        "success_ci95": [interval.low, interval.high],
        "per_trial": [{k: r[k] for k in ("seed", "success", "max_lift_m", "held_s", "time_s",
                                           "wall_s")} | {"loop": r["loop"]} for r in results],
        "stages": results[-1]["stages"],
    }


def format_can_lift(summary: dict[str, Any]) -> str:
    lines = [f"{summary['robot']} {summary['task']} with the {summary['hand_input']}: "
             f"{summary['successes']}/{summary['trials']} lifted 5 cm and held 2 s "
             f"(95 % CI {100 * summary['success_ci95'][0]:.0f}-"
             f"{100 * summary['success_ci95'][1]:.0f} %), seeds {summary['seed']}-"
             f"{summary['seed'] + summary['trials'] - 1}"]
    for trial in summary["per_trial"]:
        loop = trial["loop"]
        lines.append(f"  seed {trial['seed']}: {'ok  ' if trial['success'] else 'FAIL'} "
                     f"lift {trial['max_lift_m'] * 100:.1f} cm, held {trial['held_s']:.1f} s; "
                     f"glove samples {loop.get('hand_samples', 0)}, stale ticks "
                     f"{loop.get('hand_stale_ticks', 0)}")
    tick = summary["stages"]["tick"]
    lines.append(f"  tick (last trial) median {tick['median_us']:.0f} µs, p99 "
                 f"{tick['p99_us']:.0f} µs; retarget stage median "
                 f"{summary['stages']['retarget']['median_us']:.0f} µs")
    return "\n".join(lines)
