"""The paper's imitation experiment (Table III): demonstrations collected with and without force
feedback, one ACT policy trained on each, both evaluated on the same held-out task seeds.

Per task and condition, `record_sim` collects N demonstrations through the leader, exactly
as `acef record` does: the same simulated operator senses in both conditions (`senses`,
touch and sight by default), only the feedback switched on or off, and the same task seeds in
the same order, so attempt k of both conditions meets the same instance and the same drawn
person. Attempts continue until N succeed (at most 3N); the collection rate is over the
attempts, the time over the successful ones. Each condition's successful demonstrations
train the paper-input ACT (two cameras + qpos; the force channels are left out in both, so
the conditions differ by their data only), evaluated on `episodes` rollouts of the same seeds.

Every number is computed here with its interval (`acef.metrics.intervals`), except the
`paper` columns: Table III of the paper (Lift and Wipe on a Panda, Stack on an xArm7, 50
demonstrations each, two camera views + qpos; success in %, collection time in s, partial
success over the failed rollouts, as its 44.4 % = 4/9 for Stack). The feedback effect on
policy success is the paired difference over the evaluation seeds, with a verdict against the
paper's direction ("inconclusive" when its interval spans zero).
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from acef.errors import InputError
from acef.experiments.imitation_results import (
    ARMS,
    PAPER,
    PAPER_DEMOS,
    PAPER_ROBOT,
    compare,
    format_table,
)
from acef.learn import EVAL_SEED, evaluate, train
from acef.learn.act import DEFAULT_CONFIG
from acef.metrics.intervals import mean_interval
from acef.operator.strategies import SENSES
from acef.record.session import MAX_SECONDS, record_sim


def collect(task: str, robot: str, n: int, out: Path, feedback: bool, senses: str, seed: int,
            max_seconds: float, progress: bool) -> dict[str, Any]:
    """Up to 3n attempts until n succeed; the collection rate, time and per-attempt outcomes."""
    info = record_sim(robot, task, 3 * n, out, feedback=feedback, seed=seed,
                      progress=progress, max_seconds=max_seconds, operator=senses,
                      successes=n)
    outcomes = info["outcomes"]
    times = [o["time_s"] for o in outcomes if o["success"]]
    return {"collect": info["success_rate"], "attempts": len(outcomes),
            "demos": info["successes"], "time": mean_interval(times, seed).to_dict(),
            "collect_failures": info["failures"],
            "outcomes": [float(o["success"]) for o in outcomes],
            "collect_seconds": info["wall_seconds"]}


def run_imitation_experiment(
    n_demos: int = 10,
    steps: int = 5000,
    episodes: int = 50,
    seed: int = 0,
    out_dir: str | Path = "runs/imitation",
    tasks: tuple[str, ...] = ("lift", "stack", "wipe"),
    config: str = DEFAULT_CONFIG,
    senses: str = "force",
    robots: dict[str, str] | None = None,
    threads: int | None = 1,
    progress: bool = True,
    max_seconds: float = MAX_SECONDS,
    paper: bool = False,
    horizon_s: float | None = None,
) -> dict[str, Any]:
    """Collect `n_demos` with and without feedback per task, train, evaluate `episodes` each.

    `paper`: the paper's preset, `PAPER_DEMOS` (50) demonstrations per condition. Both arms
    of a task are evaluated on the same seeds (EVAL_SEED + seed …), far from the
    demonstration seeds; a rollout lasts `horizon_s` (default: twice the longest
    demonstration). Returns rows, the table as text, the notes and the wall time.
    """
    if senses not in SENSES:
        raise InputError(f"unknown operator senses '{senses}'; valid: {', '.join(SENSES)}")
    unknown = [t for t in tasks if t not in PAPER]
    if unknown:
        raise InputError(f"no Table III task {unknown}; valid: {', '.join(PAPER)}")
    if paper:
        n_demos = PAPER_DEMOS
    started = time.perf_counter()
    out = Path(out_dir)
    robots = {**PAPER_ROBOT, **(robots or {})}
    rows: list[dict[str, Any]] = []
    for task in tasks:
        for arm, feedback in ARMS:
            row: dict[str, Any] = {"task": task, "arm": arm, "feedback": feedback,
                                   "paper": PAPER[task][arm], "robot": robots[task]}
            data = out / task / arm / "data"
            row.update(collect(task, robots[task], n_demos, data, feedback, senses, seed,
                               max_seconds, progress))
            if row["demos"] == 0:
                row["skipped"] = (f"no successful demonstrations (0 of {row['attempts']} "
                                  "attempts), no policy")
                rows.append(row)
                continue
            ckpt = out / task / arm / "policy.pt"
            fit = train(data, config, steps, ckpt, force=False, threads=threads,
                        progress=progress)
            result = evaluate(ckpt, episodes, seed=EVAL_SEED + seed, horizon_s=horizon_s,
                              progress=progress, threads=threads)
            row.update({"ckpt": str(ckpt), "train_seconds": fit["wall_seconds"],
                        "final_loss": fit["final"].get("loss"), "full": result["success"],
                        "partial": result["partial"], "failures": result["failures"],
                        "successes": [float(r["success"]) for r in result["per_episode"]],
                        "eval_seconds": result["wall_seconds"]})
            rows.append(row)
    wall = time.perf_counter() - started
    return {"rows": rows, "table": format_table(rows), "notes": compare(rows, seed),
            "n_demos": n_demos, "steps": steps, "episodes": episodes, "seed": seed,
            "senses": senses, "config": config, "wall_seconds": wall,
            "cpus": os.cpu_count(), "threads": threads}
