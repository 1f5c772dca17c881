"""The paper's imitation experiment (Table III): demonstrations collected with and without force
feedback, one ACT policy trained on each, both evaluated on the same held-out task seeds.

Where the demonstrations come from (`source`):
- "teleop" (default): Lift, Stack and Wipe are teleoperated by the simulated task operators of
  `acef.sim.builder` through the leader, N attempts per arm, the "force" strategy
  with feedback and the "vision" strategy without (`acef.learn.teleop`); the collection
  success rate and time are those attempts', and only the successful ones are trained on. An
  arm with no successful attempt is reported as "no successful demonstrations", untrained;
- "scripted": a task with a simulated-operator plan (`operator_plan`, see
  `acef.record.session`) is recorded by `record_sim`; otherwise Lift uses the scripted
  operator of `acef.learn.scripted` (its feedback model is stated there); other tasks are
  reported as not run, with the reason.

Every number in the returned table is computed here, except the `paper` columns, which are
Table III of the paper (Lift and Wipe on a Panda, Stack on an xArm7, 50 demonstrations each,
two camera views + qpos, full / partial policy success in %, collection time in s).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from acef.errors import InputError
from acef.learn import (
    EVAL_SEED,
    MAX_SECONDS,
    TASKS,
    ACTConfig,
    evaluate,
    make_config,
    scripted_lift_demos,
    teleop_demos,
    train,
)
from acef.record.hdf5 import DatasetReader
from acef.record.session import TASK_PLAN_ATTR, record_sim
from acef.sim.tasks import make_task

PAPER: dict[str, dict[str, dict[str, Any]]] = {
    "lift": {"ff": {"collect": 96.0, "time": (7.0, 0.7), "full": 95.0, "partial": None},
             "regular": {"collect": 96.0, "time": (8.9, 1.3), "full": 60.0, "partial": None}},
    "stack": {"ff": {"collect": 95.8, "time": (9.5, 1.0), "full": 52.6, "partial": 44.4},
              "regular": {"collect": 72.0, "time": (9.9, 1.5), "full": 30.0, "partial": 21.4}},
    "wipe": {"ff": {"collect": 100.0, "time": (6.9, 1.8), "full": 75.0, "partial": None},
             "regular": {"collect": 76.0, "time": (10.1, 3.1), "full": 65.0, "partial": None}},
}
PAPER_ROBOT = {"lift": "panda", "stack": "xarm7", "wipe": "panda"}


def demonstrator(task: str, source: str = "scripted") -> str | None:
    """"teleop", "record_sim", "scripted" or None: who demonstrates `task` for `source`."""
    if source not in ("teleop", "scripted"):
        raise InputError(f"unknown source '{source}'; valid: teleop, scripted")
    if source == "teleop":
        return "teleop" if task in TASKS else None
    if getattr(make_task(task), TASK_PLAN_ATTR, None) is not None:
        return "record_sim"
    return "scripted" if task == "lift" else None


def collect(task: str, n: int, out: Path, feedback: bool, seed: int, robot: str,
            image_size: tuple[int, int] | None, progress: bool, source: str = "scripted",
            max_seconds: float = MAX_SECONDS) -> dict[str, Any]:
    """N demonstrations of `task` into `out`; the collection success rate and demo durations.

    "teleop": N attempts, the successful ones written; the time is over the successful ones
    (over all attempts when none succeeded, `time_over` says which). The others: N successful
    demonstrations, the rate from the attempts they took.
    """
    who = demonstrator(task, source)
    if who == "teleop":
        info = teleop_demos(task, n, out, feedback, seed, robot, max_seconds=max_seconds,
                            image_size=image_size, progress=progress)
        seconds = info["demo_times_s"] or info["times_s"]
        return {"demonstrator": who, "collect_rate": info["success_rate"],
                "time_mean": float(np.mean(seconds)), "time_std": float(np.std(seconds)),
                "time_over": "successes" if info["demo_times_s"] else "attempts",
                "demos": info["demos"], "attempts": info["attempts"],
                "collect_seconds": info["wall_seconds"]}
    started = time.perf_counter()
    if who == "scripted":
        info = scripted_lift_demos(n, out, seed, image_size, feedback, robot, progress=progress)
        rate = info["success_rate"]
    elif who == "record_sim":
        info = record_sim(robot, task, n, out, feedback=feedback, seed=seed,
                          image_size=image_size or (128, 128), progress=progress)
        rate = info["successes"] / info["episodes"]
    else:
        raise InputError(f"no demonstrator for task '{task}'")
    with DatasetReader(out) as reader:
        rec_hz = float(reader.env_args["env_kwargs"]["record_hz"])
        seconds = [reader.episode_length(k) / rec_hz for k in reader
                   if reader.episode_attrs(k).get("success", True)]
    return {"demonstrator": who, "collect_rate": rate, "time_mean": float(np.mean(seconds)),
            "time_std": float(np.std(seconds)), "time_over": "successes", "demos": len(seconds),
            "attempts": info.get("attempts", info.get("episodes")),
            "collect_seconds": time.perf_counter() - started}


def _fit_config(config: ACTConfig, dataset: Path) -> ACTConfig:
    """The config restricted to the state keys the dataset has (record_sim has no object pose)."""
    with DatasetReader(dataset) as reader:
        features = reader.features or {}
    keys = tuple(k for k in config.state_keys if k in features)
    missing = [k for k in (*config.camera_keys, *config.action_keys) if k not in features]
    if missing or not keys:
        raise InputError(f"{dataset}: lacks {missing or list(config.state_keys)} for this config")
    return ACTConfig.from_dict({**config.to_dict(), "state_keys": keys})


def _pct(x: float | None) -> str:
    return "N/A" if x is None else f"{x:.1f}"


def format_table(rows: list[dict[str, Any]]) -> str:
    """Ours beside the paper's Table III, one line per task and feedback arm."""
    widths = (7, 9, 18, 24, 16, 16)

    def line(cells: list[str]) -> str:
        return "".join(c.ljust(w) if i < 2 else c.rjust(w)
                       for i, (c, w) in enumerate(zip(cells, widths, strict=True)))

    both = "ours / paper"
    lines = [line(["task", "arm", "collect %", "demo time s", "full %", "partial %"]),
             line(["", "", both, both, both, both])]
    for r in rows:
        p = r["paper"]
        if r.get("skipped"):
            if "collect_rate" not in r:
                lines.append(f"{r['task']:<7}{r['arm']:<9}not run: {r['skipped']}")
                continue
            lines.append(line([
                r["task"], r["arm"],
                f"{_pct(100 * r['collect_rate'])} / {_pct(p['collect'])}",
                f"{r['time_mean']:.1f}±{r['time_std']:.1f} / {p['time'][0]:.1f}±{p['time'][1]:.1f}",
                "", ""]) + f"  {r['skipped']}")
            continue
        partial = None if r["partial"] is None else 100 * r["partial"]
        lines.append(line([
            r["task"], r["arm"],
            f"{_pct(100 * r['collect_rate'])} / {_pct(p['collect'])}",
            f"{r['time_mean']:.1f}±{r['time_std']:.1f} / {p['time'][0]:.1f}±{p['time'][1]:.1f}",
            f"{_pct(100 * r['full'])} / {_pct(p['full'])}",
            f"{_pct(partial)} / {_pct(p['partial'])}",
        ]))
    return "\n".join(lines)


