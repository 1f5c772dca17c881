"""The paper's experiments: computed tables, reproducible trials, honest agreement lines."""

from __future__ import annotations

import numpy as np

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


def _sessions(best: str, margin: float, n: int = 8) -> dict[str, list[dict]]:
    """Synthetic per-session results: `best` better than the others by `margin` on every
    metric, over session-to-session spread shared by all terms (as the same sessions give)."""
    rng = np.random.default_rng(0)
    base = rng.normal(1.0, 0.3, n)
    noise = {t: rng.normal(0.0, 0.05, n) for t in PAPER_TABLE_I}
    noise = {t: v - v.mean() for t, v in noise.items()}  # no term better by chance
    return {t: [{key: base[i] + noise[t][i]
                 + (margin if t == best else 0.0) * (-1.0 if sense == "min" else 1.0)
                 for key, _, sense in METRICS} for i in range(n)]
            for t in PAPER_TABLE_I}


def test_agreement_needs_the_best_term_to_be_clear_of_the_noise():
    clear = agreement(_sessions("tanh", margin=0.5))
    assert all(v["best_here"] == "tanh" and v["verdict"] == "disagrees" for k, v in
               clear.items() if v["best_in_paper"] != "tanh")
    papers = {v["best_in_paper"] for v in clear.values()}
    for term in papers:  # the paper's best, clearly best here too
        assert all(v["verdict"] == "agrees" for v in agreement(_sessions(term, 0.5)).values()
                   if v["best_in_paper"] == term)
    # a best mean by less than the noise names nothing: the paired intervals span zero
    noisy = agreement(_sessions("tanh", margin=0.001))
    assert {v["verdict"] for v in noisy.values()} == {"inconclusive"}


def test_ablation_runs_and_prints_ours_beside_the_paper():
    result = run_ablation("panda", trials=1, seed=3)
    for term in PAPER_TABLE_I:
        row = result["table"][term]
        assert 0.0 <= row["hf_energy_ratio"]["mean"] <= 1.0
        assert -1.0 <= row["feedback_correlation"]["mean"] <= 1.0
    text = format_markdown(result)
    assert "[0.758]" in text and "Parameters:" in text
    assert text.count("(paired, same sessions)") == len(METRICS)
    assert {a["verdict"] for a in result["agreement"].values()} == {"inconclusive"}  # N = 1
    assert " ± — [" in text  # one session: its spread is null, never 0
    assert len(result["comparisons"]) == 3 * len(METRICS)  # the paper's best vs each other
    assert {c["verdict"] for c in result["comparisons"]} == {"inconclusive"}  # N = 1
