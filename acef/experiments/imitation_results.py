"""Table III's imitation rows: ours beside the paper's, the feedback's paired effects, and the
saved results (`RESULTS/imitation.json`, one run per task merged in) with their markdown, the
README's imitation section. Needs no torch, so `acef experiment report` rebuilds the section
anywhere.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from acef.errors import InputError
from acef.metrics.intervals import Interval, paired_difference, verdict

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
    """Ours (95 % intervals) beside the paper's Table III, one line per task and arm; columns
    as wide as their widest cell, two spaces apart, then what was not run or trained."""
    table = [["task", "robot", "arm", "collect %", "demo time s", "full %",
              "partial % (failed)"], ["", "", "", *["ours / paper"] * 4]]
    after = ["", ""]
    for r in rows:
        p = r["paper"]
        cells = [r["task"], r["robot"], r["arm"]]
        if "collect" not in r:
            table.append(cells + [""] * 4)
            after.append(f"not run: {r['skipped']}")
            continue
        cells += [f"{_pct(r['collect'])} / {_paper(p['collect'])}",
                  f"{_seconds(r['time'])} / {p['time'][0]:.1f}±{p['time'][1]:.1f}"]
        if r.get("skipped"):
            table.append(cells + ["", ""])
            after.append(r["skipped"])
            continue
        table.append(cells + [f"{_pct(r['full'])} / {_paper(p['full'])}",
                              f"{_pct(r['partial'])} / {_paper(p['partial'])}"])
        after.append("")
    widths = [max(len(line[i]) for line in table) for i in range(len(table[0]))]
    return "\n".join(
        "  ".join(c.ljust(w) if i < 3 else c.rjust(w)
                  for i, (c, w) in enumerate(zip(cells, widths, strict=True)))
        + (f"  {note}" if note else "") for cells, note in zip(table, after, strict=True))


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


RESULTS_FILE = "imitation"  # RESULTS/imitation.json and .md


def saved_rows(folder: str | Path) -> list[dict[str, Any]] | None:
    """The rows saved in `folder/imitation.json`; None where no task has been saved there."""
    path = Path(folder) / f"{RESULTS_FILE}.json"
    if not path.is_file():
        return None
    try:
        rows = json.loads(path.read_text("utf-8"))["rows"]
    except (ValueError, KeyError, TypeError) as error:
        raise InputError(f"{path} is not a saved imitation result ({type(error).__name__}: "
                         f"{error}); restore it (git checkout {path}) or delete it and run "
                         "the tasks again") from None
    if not isinstance(rows, list):
        raise InputError(f"{path} has no list of rows; restore it (git checkout {path}) or "
                         "delete it and run the tasks again")
    return rows


def save_results(result: dict[str, Any], folder: str | Path) -> list[Path]:
    """Merge this run's rows into `folder/imitation.json` and write `imitation.md` from all
    the saved rows. A paper-sized run takes hours per task, so tasks may be run one at a
    time: a task run again replaces its own rows. Each row keeps its run's settings."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    saved = saved_rows(out) or []
    run = {k: result[k] for k in ("n_demos", "steps", "episodes", "seed", "senses", "config",
                                  "cpus", "threads", "wall_seconds")}
    fresh = [{**row, "run": run} for row in result["rows"]]
    replaced = {r["task"] for r in fresh}
    rows = [r for r in saved if r["task"] not in replaced] + fresh
    rows.sort(key=lambda r: (list(PAPER).index(r["task"]), r["arm"] != "ff"))
    path = out / f"{RESULTS_FILE}.json"
    path.write_text(json.dumps({"experiment": RESULTS_FILE, "rows": rows}, indent=1) + "\n",
                    "utf-8")
    return [path, _write_markdown(out, rows)]


def write_markdown(folder: str | Path) -> Path | None:
    """`folder/imitation.md` from the rows saved in `folder/imitation.json` (also what
    `acef experiment report` does, so the README's section is rebuilt without a rerun); None
    where there are no saved rows."""
    rows = saved_rows(folder)
    return None if rows is None else _write_markdown(Path(folder), rows)


def _write_markdown(folder: Path, rows: list[dict[str, Any]]) -> Path:
    markdown = folder / f"{RESULTS_FILE}.md"
    markdown.write_text(format_markdown(rows, str(folder)) + "\n", "utf-8")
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