def compare(rows: list[dict[str, Any]]) -> list[str]:
    """Where our simulation agrees with the paper and where it does not, task by task."""
    notes = []
    by_task: dict[str, dict[str, dict[str, Any]]] = {}
    for r in rows:
        if r.get("demonstrator") == "teleop":
            gap = 100 * r["collect_rate"] - PAPER[r["task"]][r["arm"]]["collect"]
            notes.append(f"{r['task']} {r['arm']}: collection {100 * r['collect_rate']:.1f} % of "
                         f"{r['attempts']} attempts vs the paper's "
                         f"{PAPER[r['task']][r['arm']]['collect']:.1f} % ({gap:+.1f} points), "
                         f"{r['time_mean']:.1f} s vs {PAPER[r['task']][r['arm']]['time'][0]:.1f} s"
                         + ("" if r["time_over"] == "successes" else " (over failed attempts)"))
        if r.get("skipped"):
            if "collect_rate" in r:
                notes.append(f"{r['task']} {r['arm']}: {r['skipped']}, no policy trained; the "
                             f"paper's {PAPER[r['task']][r['arm']]['full']:.1f} % is unmatched")
            continue
        by_task.setdefault(r["task"], {})[r["arm"]] = r
    for task, arms in by_task.items():
        if set(arms) != {"ff", "regular"}:
            continue
        ours = 100 * (arms["ff"]["full"] - arms["regular"]["full"])
        paper = PAPER[task]["ff"]["full"] - PAPER[task]["regular"]["full"]
        verdict = ("the same direction" if np.sign(ours) == np.sign(paper) else
                   "no effect here" if ours == 0 else "the opposite direction")
        notes.append(f"{task}: feedback changes full success by {ours:+.1f} points here, "
                     f"{paper:+.1f} in the paper: {verdict}")
        for arm, r in arms.items():
            gap = 100 * r["full"] - PAPER[task][arm]["full"]
            if abs(gap) > 15:
                notes.append(f"{task} {arm}: full success {100 * r['full']:.1f} % vs the "
                             f"paper's {PAPER[task][arm]['full']:.1f} % ({gap:+.1f} points)")
        if arms["ff"]["demonstrator"] == "scripted":
            notes.append(f"{task}: demonstrations are scripted, not human: the no-feedback "
                         "operator differs only by its misjudged grasp depth and hesitation, "
                         "and only successful attempts are kept, so the collection rates and "
                         "times measure the script, not people")
        if arms["ff"]["demonstrator"] == "teleop":
            notes.append(f"{task}: demonstrations are by simulated operators through the leader "
                         "(force strategy with feedback, vision strategy without), not people; "
                         "policies are low-dimensional (qpos, gripper, object pose), not the "
                         "paper's two camera views")
    return notes


