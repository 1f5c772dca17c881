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

import json
import os
import time
from pathlib import Path
from typing import Any

from acef.errors import InputError
from acef.learn import EVAL_SEED, evaluate, train
from acef.learn.act import DEFAULT_CONFIG
from acef.metrics.intervals import Interval, mean_interval, paired_difference, verdict
from acef.operator.strategies import SENSES
from acef.record.session import MAX_SECONDS, record_sim

PAPER: dict[str, dict[str, dict[str, Any]]] = {
    "lift": {"ff": {"collect": 96.0, "time": (7.0, 0.7), "full": 95.0, "partial": None},
             "regular": {"collect": 96.0, "time": (8.9, 1.3), "full": 60.0, "partial": None}},
    "stack": {"ff": {"collect": 95.8, "time": (9.5, 1.0), "full": 52.6, "partial": 44.4},
              "regular": {"collect": 72.0, "time": (9.9, 1.5), "full": 30.0, "partial": 21.4}},
    "wipe": {"ff": {"collect": 100.0, "time": (6.9, 1.8), "full": 75.0, "partial": None},
             "regular": {"collect": 76.0, "time": (10.1, 3.1), "full": 65.0, "partial": None}},
}
PAPER_ROBOT = {"lift": "panda", "stack": "xarm7", "wipe": "panda"}
PAPER_DEMOS = 50
ARMS = (("ff", True), ("regular", False))


def _pct(interval: dict[str, Any] | None) -> str:
    """"52.6 [33.1, 71.4]" (%), or "N/A"."""
    if not interval or interval.get("estimate") is None:
        return "N/A"
    est, lo, hi = (None if v is None else 100 * v
                   for v in (interval["estimate"], interval["low"], interval["high"]))
    return f"{est:.1f}" + (f" [{lo:.0f}, {hi:.0f}]" if lo is not None and hi is not None
                           else "")


def _paper(value: float | None) -> str:
    return "N/A" if value is None else f"{value:.1f}"


def _seconds(interval: dict[str, Any] | None) -> str:
    if not interval or interval.get("estimate") is None:
        return "N/A"
    bounds = (f" [{interval['low']:.1f}, {interval['high']:.1f}]"
              if interval["low"] is not None else "")
    return f"{interval['estimate']:.1f}{bounds}"


def format_table(rows: list[dict[str, Any]]) -> str:
    """Ours (95 % intervals) beside the paper's Table III, one line per task and arm."""
    widths = (7, 7, 9, 26, 26, 26, 26)
    head = ["task", "robot", "arm", "collect %", "demo time s", "full %", "partial % (failed)"]

    def line(cells: list[str]) -> str:
        return "".join(c.ljust(w) if i < 3 else c.rjust(w)
                       for i, (c, w) in enumerate(zip(cells, widths, strict=True)))

    lines = [line(head), line(["", "", "", *["ours / paper"] * 4])]
    for r in rows:
        p = r["paper"]
        cells = [r["task"], r["robot"], r["arm"]]
        if "collect" not in r:
            lines.append(line(cells + [""] * 4) + f"  not run: {r['skipped']}")
            continue
        cells += [f"{_pct(r['collect'])} / {_paper(p['collect'])}",
                  f"{_seconds(r['time'])} / {p['time'][0]:.1f}±{p['time'][1]:.1f}"]
        if r.get("skipped"):
            lines.append(line(cells + ["", ""]) + f"  {r['skipped']}")
            continue
        cells += [f"{_pct(r['full'])} / {_paper(p['full'])}",
                  f"{_pct(r['partial'])} / {_paper(p['partial'])}"]
        lines.append(line(cells))
    return "\n".join(lines)


def compare(rows: list[dict[str, Any]], seed: int = 0) -> list[str]:
    """Per task: the feedback effect on policy success (paired over the evaluation seeds) and
    on collection, each with its interval and a verdict against the paper's direction."""
    notes = []
    by_task: dict[str, dict[str, dict[str, Any]]] = {}
    for r in rows:
        by_task.setdefault(r["task"], {})[r["arm"]] = r
    for task, arms in by_task.items():
        ff, reg = arms.get("ff", {}), arms.get("regular", {})
        paper = PAPER[task]
        if "outcomes" in ff and "outcomes" in reg:
            n = min(len(ff["outcomes"]), len(reg["outcomes"]))
            diff = paired_difference(ff["outcomes"][:n], reg["outcomes"][:n], seed)
            notes.append(_effect(f"{task}: feedback changes collection success",
                                 diff, paper["ff"]["collect"] - paper["regular"]["collect"],
                                 f"{n} paired attempts"))
        if "successes" in ff and "successes" in reg:
            diff = paired_difference(ff["successes"], reg["successes"], seed)
            notes.append(_effect(f"{task}: feedback changes policy success", diff,
                                 paper["ff"]["full"] - paper["regular"]["full"],
                                 f"{len(ff['successes'])} paired rollouts"))
        for arm, r in arms.items():
            if r.get("skipped"):
                notes.append(f"{task} {arm}: {r['skipped']}; the paper's "
                             f"{paper[arm]['full']:.1f} % is unmatched")
    return notes


