"""The paper's experiments: computed tables, reproducible trials, honest agreement lines."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from acef.experiments.ablation import (
    CONDITIONS,
    METRICS,
    PAPER_TABLE_I,
    SENSITIVITY,
    agreement,
    cell,
    draw_trials,
    format_markdown,
    run_ablation,
)

DOCS = Path(__file__).parents[1] / "docs" / "experiments"


def test_trials_are_seeded():
    assert draw_trials(3, 7) == draw_trials(3, 7)
    assert draw_trials(3, 7) != draw_trials(3, 8)


def _runs(values: dict[str, list[float]]) -> dict[str, list[dict]]:
    """Per term, one row per trial with every Table-I metric set to that trial's value."""
    return {term: [{key: v for key, *_ in METRICS[:4]} for v in vals]
            for term, vals in values.items()}


def test_agreement_needs_a_paired_interval_that_excludes_zero():
    # lower is better for the first three metrics, higher for the correlation: make tanh
    # clearly best on every one over three paired trials
    clear = {"tanh": [0.1, 0.12, 0.11], "abs": [0.5, 0.55, 0.52], "v2": [0.6, 0.7, 0.65],
             "exp": [0.8, 0.85, 0.9]}
    verdicts = agreement(_runs(clear))
    hf = verdicts["hf_energy_ratio"]
    assert hf["best_here"] == "tanh" and hf["best_in_paper"] == "abs"
    assert hf["verdict"] == "disagrees"
    # the correlation is "higher is better": there abs (middle) loses to exp, clearly
    assert verdicts["feedback_correlation"]["best_here"] == "exp"
    # one trial: no interval, no verdict either way
    one = agreement(_runs({t: v[:1] for t, v in clear.items()}))
    assert all(v["verdict"] == "inconclusive" and v["paired_difference_interval"] is None
               for v in one.values())
    # overlapping trials: the best here is the paper's, but not clearly
    noisy = {"abs": [0.1, 0.9, 0.5], "tanh": [0.9, 0.1, 0.55], "v2": [1.0, 1.0, 1.0],
             "exp": [2.0, 2.0, 2.0]}
    assert agreement(_runs(noisy))["hf_energy_ratio"]["verdict"] == "inconclusive"


def test_one_trial_has_a_null_spread_never_zero_or_nan():
    assert cell([0.3]) == {"mean": 0.3, "sd": None, "n": 1}
    assert cell([None, None]) == {"mean": None, "sd": None, "n": 0}
    assert cell([1.0, 3.0])["sd"] == pytest.approx(1.4142135623730951)


@pytest.fixture(scope="module")
def one_trial():
    return run_ablation("panda", trials=1, seed=3)


def test_ablation_runs_both_conditions_beside_the_paper(one_trial):
    result = one_trial
    assert set(result["tables"]) == set(CONDITIONS)
    for condition in CONDITIONS:
        for term in PAPER_TABLE_I:
            row = result["tables"][condition][term]
            assert 0.0 <= row["hf_energy_ratio"]["mean"] <= 1.0
            assert -1.0 <= row["feedback_correlation"]["mean"] <= 1.0
            assert row["hf_energy_ratio"]["sd"] is None  # one trial
    assert result["formulas"]["paper"]["feedback"]["speed_hold_s"] == 0.0
    assert result["formulas"]["before"]["feedback"]["speed_hold_s"] > 0.0
    text = format_markdown(result)
    assert "[0.758]" in text and "Parameters:" in text and "± 0" not in text
    assert "instantaneous follower speed" in text and "before the cue study" in text
    assert text.count("inconclusive (one trial") == 4 * len(CONDITIONS)
    json.dumps(result, allow_nan=False)  # null, never NaN
    assert len(result["comparisons"]) == 3 * 4  # the paper's best vs each other term
    assert {c["verdict"] for c in result["comparisons"]} == {"inconclusive"}  # N = 1


