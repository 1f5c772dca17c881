"""Task experiments (Tables II and III): the device × feedback design, paired seeds,
intervals, paired differences and verdicts; outputs (JSON, markdown, PNG) and the README
table generated from them. Runs are N = 2 with short caps (simulated s) here."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest

from acef.experiments import collection, dragging, mopping, stacking
from acef.experiments.report import load, readme_table, save, update_readme
from acef.experiments.task_tables import Comparison, Metric, compare, design

logging.getLogger("acef.teleop").setLevel(logging.ERROR)

EXPERIMENTS = {
    "stacking": (stacking, 4.0),
    "dragging": (dragging, 10.0),
    "mopping": (mopping, 4.0),
    "collection": (collection, 4.0),
}
GELLO_ROWS = {"stacking": "joint_copy_off", "dragging": "joint_copy_off_lit",
              "mopping": "joint_copy_off_left_right"}


@pytest.fixture(scope="module")
def results() -> dict[str, dict]:
    return {name: module.__dict__[f"run_{name}"](trials=2, seed=0, max_seconds=cap)
            for name, (module, cap) in EXPERIMENTS.items()}


@pytest.mark.parametrize("name", list(EXPERIMENTS))
def test_every_condition_and_metric_has_an_interval_and_every_comparison_a_verdict(
        results, name):
    module, cap = EXPERIMENTS[name]
    result = results[name]
    assert set(result["table"]) == {c.key for c in module.CONDITIONS}
    for key, row in result["table"].items():
        assert set(row) == {m.key for m in module.METRICS}
        for metric in module.METRICS:
            cell = row[metric.key]
            assert cell["method"] == ("wilson" if metric.rate else "bootstrap")
            seen = [r[metric.key] for r in result["trials_detail"][key]
                    if r.get(metric.key) is not None]
            assert cell["n"] == len(seen), (key, metric.key)  # the trials that measured it
            if seen:
                mean = np.mean([float(bool(v)) if metric.rate else v for v in seen])
                assert cell["estimate"] == pytest.approx(mean), (key, metric.key)
            else:
                assert cell["estimate"] is None
        assert len(result["trials_detail"][key]) == 2
        assert [r["seed"] for r in result["trials_detail"][key]] == [0, 1]  # paired
    for c in result["comparisons"]:
        diff, paper = c["difference"], c["paper_difference"]
        assert diff["method"] == "paired bootstrap"
        if paper is None:
            assert c["verdict"] is None
        elif paper == 0 or diff["low"] is None or diff["low"] <= 0.0 <= diff["high"]:
            assert c["verdict"] == "inconclusive", c
        else:
            assert c["verdict"] == ("agrees" if (diff["estimate"] > 0) == (paper > 0)
                                    else "disagrees"), c
    assert result["params"]["max_seconds"] == cap
    json.dumps(result, allow_nan=False)  # every trial, strict JSON (no NaN)
    text = module.format_markdown(result)
    assert "ACE-F" in text and "Verdict" in text and "Wall time" in text


@pytest.mark.parametrize("name", list(GELLO_ROWS))
def test_the_joint_copy_condition_stands_where_the_paper_had_gello(results, name):
    result = results[name]
    row = GELLO_ROWS[name]
    assert result["design"][row]["device"] == "joint_copy"
    assert result["design"][row]["feedback"] is False
    assert row in result["paper"]  # the paper's GELLO figures sit beside it
    assert {r["device"] for r in result["trials_detail"][row]} == {"joint_copy"}
    effects = {c["effect"].split(":")[0] for c in result["comparisons"]}
    assert effects == {"paper's comparison", "feedback", "device"}


def test_design_has_no_feedback_cell_for_a_device_without_motors():
    cells = {(c.device, c.feedback) for c in design("box_stacking")}
    assert cells == {("acef", True), ("acef", False), ("joint_copy", False)}
    assert {c.senses for c in design("box_stacking") if not c.feedback} == {"vision"}


def test_collection_runs_stack_on_the_xarm7_as_in_the_paper(results):
    rows = results["collection"]["trials_detail"]
    assert {r["robot"] for r in rows["stack_acef_on"]} == {"xarm7"}
    assert {r["robot"] for r in rows["wipe_acef_off"]} == {"panda"}
    assert all(r["failure"] is None or isinstance(r["failure"], str)
               for rs in rows.values() for r in rs)


def test_mopping_pools_the_ratio_per_condition(results):
    result = results["mopping"]
    for key, rows in result["trials_detail"].items():
        pooled = result["pooled"]["values"][key]["max_over_mean"]
        forces = [r["force"] for r in rows if r.get("force")]
        if not forces:
            continue
        mean = sum(f["mean_N"] * f["n"] for f in forces) / sum(f["n"] for f in forces)
        assert pooled == pytest.approx(max(f["max_N"] for f in forces) / mean)


def _verdict(treatment: list[float], baseline: list[float], paper: tuple[float, float]) -> str:
    results = {"a": [{"x": v} for v in treatment], "b": [{"x": v} for v in baseline]}
    rows = compare(results, [Metric("x", "X", "min")], {"a": {"x": (paper[0], None)},
                                                        "b": {"x": (paper[1], None)}},
                   [Comparison("a", "b", "paper's comparison", ("a", "b"))],
                   {"a": "A", "b": "B"})
    return rows[0]["verdict"]


def test_a_verdict_is_inconclusive_when_the_paired_interval_spans_zero():
    rng = np.random.default_rng(0)
    base = list(rng.normal(10.0, 1.0, 12))
    lower = [b - 2.0 + rng.normal(0, 0.3) for b in base]  # clearly lower on every pair
    mixed = [b + rng.normal(0, 1.0) for b in base]  # differences on both sides of zero
    assert _verdict(lower, base, (5.0, 9.0)) == "agrees"  # the paper: lower too
    assert _verdict(lower, base, (9.0, 5.0)) == "disagrees"
    assert _verdict(mixed, base, (5.0, 9.0)) == "inconclusive"
    assert _verdict(lower[:1], base[:1], (5.0, 9.0)) == "inconclusive"  # one pair: no spread


def test_outputs_and_the_readme_table_are_generated_from_the_runs(results, tmp_path):
    for name, (module, _) in EXPERIMENTS.items():
        paths = save(results[name], module.format_markdown(results[name]), tmp_path)
        assert [p.name for p in paths] == [f"{name}.json", f"{name}.md", f"{name}.png"]
        assert paths[2].stat().st_size > 10_000
    loaded = load(tmp_path)
    assert [r["experiment"] for r in loaded] == ["stacking", "dragging", "mopping",
                                                  "collection"]
    table = readme_table(loaded, "docs/experiments")
    for name, result in results.items():
        verdicts = [c["verdict"] for c in result["comparisons"]
                    if c["effect"].startswith("paper's") and c["verdict"]]
        row = next(line for line in table.splitlines() if f"`{name}`" in line)
        assert all(v in row for v in verdicts) and f"| {result['trials']} |" in row
    readme = tmp_path / "README.md"
    readme.write_text("# x\n\n<!-- experiments:begin -->\nold, typed\n"
                      "<!-- experiments:end -->\n\nafter\n")
    update_readme(readme, table)
    text = readme.read_text()
    assert "old, typed" not in text and table in text and text.endswith("after\n")


def test_trials_do_not_depend_on_how_many_processes_run_them():
    def once(jobs: int) -> dict:
        result = dragging.run_dragging(trials=1, seed=3, max_seconds=6.0, jobs=jobs)
        for rows in result["trials_detail"].values():
            for row in rows:
                row.pop("loop")  # wall-clock figures
                row.pop("wall_s")
        return result["trials_detail"]

    assert once(1) == once(2)
