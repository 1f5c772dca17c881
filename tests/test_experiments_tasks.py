"""Task experiments (Tables II and III): each runs at N=1 (trials capped short here), returns
every condition × metric with the paper's figures and an agreement line, and reproduces."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from acef.experiments import collection, dragging, mopping, stacking

logging.getLogger("acef.teleop").setLevel(logging.ERROR)

EXPERIMENTS = {
    "stacking": (stacking.run_stacking, stacking.format_markdown, stacking, 4.0),
    "dragging": (dragging.run_dragging, dragging.format_markdown, dragging, 12.0),
    "mopping": (mopping.run_mopping, mopping.format_markdown, mopping, 4.0),
    "collection": (collection.run_collection, collection.format_markdown, collection, 6.0),
}


@pytest.mark.parametrize("name", list(EXPERIMENTS))
def test_experiment_runs_at_n1_with_every_cell(name):
    run, fmt, module, cap = EXPERIMENTS[name]
    result = run(trials=1, seed=0, max_seconds=cap)
    assert set(result) >= {"table", "paper", "agreement", "params", "conditions", "trials",
                           "seed", "robot", "baseline_note", "trials_detail"}
    assert set(result["table"]) == {c.key for c in module.CONDITIONS}
    for row in result["table"].values():
        assert set(row) == {m.key for m in module.METRICS}
        for cell in row.values():
            assert set(cell) == {"mean", "sd", "n"}
    assert result["agreement"] and all("agrees" in a for a in result["agreement"])
    text = fmt(result)
    assert "GELLO" in text and "ACE-F" in text
    for a in result["agreement"]:
        assert ("DISAGREES" in text) or a["agrees"]
    assert result["params"]["max_seconds"] == cap


def test_agreement_says_when_the_simulation_disagrees():
    from acef.experiments.task_tables import agreement, agreement_line

    a = agreement("Time", (10.0, 5.0), (7.0, 9.0), "min", ("ACE-F", "baseline"))
    assert not a["agrees"] and a["better_here"] == "baseline"
    assert "DISAGREES" in agreement_line(a)
    b = agreement("Success", (100.0, 50.0), (90.0, 70.0), "max", ("ACE-F", "baseline"))
    assert b["agrees"] and "DISAGREES" not in agreement_line(b)


def test_experiment_is_reproducible_with_a_seed():
    def once() -> dict:
        result = dragging.run_dragging(trials=1, seed=3, max_seconds=12.0)
        result["params"].pop("wall_seconds")
        for rows in result["trials_detail"].values():
            for row in rows:
                row.pop("loop")  # wall-clock figures
        return result

    first, second = once(), once()
    assert first["trials_detail"] == second["trials_detail"]
    np.testing.assert_equal(first["table"], second["table"])
