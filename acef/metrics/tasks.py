"""Task metrics for the paper's evaluation suite (Table II): mopping, dragging, trial summaries.

Pure functions on numpy arrays and plain Python values; spreads are *sample* standard
deviations (ddof = 1), as in a table of "mean ± sd" over user trials.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from numbers import Real

import numpy as np
from numpy.typing import ArrayLike


def mean_sd(values: ArrayLike) -> tuple[float, float]:
    """Mean and sample standard deviation (ddof = 1).

    One value has no spread to estimate: its sd is NaN (not 0, which would claim certainty).
    """
    a = np.asarray(values, dtype=float).ravel()
    if a.size == 0:
        raise ValueError("mean_sd needs at least one value")
    sd = float(np.std(a, ddof=1)) if a.size > 1 else float("nan")
    return float(np.mean(a)), sd


def force_consistency(
    normal_force: ArrayLike, contact_mask: ArrayLike | None = None
) -> dict[str, float]:
    """Normal-force statistics over contact, as the paper's mopping rows ("mean ± sd", max/avg).

    ``contact_mask`` selects the samples in contact; by default those with a positive normal
    force, since off-table samples would drag the mean down and inflate max/avg. Returns mean,
    sample sd, max, max/mean (the paper's "Max/Avg. Force Ratio"), sd/mean and the count.
    """
    f = np.asarray(normal_force, dtype=float).ravel()
    mask = f > 0.0 if contact_mask is None else np.asarray(contact_mask, dtype=bool).ravel()
    if mask.shape != f.shape:
        raise ValueError(f"contact_mask {mask.shape} must match normal_force {f.shape}")
    selected = f[mask]
    if selected.size == 0:
        raise ValueError("no samples in contact")
    mean, sd = mean_sd(selected)
    if mean <= 0.0:
        raise ValueError("mean normal force in contact must be positive")
    peak = float(selected.max())
    return {
        "mean_N": mean,
        "sd_N": sd,
        "max_N": peak,
        "max_over_mean": peak / mean,
        "cv": sd / mean,
        "n": float(selected.size),
    }


def stop_distance(
    block_pos: ArrayLike,
    obstacle_point: ArrayLike,
    direction: ArrayLike,
    half_length: float = 0.0,
) -> float:
    """Signed distance of the block's leading edge past the obstacle line (m).

    ``direction`` is the drag direction (any length) and ``obstacle_point`` any point on the
    line; ``half_length`` is the block's half-extent along ``direction``, so the leading edge is
    the centre plus that. Positive: the block crossed by that much; negative: it stopped short.
    """
    p = np.asarray(block_pos, dtype=float)
    d = np.asarray(direction, dtype=float)
    norm = float(np.linalg.norm(d))
    if norm == 0.0:
        raise ValueError("direction must be non-zero")
    return float(np.dot(p - np.asarray(obstacle_point, dtype=float), d / norm)) + half_length


def dragging_result(
    block_traj: ArrayLike,
    obstacle_point: ArrayLike,
    direction: ArrayLike,
    half_length: float = 0.0,
) -> dict[str, float | bool]:
    """Box-dragging grade from the block's trajectory (N, d): final and worst stop distance.

    Success means the leading edge never crossed the line, as in the paper ("stopping the box
    before it crossed the line"), not merely that it came to rest behind it.
    """
    traj = np.atleast_2d(np.asarray(block_traj, dtype=float))
    dist = [stop_distance(p, obstacle_point, direction, half_length) for p in traj]
    return {
        "final_distance_m": dist[-1],
        "max_distance_m": max(dist),
        "success": max(dist) <= 0.0,
    }


def success_rate(outcomes: Iterable[bool]) -> float:
    """Share of successful trials in percent, as the paper's tables print it."""
    flags = [bool(x) for x in outcomes]
    if not flags:
        raise ValueError("success_rate needs at least one outcome")
    return 100.0 * sum(flags) / len(flags)


def summarise_trials(trials: Sequence[Mapping[str, object]]) -> dict[str, dict[str, float]]:
    """Aggregate each numeric field over trials to ``{"mean", "sd", "n"}`` (sample sd).

    Fields are kept in first-seen order; a trial missing a field is skipped for that field
    (``n`` says how many had it). Booleans count as 0/1, so a ``success`` field's mean is the
    success fraction. Non-numeric values (strings, nested dicts such as ``params``) are ignored.
    """
    columns: dict[str, list[float]] = {}
    for trial in trials:
        for key, value in trial.items():
            if isinstance(value, Real | np.bool_):
                columns.setdefault(key, []).append(float(value))
    summary = {}
    for key, values in columns.items():
        mean, sd = mean_sd(values)
        summary[key] = {"mean": mean, "sd": sd, "n": float(len(values))}
    return summary


def bootstrap_mean_interval(
    values: ArrayLike, level: float = 0.95, resamples: int = 4000, seed: int = 0
) -> tuple[float, float] | None:
    """Percentile-bootstrap interval of the mean (seeded, so a table reproduces).

    For paired differences between two conditions this is the interval of the difference.
    Fewer than two values have no spread to resample: None, never a zero-width interval.
    """
    a = np.asarray(values, dtype=float).ravel()
    if a.size < 2:
        return None
    means = np.random.default_rng(seed).choice(a, size=(resamples, a.size)).mean(axis=1)
    tail = 50.0 * (1.0 - level)
    return float(np.percentile(means, tail)), float(np.percentile(means, 100.0 - tail))