def test_each_condition_runs_its_own_velocity_term(one_trial):
    """The same session under each term: with u = v / v_ref well above 1 in the fast free
    motion, tanh(u) < |u| < u² < exp(u), so the factor sqrt(α|Δee|² / (1 + h(u))) and the
    force felt in free motion fall in that order. One term run for all four would give four
    equal rows; one condition's config for both, two equal tables."""
    rows = one_trial["per_trial"]
    for condition in CONDITIONS:
        free = {t: rows[condition][t][0]["free_motion_rms_N"] for t in PAPER_TABLE_I}
        assert free["tanh"] > free["abs"] > free["v2"] > free["exp"], (condition, free)
        assert free["v2"] > 3 * free["exp"], (condition, free)  # exp(u) dwarfs u²
    assert rows["paper"] != rows["before"]


def test_the_ablation_runs_the_terms_on_the_paper_cue_and_the_observer_cue_beside_them(one_trial):
    """The velocity terms exist only in the paper's cue; the observer cue (the default) runs
    the same sessions once, as its own row: a row run with a paper config would equal one."""
    result = one_trial
    assert all(f["feedback"]["mode"] == "paper" for f in result["formulas"].values())
    assert result["observer"]["feedback"]["mode"] == "observer"
    free = result["observer"]["per_trial"][0]["free_motion_rms_N"]
    terms = {t: result["per_trial"]["paper"][t][0]["free_motion_rms_N"] for t in PAPER_TABLE_I}
    assert all(abs(free - v) > 1e-3 for v in terms.values()), (free, terms)
    assert "| observer cue (no term) |" in format_markdown(result)


def test_ablation_reports_each_metrics_ranking_under_its_parameters(one_trial):
    sens = one_trial["sensitivity"]
    assert set(sens) == set(SENSITIVITY)
    for key, (param, values) in SENSITIVITY.items():
        assert sens[key]["parameter"] == param
        for condition in CONDITIONS:
            rankings = sens[key][condition]["rankings"]
            assert list(rankings) == [str(v) for v in values]
            assert all(sorted(order) == sorted(PAPER_TABLE_I) for order in rankings.values())
    assert "cutoff_hz=2.0" in format_markdown(one_trial)


def test_study_setups_change_one_thing_each():
    from acef.assembly.cue import CueSetup
    from acef.experiments.cue_study import setup_with

    base = CueSetup()
    changed = setup_with(base, alpha=1e4, follower_gain=3.0)
    assert changed.feedback.alpha == 1e4 and changed.follower_gain == 3.0
    assert changed.feedback.stiffness == base.feedback.stiffness and changed.scale == base.scale
    spec = changed.spec()
    assert spec.kp == pytest.approx(3.0 * base.spec().kp)
    assert spec.kd == pytest.approx(3.0 ** 0.5 * base.spec().kd)


def test_pareto_front_keeps_the_points_nothing_beats_on_both():
    from acef.experiments.cue_study import pareto

    points = [{"label": "fast but loud", "onset_ms": 10.0, "free_rms_N": 0.9},
              {"label": "slow and quiet", "onset_ms": 200.0, "free_rms_N": 0.1},
              {"label": "dominated", "onset_ms": 220.0, "free_rms_N": 0.5},
              {"label": "never felt", "onset_ms": None, "free_rms_N": 0.05}]
    assert pareto(points) == ["fast but loud", "slow and quiet", "never felt"]