def _effect(title: str, diff: Interval, paper_points: float, over: str) -> str:
    if diff.estimate is None:
        return f"{title}: no pairs to compare"
    bounds = ("" if diff.low is None or diff.high is None else
              f" [{100 * diff.low:+.1f}, {100 * diff.high:+.1f}]")
    outside = (diff.low is not None and diff.high is not None
               and not diff.low <= paper_points / 100 <= diff.high)
    return (f"{title} by {100 * diff.estimate:+.1f} points{bounds} ({over}), "
            f"{paper_points:+.1f} in the paper: {verdict(diff, paper_points)}"
            + ("; the paper's difference is outside the interval" if outside else ""))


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


RESULTS_FILE = "imitation"  # RESULTS/imitation.json and .md


def save_results(result: dict[str, Any], folder: str | Path) -> list[Path]:
    """Merge this run's rows into `folder/imitation.json` and write `imitation.md` from all
    the saved rows. A paper-sized run takes hours per task, so tasks may be run one at a
    time: a task run again replaces its own rows. Each row keeps its run's settings."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{RESULTS_FILE}.json"
    saved = json.loads(path.read_text("utf-8"))["rows"] if path.is_file() else []
    run = {k: result[k] for k in ("n_demos", "steps", "episodes", "seed", "senses", "config",
                                  "cpus", "threads", "wall_seconds")}
    fresh = [{**row, "run": run} for row in result["rows"]]
    replaced = {r["task"] for r in fresh}
    rows = [r for r in saved if r["task"] not in replaced] + fresh
    rows.sort(key=lambda r: (list(PAPER).index(r["task"]), r["arm"] != "ff"))
    path.write_text(json.dumps({"experiment": RESULTS_FILE, "rows": rows}, indent=1) + "\n",
                    "utf-8")
    return [path, write_markdown(out)]


def write_markdown(folder: str | Path) -> Path:
    """`folder/imitation.md` from the rows saved in `folder/imitation.json` (also what
    `acef experiment report` does, so the README's section is rebuilt without a rerun)."""
    out = Path(folder)
    rows = json.loads((out / f"{RESULTS_FILE}.json").read_text("utf-8"))["rows"]
    markdown = out / f"{RESULTS_FILE}.md"
    markdown.write_text(format_markdown(rows, str(out)) + "\n", "utf-8")
    return markdown


def format_markdown(rows: list[dict[str, Any]], folder: str) -> str:
    """The saved rows as a markdown table beside the paper's, the per-task comparisons, and
    how each task was run (the README's imitation section)."""
    lines = ["| task, robot | feedback | collection (ours / paper) | demo time s | "
             "policy success | partial (of failed) |", "|---|---|---|---|---|---|"]
    for r in rows:
        p = r["paper"]
        head = f"| {r['task']}, {r['robot']} | {'on' if r['feedback'] else 'off'} |"
        if "collect" not in r:
            lines.append(f"{head} not run: {r['skipped']} | | | |")
            continue
        policy = (f"{r['skipped']} / {_paper(p['full'])}" if r.get("skipped")
                  else f"{_pct(r['full'])} / {_paper(p['full'])}")
        partial = "" if r.get("skipped") else f"{_pct(r['partial'])} / {_paper(p['partial'])}"
        lines.append(f"{head} {_pct(r['collect'])} / {_paper(p['collect'])} | "
                     f"{_seconds(r['time'])} / {p['time'][0]:.1f} | {policy} | {partial} |")
    lines.append("")
    lines += [f"- {note}" for note in compare(rows)]
    runs: dict[str, dict[str, Any]] = {}
    for r in rows:
        runs.setdefault(r["task"], r["run"])
    lines.append("")
    lines += [f"- {task}: {wall_line(run)}" for task, run in runs.items()]
    lines += ["", f"Generated by `acef experiment imitation --results {folder} --readme "
              "README.md` (one run per task, with the settings above) from the saved rows "
              "(`imitation.json`: every attempt and rollout); `acef experiment report "
              f"--results {folder} --readme README.md` rebuilds it from them."]
    return "\n".join(lines)


def wall_line(result: dict[str, Any]) -> str:
    """How long the run took, and on what."""
    return (f"wall time {result['wall_seconds'] / 60:.1f} min on {result['cpus']} CPU cores "
            f"(torch threads {result['threads']}); N = {result['n_demos']} demonstrations "
            f"per condition, {result['steps']} training steps, {result['episodes']} rollouts "
            f"per policy, operator senses '{result['senses']}' in both conditions, "
            f"seed {result['seed']}")

