"""The paper's experiments: computed tables, reproducible trials, honest agreement lines."""

from __future__ import annotations

from acef.experiments.ablation import (
    METRICS,
    PAPER_TABLE_I,
    agreement,
    draw_trials,
    format_markdown,
    run_ablation,
)


def test_trials_are_seeded():
    assert draw_trials(3, 7) == draw_trials(3, 7)
    assert draw_trials(3, 7) != draw_trials(3, 8)


def test_agreement_names_the_best_term_per_metric():
    # a synthetic table where tanh wins everything: nothing agrees with the paper's |v|
    table = {
        term: {key: ((0.0 if sense == "min" else 1.0) if term == "tanh"
                     else (1.0 if sense == "min" else 0.0), 0.0)
               for key, _, sense in METRICS}
        for term in PAPER_TABLE_I
    }
    verdicts = agreement(table)
    assert all(v["best_here"] == "tanh" and v["best_in_paper"] == "abs" and not v["agrees"]
               for v in verdicts.values())


def test_ablation_runs_and_prints_ours_beside_the_paper():
    result = run_ablation("panda", trials=1, seed=3)
    for term in PAPER_TABLE_I:
        row = result["table"][term]
        assert 0.0 <= row["hf_energy_ratio"]["mean"] <= 1.0
        assert -1.0 <= row["feedback_correlation"]["mean"] <= 1.0
    text = format_markdown(result)
    assert "[0.758]" in text and "Parameters:" in text
    assert text.count("the simulation") == len(METRICS)
    assert len(result["comparisons"]) == 3 * len(METRICS)  # the paper's best vs each other
    assert {c["verdict"] for c in result["comparisons"]} == {"inconclusive"}  # N = 1
