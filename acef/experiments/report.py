"""An experiment's outputs, and the README's experiment table generated from them.

`save` writes `NAME.json` (every trial, the intervals, the verdicts), `NAME.md` (the table
beside the paper's figures) and `NAME.png` (one panel per metric: a bar per condition with
its 95 % interval, the paper's figure as a marker). `readme_table` reads those JSON files
back and writes the README's summary table, so no figure in the README is ever typed;
`update_readme` puts it between the README's `<!-- experiments:begin -->` and
`<!-- experiments:end -->` markers (the imitation experiment, which trains policies, has a
section of its own: `acef.experiments.imitation_results.save_results`). The benches' figure
sections are filled the same way, through `update_readme`, from their saved results
(`acef.experiments.bench_report`, `acef bench report`).
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

from acef.errors import InputError

ORDER = ("ablation", "stacking", "dragging", "mopping", "collection")
OWN_SECTION = ("imitation",)  # trains policies: its table is a README section of its own


def save(result: dict, markdown: str, folder: str | Path) -> list[Path]:
    """Write the JSON, the markdown and the figure of one experiment into `folder`."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    name = result["experiment"]
    paths = [out / f"{name}.json", out / f"{name}.md", out / f"{name}.png"]
    paths[0].write_text(json.dumps(result, indent=1) + "\n", "utf-8")
    paths[1].write_text(markdown + "\n", "utf-8")
    plot(result, paths[2])
    return paths


def plot(result: dict, path: Path) -> None:
    """Bars with 95 % intervals, one panel per metric; the paper's figure as a black dot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = result["metrics"]
    keys = list(result["conditions"])
    fig, axes = plt.subplots(1, len(metrics), figsize=(3.6 * len(metrics), 3.8), squeeze=False)
    for ax, (metric, info) in zip(axes[0], metrics.items(), strict=True):
        k = 100.0 if info.get("rate") else 1.0
        cells = [result["table"][c][metric] for c in keys]
        heights = [k * (c["estimate"] or 0.0) for c in cells]
        errors = [[k * (c["estimate"] - c["low"]) if c["low"] is not None else 0.0
                   for c in cells],
                  [k * (c["high"] - c["estimate"]) if c["high"] is not None else 0.0
                   for c in cells]]
        x = range(len(keys))
        ax.bar(x, heights, yerr=errors, capsize=3, color=[_colour(result, c) for c in keys])
        for i, c in enumerate(keys):
            figure = result["paper"].get(c, {}).get(metric)
            if figure is not None:
                ax.plot(i, k * figure[0], "ko", markersize=5)
        ax.set_title(info["title"] + (" (%)" if info.get("rate") else ""), fontsize=9)
        ax.set_xticks(list(x), [result["conditions"][c] for c in keys], rotation=60,
                      ha="right", fontsize=6)
        ax.axhline(0.0, color="0.5", linewidth=0.5)
    fig.suptitle(f"{result['title']}: N = {result['trials']} per condition, 95 % intervals; "
                 "black dots: the paper", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _colour(result: dict, key: str) -> str:
    cell = result.get("design", {}).get(key, {})
    if cell.get("device") == "joint_copy":
        return "#c9733a"
    return "#2f6db5" if cell.get("feedback", True) else "#8fb3de"


def load(folder: str | Path) -> list[dict]:
    """The experiment results saved in `folder`, in the paper's order."""
    found = {p.stem: p for p in Path(folder).glob("*.json") if p.stem not in OWN_SECTION}
    names = [n for n in ORDER if n in found] + sorted(set(found) - set(ORDER))
    if not names:
        raise InputError(f"no experiment results (NAME.json) in {folder}; run "
                         f"e.g. `acef experiment stacking --results {folder}` first")
    return [json.loads(found[n].read_text("utf-8")) for n in names]


def _verdicts(result: dict, headline: bool) -> str:
    """The paper's own comparisons (headline), each as 'treatment vs baseline: metric verdict,
    …'; or a count of the verdicts of every other one (its parts: the cue, the device)."""
    rows = [c for c in result["comparisons"] if c["verdict"] is not None
            and c["effect"].startswith("paper's") == headline]
    if not rows:
        return "—"
    if not headline:
        counts = Counter(c["verdict"] for c in rows)
        return ", ".join(f"{counts[v]} {v}" for v in ("agrees", "disagrees", "inconclusive")
                         if counts[v])
    label = {k: v.replace("|", "\\|") for k, v in result["conditions"].items()}  # in a cell
    pairs: dict[str, list[str]] = {}
    for c in rows:
        pair = f"{label[c['treatment']]} vs {label[c['baseline']]}"
        pairs.setdefault(pair, []).append(f"{c['title']} *{c['verdict']}*")
    return "; ".join(f"{pair}: {', '.join(verdicts)}" for pair, verdicts in pairs.items())


def readme_table(results: list[dict], folder: str) -> str:
    """One row per experiment: N, conditions, the verdicts, wall time, figure."""
    lines = ["| experiment | N per condition | conditions | the paper's comparisons | "
             "its parts (feedback, device) | wall time | figure |",
             "|---|---|---|---|---|---|---|"]
    for r in results:
        conditions = len(r["conditions"])
        wall = r["wall_seconds"] / 60.0
        machine = r.get("machine", {})
        lines.append(
            f"| `{r['experiment']}` ({r['title'].split('(')[-1].rstrip(')')}) | {r['trials']} | "
            f"{conditions} | {_verdicts(r, True)} | {_verdicts(r, False)} | "
            f"{wall:.0f} min ({r.get('jobs', 1)} process(es), {machine.get('cpus', '?')} CPUs) | "
            f"[png]({folder}/{r['experiment']}.png), [table]({folder}/{r['experiment']}.md) |")
    seeds = sorted({r["seed"] for r in results})
    lines += ["", f"Generated by `acef experiment report --results {folder}` from the saved "
              f"runs (seed {', '.join(map(str, seeds))}); each row links the full table with "
              "every interval and verdict."]
    return "\n".join(lines)


def update_readme(readme: str | Path, table: str, section: str = "experiments") -> None:
    """Replace the text between the README's `<!-- SECTION:begin -->` and
    `<!-- SECTION:end -->` markers with `table`."""
    begin, end = f"<!-- {section}:begin -->", f"<!-- {section}:end -->"
    path = Path(readme)
    text = path.read_text("utf-8")
    if begin not in text or end not in text:
        raise InputError(f"{path} has no {begin} … {end} markers to put the table between")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    path.write_text(f"{head}{begin}\n{table}\n{end}{tail}", "utf-8")
