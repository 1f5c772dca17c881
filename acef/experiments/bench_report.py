"""The benches' saved results, and the README's figure sections generated from them.

`save` writes what a bench measured as `DIR/NAME.json` (the raw figures and their
provenance: commit, packages, machine, date, command, parameters) and `DIR/NAME.md` (its
table as the README shows it). The README names the file each figure section comes from with
`<!-- bench-NAME:begin -->` … `<!-- bench-NAME:end -->` markers; `rebuild` regenerates every
such section (and its `.md`) from the JSON alone, through the same `markdown`, so no figure in
them is typed by hand, and a file without provenance is refused.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

from acef.errors import InputError
from acef.experiments.report import update_readme
from acef.metrics.provenance import provenance, require

MARKER = re.compile(r"<!-- bench-([A-Za-z0-9_.-]+):begin -->")


def save(bench: str, name: str, result: Any, parameters: dict[str, Any],
         folder: str | Path) -> list[Path]:
    """`DIR/NAME.json` (result + provenance) and `DIR/NAME.md` (its README table)."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    record = {"bench": bench, "provenance": provenance(parameters), "result": result}
    paths = [out / f"{name}.json", out / f"{name}.md"]
    paths[0].write_text(json.dumps(record, indent=1, default=str) + "\n", "utf-8")
    paths[1].write_text(markdown(record) + "\n", "utf-8")
    return paths


def load(path: str | Path) -> dict[str, Any]:
    """A saved bench result; refused in one line if it is not one or has no provenance."""
    try:
        record = json.loads(Path(path).read_text("utf-8"))
    except json.JSONDecodeError as exc:
        raise InputError(f"{path} is not JSON ({exc.msg}); rerun the bench with --save") from exc
    require(record, path)
    if record.get("bench") not in TABLES:
        raise InputError(f"{path} is no saved bench result (its 'bench' is "
                         f"{record.get('bench')!r}); valid: {', '.join(TABLES)}")
    return record


def markdown(record: dict[str, Any]) -> str:
    """The caption (what ran, where, when) and the table of one saved result."""
    return caption(record) + "\n\n" + TABLES[record["bench"]](record["result"])


def caption(record: dict[str, Any]) -> str:
    p = record["provenance"]
    m = p["machine"]
    commit = (p["commit"] or "unknown")[:9] + (" with local changes" if p["dirty"] else "")
    load = m.get("load_average_1_5_15")
    params = ", ".join(f"{k}={v}" for k, v in p["parameters"].items())
    return (f"`{' '.join(p['command'])}` ({params}); commit {commit}, {p['date'][:10]}, "
            f"{m['cpu_model']}, {m['usable_cpus']} of {m['cpus']} CPUs"
            + (f", load average {load[0]:.1f} at the start" if load else "")
            + f", Python {p['versions']['python']}, MuJoCo {p['versions'].get('mujoco', '?')}:")


def rebuild(folder: str | Path, readme: str | Path) -> list[str]:
    """Regenerate every README section marked `bench-NAME` from `folder/NAME.json` (and its
    `NAME.md`); the names of the sections rebuilt."""
    text = Path(readme).read_text("utf-8")
    names = MARKER.findall(text)
    if not names:
        raise InputError(f"{readme} has no <!-- bench-NAME:begin --> markers to fill")
    for name in names:
        source = Path(folder) / f"{name}.json"
        if not source.is_file():
            raise InputError(f"{readme} shows bench-{name}, but {source} does not exist; run "
                             f"the bench with --save {folder}")
        table = markdown(load(source))
        (Path(folder) / f"{name}.md").write_text(table + "\n", "utf-8")
        update_readme(readme, table, section=f"bench-{name}")
    return names


def _ms(value: float | None, digits: int = 0) -> str:
    return "n/a" if value is None else f"{value:.{digits}f} ms"


def _num(value: float | None, fmt: str = ".2f") -> str:
    return "n/a" if value is None else format(value, fmt)


def _rows(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows])


def floor_cells(f: dict[str, Any]) -> list[str]:
    low, high = f["floor_ci95"]
    return [f"{f['misses']} of {f['ticks']}",
            f"{f['floor']:.0f} (95 % {low:.0f}-{high:.0f}; {f['stalls_before']} + "
            f"{f['stalls_after']} stalls > {f['slack_ms']:.2f} ms in "
            f"{f['window_s'][0]:.0f} + {f['window_s'][1]:.0f} s)",
            "**beyond the floor**" if f["beyond_floor"] else "within the floor"]


