"""Confidence intervals and verdicts for comparisons between conditions (DESIGN §12).

A success rate is k/n with a Wilson 95 % interval; a mean gets a bootstrap 95 % interval; two
conditions run on paired seeds are compared through the interval of their paired difference.
A verdict against the paper's direction is "agrees" or "disagrees" only when that interval
excludes zero, "inconclusive" otherwise. With fewer than two values a spread is unknown: the
bounds are None (JSON null), never 0 or NaN.

scipy does the statistics (`binomtest(...).proportion_ci(method="wilson")`,
`stats.bootstrap` with the BCa method); this module fixes the conventions.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats

LEVEL = 0.95
RESAMPLES = 4000
VERDICTS = ("agrees", "disagrees", "inconclusive")


@dataclass(frozen=True)
class Interval:
    """An estimate with its confidence interval; bounds are None when they cannot be known."""

    estimate: float | None
    low: float | None
    high: float | None
    n: int
    method: str

    def excludes_zero(self) -> bool:
        return self.low is not None and self.high is not None and (self.low > 0 or self.high < 0)

    def to_dict(self) -> dict:
        return asdict(self)


def wilson(successes: int, trials: int, level: float = LEVEL) -> Interval:
    """The success rate k/n with its Wilson score interval (sound at small n and near 0 or 1)."""
    if trials <= 0:
        return Interval(None, None, None, 0, "wilson")
    ci = stats.binomtest(int(successes), int(trials)).proportion_ci(level, method="wilson")
    return Interval(successes / trials, float(ci.low), float(ci.high), int(trials), "wilson")


def poisson_interval(count: int, level: float = LEVEL) -> tuple[float, float]:
    """The exact (Garwood) interval of a Poisson mean from one `count` (events in a window)."""
    tail = (1.0 - level) / 2.0
    low = 0.0 if count == 0 else float(stats.chi2.ppf(tail, 2 * count)) / 2.0
    return low, float(stats.chi2.ppf(1.0 - tail, 2 * count + 2)) / 2.0


def _finite(values: ArrayLike) -> np.ndarray:
    a = np.asarray(values, dtype=float).ravel()
    return a[np.isfinite(a)]


def mean_interval(values: ArrayLike, seed: int = 0, level: float = LEVEL) -> Interval:
    """The mean with a bootstrap (BCa) interval; bounds None below two values, and the mean
    itself when every value is the same (there is nothing to resample)."""
    a = _finite(values)
    if a.size == 0:
        return Interval(None, None, None, 0, "bootstrap")
    mean = float(a.mean())
    if a.size < 2:
        return Interval(mean, None, None, 1, "bootstrap")
    if np.ptp(a) == 0:
        return Interval(mean, mean, mean, int(a.size), "bootstrap")
    res = stats.bootstrap((a,), np.mean, confidence_level=level, n_resamples=RESAMPLES,
                          method="BCa", rng=np.random.default_rng(seed))
    low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
    if not (math.isfinite(low) and math.isfinite(high)):  # BCa degenerate: percentile instead
        res = stats.bootstrap((a,), np.mean, confidence_level=level, n_resamples=RESAMPLES,
                              method="percentile", rng=np.random.default_rng(seed))
        low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
    return Interval(mean, low, high, int(a.size), "bootstrap")


def paired_difference(treatment: ArrayLike, baseline: ArrayLike, seed: int = 0,
                      level: float = LEVEL) -> Interval:
    """mean(treatment − baseline) over pairs run on the same seeds, with a bootstrap interval.

    Success outcomes (0/1) work too: the estimate is then the difference of success rates.
    Pairs where either value is missing (NaN) are dropped.
    """
    a = np.asarray(treatment, dtype=float).ravel()
    b = np.asarray(baseline, dtype=float).ravel()
    if a.shape != b.shape:
        raise ValueError(f"paired values need equal lengths, got {a.size} and {b.size}")
    keep = np.isfinite(a) & np.isfinite(b)
    interval = mean_interval(a[keep] - b[keep], seed, level)
    return Interval(interval.estimate, interval.low, interval.high, interval.n,
                    "paired bootstrap")


def verdict(difference: Interval, paper_difference: float | None) -> str:
    """Whether our treatment − baseline difference goes the paper's way.

    "agrees" when the interval excludes zero on the side of the paper's difference,
    "disagrees" when it excludes zero on the other side, "inconclusive" when it spans zero
    (or the paper gives no direction).
    """
    if paper_difference is None or paper_difference == 0 or not difference.excludes_zero():
        return "inconclusive"
    assert difference.estimate is not None
    same_side = (difference.estimate > 0) == (paper_difference > 0)
    return "agrees" if same_side else "disagrees"
