"""Intervals and verdicts: Wilson for rates, bootstrap for means and paired differences, and
"inconclusive" whenever the interval of the difference spans zero."""

from __future__ import annotations

import json

import numpy as np
import pytest

from acef.metrics.intervals import mean_interval, paired_difference, verdict, wilson


def test_wilson_matches_the_textbook_interval_and_stays_inside_zero_one():
    w = wilson(4, 9)  # the paper's 44.4 % partial success
    assert w.estimate == pytest.approx(4 / 9)
    # Wilson score interval for 4/9 at 95 %: 0.189 .. 0.733
    assert w.low == pytest.approx(0.1888, abs=1e-3) and w.high == pytest.approx(0.7333, abs=1e-3)
    for k, n in [(0, 5), (5, 5), (1, 1)]:
        w = wilson(k, n)
        assert 0.0 <= w.low <= w.estimate <= w.high <= 1.0
    assert wilson(0, 5).low == 0.0 and wilson(0, 5).high > 0.3  # 0/5 does not prove 0 %
    assert wilson(0, 0).estimate is None


def test_bootstrap_interval_shrinks_with_n_and_covers_the_mean_at_about_its_level():
    rng = np.random.default_rng(1)
    small, large = rng.normal(10, 2, 8), rng.normal(10, 2, 400)
    a, b = mean_interval(small), mean_interval(large)
    assert a.low < a.estimate < a.high and b.low < b.estimate < b.high
    assert (b.high - b.low) < 0.5 * (a.high - a.low)
    covered = [(i.low < 10.0 < i.high) for i in
               (mean_interval(rng.normal(10, 2, 20), seed=k) for k in range(100))]
    assert 0.85 <= np.mean(covered) <= 1.0  # a 95 % interval, not a point


def test_one_value_has_no_spread_and_is_json_null():
    one = mean_interval([3.0])
    assert one.estimate == 3.0 and one.low is None and one.high is None
    assert json.loads(json.dumps(one.to_dict()))["low"] is None
    assert mean_interval([]).estimate is None


def test_paired_difference_and_verdicts():
    baseline = np.array([10.0, 12.0, 9.0, 11.0, 10.5, 12.5])
    faster = baseline - 2.0 + np.array([0.1, -0.1, 0.2, -0.2, 0.0, 0.1])
    diff = paired_difference(faster, baseline)
    assert diff.high < 0  # consistently faster on every seed
    assert verdict(diff, paper_difference=-85.0) == "agrees"  # the paper: ACE-F faster
    assert verdict(diff, paper_difference=+3.0) == "disagrees"
    assert verdict(diff, paper_difference=None) == "inconclusive"
    noisy = baseline + np.array([3.0, -3.0, 2.5, -2.5, 3.0, -3.2])
    spans = paired_difference(noisy, baseline)
    assert spans.low < 0 < spans.high
    assert verdict(spans, paper_difference=-85.0) == "inconclusive"


def test_pairing_matters_two_means_alone_would_overlap():
    """Seed-to-seed spread hides a small consistent effect in the means; the paired
    difference finds it."""
    rng = np.random.default_rng(3)
    base = rng.normal(100, 20, 12)
    treated = base - 1.0 + rng.normal(0, 0.2, 12)
    a, b = mean_interval(treated), mean_interval(base)
    assert a.high > b.low and b.high > a.low  # the two means' intervals overlap
    assert paired_difference(treated, base).high < 0


def test_paired_difference_refuses_unpaired_lengths():
    with pytest.raises(ValueError, match="equal lengths"):
        paired_difference([1, 2, 3], [1, 2])