def run_imitation_experiment(
    n_demos: int = 50,
    steps: int = 2000,
    episodes: int = 20,
    seed: int = 0,
    out_dir: str | Path = "runs/imitation",
    tasks: tuple[str, ...] = ("lift", "stack", "wipe"),
    config: ACTConfig | str = "tiny",
    image_size: tuple[int, int] | None = None,
    robots: dict[str, str] | None = None,
    threads: int | None = 1,
    progress: bool = True,
    source: str = "teleop",
    max_seconds: float = MAX_SECONDS,
) -> dict[str, Any]:
    """Collect `n_demos` with and without feedback per task, train, evaluate `episodes` each.

    `source`: "teleop" (simulated operators through the leader, `n_demos` attempts per arm,
    each capped at `max_seconds` simulated) or "scripted" (see the module docstring).

    Both arms of a task are evaluated on the same seeds (EVAL_SEED + seed …), far from the
    demonstration seeds. Returns rows, the table as text and the notes on disagreements.
    """
    out = Path(out_dir)
    cfg = make_config(config) if isinstance(config, str) else config
    robots = {**PAPER_ROBOT, **(robots or {})}
    rows: list[dict[str, Any]] = []
    for task in tasks:
        for arm, feedback in (("ff", True), ("regular", False)):
            row: dict[str, Any] = {"task": task, "arm": arm, "paper": PAPER[task][arm],
                                   "robot": robots[task]}
            if demonstrator(task, source) is None:
                row["skipped"] = ("no demonstrator in simulation yet (give the task an "
                                  f"`{TASK_PLAN_ATTR}` for record_sim, or a scripted one)"
                                  if source == "scripted" else
                                  "no simulated-operator behaviour for this task")
                rows.append(row)
                continue
            data = out / task / arm / "data"
            row.update(collect(task, n_demos, data, feedback, seed, robots[task], image_size,
                               progress, source, max_seconds))
            if row["demos"] == 0:
                row["skipped"] = (f"no successful demonstrations (0 of {row['attempts']} "
                                  "attempts)")
                rows.append(row)
                continue
            ckpt = out / task / arm / "policy.pt"
            fit = train(data, _fit_config(cfg, data), steps, ckpt, threads=threads,
                        progress=progress)
            result = evaluate(ckpt, task, episodes, robots[task], EVAL_SEED + seed,
                              progress=progress)
            row.update({"ckpt": str(ckpt), "train_seconds": fit["wall_seconds"],
                        "final_loss": fit["final"].get("loss"), "full": result["success_rate"],
                        "partial": result.get("partial_rate"),
                        "eval_seconds": result["wall_seconds"]})
            rows.append(row)
    return {"rows": rows, "table": format_table(rows), "notes": compare(rows),
            "n_demos": n_demos, "steps": steps, "episodes": episodes, "seed": seed,
            "source": source, "config": cfg.to_dict()}