def tick_table(r: dict[str, Any]) -> str:
    s = r["stages"]
    stages = _rows(["stage", "median", "p99"],
                   [[name, f"{v['median_us']:.0f} µs", f"{v['p99_us']:.0f} µs"]
                    for name, v in s.items()])
    loop = _rows(["robot", "hand", "ticks", "tick median / p99", "missed 1 ms deadlines",
                  "the machine's stall floor over the loop's duration", "target: no misses "
                  "beyond the floor"],
                 [[r["robot"], r["hand"], str(r["loop"]["ticks"]),
                   f"{s['tick']['median_us']:.0f} / {s['tick']['p99_us']:.0f} µs",
                   *floor_cells(r["floor"])]])
    return f"{loop}\n\n{stages}"


def stalls_table(r: dict[str, Any]) -> str:
    others = ", ".join(map(str, r["busy_helpers"])) or "idle"
    return _rows(["CPU", "other CPUs", "seconds", *[f"stalls > {t} ms" for t in r["stalls"]],
                  "worst", "steal time"],
                 [[str(r["cpu"]), others, f"{r['seconds']:.1f}",
                   *[str(n) for n in r["stalls"].values()], _ms(r["worst_ms"], 2),
                   _ms(r["steal_ms"])]])


def view_table(rows: list[dict[str, Any]]) -> str:
    conditions = list(dict.fromkeys(r["condition"] for r in rows))
    label = {"none": "no view", "web": "web view, no browser",
             "web+browser": "web view, Chromium drawing it"}
    out = []
    for i, r in enumerate(rows):
        publish = (f"{r['publish_us_median']:.0f} / {r['publish_us_p99']:.0f} µs "
                   f"({r['frames_published']})" if "publish_us_median" in r else "-")
        out.append([str(i // len(conditions) + 1), label.get(r["condition"], r["condition"]),
                    f"{r['deadline_misses']} of {r['ticks']}", str(r["late_wakeups"]),
                    _ms(r["worst_lateness_us"] / 1e3, 1),
                    f"{r['tick_us_median']:.0f} / {r['tick_us_p99']:.0f} µs", publish])
    return _rows(["round", "condition", "missed deadlines", "late wake-ups", "worst lateness",
                  "tick p50 / p99", "`publish` p50 / p99 (frames)"], out)


def link_table(r: dict[str, Any]) -> str:
    rtt, age, s, safe, o = (r[k] for k in ("rtt_ms", "state_age_ms", "sustained",
                                           "safe_state", "onset"))
    t = r["targets"]

    def spread(d: dict[str, Any]) -> str:
        if d["median_ms"] is None:
            return "n/a"
        around = (f" ({d['min_ms']:.0f}-{d['max_ms']:.0f})" if d["min_ms"] is not None
                  else "")
        return f"{d['median_ms']:.0f}{around} ms"

    return _rows(["figure", "measured", "target"], [
        ["round trip (command → state, the server's hold removed), median / p99",
         f"{rtt['median_ms']:.2f} / {rtt['p99_ms']:.2f} ms (n = {rtt['n']})",
         f"median ≤ {t['rtt_median_ms']:g} ms"],
        ["one-way age of the state each tick used, median / p99",
         f"{age['median_ms']:.2f} / {age['p99_ms']:.2f} ms", ""],
        ["sustained commands: sent / taken in by the server",
         f"{s['sent_hz']:.0f} / {s['server_received_hz']:.0f} per s ({s['dropped_at_send']} "
         "more dropped at send: the queue was full)", f"≥ {t['sustained_hz']:.0f} per s"],
        ["robot holds after the last command, worst", _ms(safe["robot_worst_hold_after_ms"], 1),
         f"≤ {safe['robot_budget_ms']:.0f} ms"],
        ["leader torque off after the last good state, worst",
         _ms(safe["leader_worst_let_go_after_ms"], 1), f"{safe['leader_budget_ms']:.0f} ms"],
        ["the leader side's link step, median",
         f"{r['paced']['step_us']['median']:.0f} µs", ""],
        [f"cue onset on the demo's press, median (min-max) of {o['trials']}",
         f"in-process {spread(o['in_process'])}, over the link {spread(o['link'])}",
         f"within {t['onset_difference_ms']:g} ms"],
    ])


def _ended(ended_by: str) -> str:
    """What ended a run, without the exception's class and the advice after it."""
    if ended_by == "plan":
        return "the plan's end"
    what = ended_by.split(": ", 1)[-1]
    return what.split(";")[0].split(" — ")[0].replace("|", "/")


def real_cue_table(rows: list[dict[str, Any]]) -> str:
    out = []
    for r in rows:
        timing, fid, free = r["timing"], r["fidelity"], r["free_motion"]
        onset = timing["onset"]["median_s"]
        felt = ("no contact event" if not timing["events"] else "never felt"
                if onset is None else f"{onset:.3f} s")
        out.append([r["robot"], r["source"], _ended(r["ended_by"]),
                    f"{r['seconds']:.1f} s", f"{r['peak_contact_n']:.1f} N",
                    f"{r['peak_rendered_n']:.2f} N",
                    felt,
                    _num(r["signed_correlation"]["r_pooled"], "+.2f"), _num(fid.get("r"), "+.2f"),
                    f"{_num(free.get('p95_N'))} N"])
    return _rows(["robot", "cue from", "run ended by", "length", "peak contact", "peak cue",
                  "onset", "pooled signed r", "in-contact r", "free-motion cue, p95"], out)


def feedback_table(r: dict[str, Any]) -> str:
    from acef.experiments.cue_study import compare_markdown

    return compare_markdown(r)


def glove_table(s: dict[str, Any]) -> str:
    last = s["seed"] + s["trials"] - 1
    head = _rows(["robot", "hand input", "seeds", "lifted 5 cm and held 2 s", "95 % Wilson"],
                 [[s["robot"], s["hand_input"], f"{s['seed']}-{last}",
                   f"{s['successes']} of {s['trials']}",
                   f"{100 * s['success_ci95'][0]:.0f}-{100 * s['success_ci95'][1]:.0f} %"]])
    trials = _rows(["seed", "outcome", "lift", "held", "glove samples", "stale ticks",
                    "missed deadlines"],
                   [[str(t["seed"]), "lifted" if t["success"] else "**failed**",
                     f"{100 * t['max_lift_m']:.1f} cm", f"{t['held_s']:.1f} s",
                     str(t["loop"].get("hand_samples", 0)),
                     str(t["loop"].get("hand_stale_ticks", 0)),
                     f"{t['loop']['deadline_misses']} of {t['loop']['ticks']}"]
                    for t in s["per_trial"]])
    return f"{head}\n\n{trials}"


def bus_text(r: dict[str, Any]) -> str:
    return (f"{r['motors']} emulated XM430s at {r['baud']} baud, latency timer "
            f"{r['latency_ms']:g} ms ({r['emulator']}): loop {r['loop_hz_median']:.0f} Hz "
            f"median, p99 {r['loop_us_p99']:.0f} µs; wire limit {r['wire_limit_hz']:.0f} Hz "
            f"({100 * r['fraction_of_wire_limit']:.0f} %); bytes alone "
            f"{r['byte_limit_hz']:.0f} Hz")


def learn_text(r: dict[str, Any]) -> str:
    lines = [f"ACT ({r['inputs']}) on {r['demos']} {r['task']} demonstrations: "
             f"{r['samples_per_s']:.0f} samples/s"]
    if r["reached_target"]:
        lines.append(f"{100 * r['target']:.0f} % success after {r['steps_to_target']} steps, "
                     f"{r['seconds_to_target']:.0f} s ({r['train_seconds_to_target']:.0f} s "
                     "training)")
    else:
        lines.append(f"target {100 * r['target']:.0f} % not reached")
    return "\n".join(lines)


def _ik_text(rows: list[dict[str, Any]]) -> str:
    from acef.ik.bench import format_table

    return format_table(rows)


def _fenced(text: Callable[[Any], str]) -> Callable[[Any], str]:
    return lambda result: "```\n" + text(result) + "\n```"


TABLES: dict[str, Callable[[Any], str]] = {
    "tick": tick_table, "stalls": stalls_table, "view": view_table, "link": link_table,
    "real-cue": real_cue_table, "feedback": feedback_table, "glove": glove_table,
    "ik": _fenced(_ik_text), "bus": _fenced(bus_text), "learn": _fenced(learn_text),
}