def test_study_markdown_marks_each_curves_pareto_front():
    from acef.experiments.cue_study import COLUMNS, format_markdown, pareto

    def point(label: str, onset: float | None, free: float) -> dict:
        p = {key: 0.0 for key, _, _ in COLUMNS}
        p.update(label=label, onset_ms=onset, free_rms_N=free, onset_by_speed_ms={},
                 targets_met=1, targets=12)
        return p

    curves = {"stiff": [point("K = 600", 20.0, 0.6), point("K = 75", 500.0, 0.1),
                        point("K = 300", 600.0, 0.3)],
              "alpha": [point("alpha = 1e4", None, 0.05), point("alpha = 1e6", 100.0, 0.2)]}
    study = {"robot": "panda", "defaults": {"alpha": 1e6}, "scale": 1.5, "follower_gain": 1.0,
             "rows": [point("defaults", 100.0, 0.2)],
             "curves": {name: {"points": pts, "pareto": pareto(pts)}
                        for name, pts in curves.items()},
             "estimator_ceiling": {"delta_ee": {"in_contact_r": 0.1, "pooled_r": 0.2}}}
    text = format_markdown(study)
    assert "Trade-off, stiff" in text and "Trade-off, alpha" in text
    assert "| K = 600 * |" in text and "| K = 75 * |" in text and "| K = 300 |" in text
    assert "| alpha = 1e4 * |" in text and "| alpha = 1e6 * |" in text
    assert "| — |" in text  # an onset never felt prints as a dash, not 0 or nan


def test_the_readme_row_of_the_ablation_keeps_its_seven_cells(one_trial):
    """The terms' labels hold a '|' (|v|): unescaped, it would split the README's table row."""
    import re

    from acef.experiments.report import readme_table

    row = readme_table([one_trial], "docs/experiments").splitlines()[2]
    assert row.startswith("| `ablation`")
    assert len(re.split(r"(?<!\\)\|", row)) == 9  # seven cells between the outer bars
    assert one_trial["machine"]["cpus"] >= 1


NO_TORCH = """
import sys
class NoTorch:  # as where the learn extra is not installed
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] == "torch":
            raise ImportError("No module named 'torch'")
sys.meta_path.insert(0, NoTorch())
from acef.cli.main import main
sys.exit(main(sys.argv[1:]))
"""


def _report_without_torch(results) -> subprocess.CompletedProcess:
    """`acef experiment report` in an interpreter where `import torch` fails."""
    return subprocess.run([sys.executable, "-c", NO_TORCH, "experiment", "report", "--results",
                           str(results)], capture_output=True, text=True, timeout=300,
                          check=False)


def test_report_rebuilds_the_imitation_section_without_torch(tmp_path):
    """The saved imitation rows are a table, not a training run: no torch needed to print it."""
    saved = json.loads((DOCS / "imitation.json").read_text())
    (tmp_path / "imitation.json").write_text(json.dumps(saved))
    (tmp_path / "ablation.json").write_text((DOCS / "ablation.json").read_text())
    run = _report_without_torch(tmp_path)
    assert run.returncode == 0, run.stderr
    task = saved["rows"][0]
    assert f"| {task['task']}, {task['robot']} | on |" in run.stdout
    assert "| `ablation` (Table I) |" in run.stdout


def test_a_corrupt_imitation_file_is_one_line_naming_it(tmp_path):
    (tmp_path / "imitation.json").write_text('{"rows": [')  # cut short, as by a full disk
    (tmp_path / "ablation.json").write_text((DOCS / "ablation.json").read_text())
    run = _report_without_torch(tmp_path)
    assert run.returncode == 2, run.stderr
    assert "Traceback" not in run.stderr
    assert "imitation.json is not a saved imitation result" in run.stderr
    assert "git checkout" in run.stderr


def test_the_imitation_console_table_keeps_its_columns_apart():
    """Intervals are wider than any fixed column: each cell stays its own column."""
    from acef.experiments.imitation_results import format_table

    rows = json.loads((DOCS / "imitation.json").read_text())["rows"]
    lines = format_table(rows).splitlines()
    body = [re.split(r"\s{2,}", line.strip()) for line in lines[2:]]
    assert [len(cells) for cells in body] == [7] * len(rows)
    assert [cells[:3] for cells in body] == [[r["task"], r["robot"], r["arm"]] for r in rows]
