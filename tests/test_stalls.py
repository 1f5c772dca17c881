"""The machine's stall floor (`acef bench stalls`): gaps in a busy thread's clock readings."""

from __future__ import annotations

import json
import multiprocessing
import os
import subprocess
import sys

import pytest

from acef.errors import InputError
from acef.metrics.intervals import poisson_interval
from acef.teleop.stalls import (
    StallFloor,
    floor_line,
    measure_stalls,
    steal_ms,
)


def clock_with_gaps(gaps_s: dict[int, float], step_s: float = 1e-6):
    """A clock that advances `step_s` per reading, and by `gaps_s[i]` at reading i."""
    now, i = 0.0, 0

    def clock() -> float:
        nonlocal now, i
        now += gaps_s.get(i, step_s)
        i += 1
        return now

    return clock


def test_each_gap_counts_against_every_threshold_it_exceeds():
    gaps = {100: 0.3e-3, 200: 0.9e-3, 300: 2e-3, 400: 6e-3, 500: 0.05e-3}
    result = measure_stalls(0.02, clock=clock_with_gaps(gaps))
    assert result["stalls"] == {"0.1": 4, "0.5": 3, "0.8": 3, "1": 2, "5": 1}
    assert result["worst_ms"] == pytest.approx(6.0)
    assert result["seconds"] == pytest.approx(0.02, abs=1e-5)


def test_a_clock_without_gaps_has_no_stalls():
    result = measure_stalls(0.01, clock=clock_with_gaps({}))
    assert set(result["stalls"].values()) == {0}
    assert result["readings"] == pytest.approx(10_000, abs=2)


def test_a_non_positive_length_is_refused():
    with pytest.raises(InputError, match="positive --seconds"):
        measure_stalls(0.0)


@pytest.mark.skipif(not os.path.exists("/proc/stat"), reason="steal time is Linux's")
def test_steal_time_is_read_per_cpu_and_absent_for_a_cpu_that_is_not_there():
    assert steal_ms(None) >= 0.0
    assert steal_ms(0) >= 0.0
    assert steal_ms(10_000) is None


def test_bench_stalls_runs_on_the_loops_cpu():
    result = subprocess.run([sys.executable, "-m", "acef.cli", "bench", "stalls", "--seconds",
                             "0.3", "--json"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["readings"] > 1000
    if hasattr(os, "sched_getaffinity") and len(os.sched_getaffinity(0)) >= 2:
        assert out["cpu"] == max(os.sched_getaffinity(0))


@pytest.mark.skipif(not hasattr(os, "sched_getaffinity") or len(os.sched_getaffinity(0)) < 2,
                    reason="needs two CPUs to pin")
def test_busy_helpers_spin_on_the_other_cpus_and_are_gone_after():
    allowed = os.sched_getaffinity(0)
    result = measure_stalls(0.2, busy_helpers=True)
    assert result["cpu"] == max(allowed)
    assert result["busy_helpers"] == sorted(allowed - {max(allowed)})
    assert multiprocessing.active_children() == []
    assert os.sched_getaffinity(0) == allowed  # the caller's CPUs are given back


def test_the_floor_counts_stalls_over_the_loops_slack_before_and_after_and_scales_them():
    # 1 µs per reading; before the loop: gaps of 0.7 ms (over a 0.6 ms slack) at readings
    # 100 and 200 and one of 0.5 ms (under it); after: one of 0.7 ms at reading 50
    clocks = iter([clock_with_gaps({100: 0.7e-3, 200: 0.7e-3, 300: 0.5e-3}),
                   clock_with_gaps({50: 0.7e-3})])
    floor = StallFloor(window_s=0.01, clock=lambda: current())
    current = next(clocks)
    floor.measure()
    current = next(clocks)
    floor.measure()
    loop = {"ticks": 10_000, "deadline_misses": 4, "rate_hz": 1000.0}
    figure = floor.figure(loop, tick_us_median=400.0, loop_seconds=0.1)
    assert figure["slack_ms"] == pytest.approx(0.6)
    assert (figure["stalls_before"], figure["stalls_after"]) == (2, 1)
    measured = sum(figure["window_s"])
    assert figure["floor"] == pytest.approx(3 * 0.1 / measured)
    low, high = poisson_interval(3)
    assert figure["floor_ci95"] == pytest.approx([low * 0.1 / measured, high * 0.1 / measured])
    assert not figure["beyond_floor"]  # 4 misses against a floor of ~14 (up to ~36)
    # above the estimate but inside its interval is still the machine's
    assert figure["floor"] < 20 < figure["floor_ci95"][1]
    assert not floor.figure({**loop, "deadline_misses": 20}, tick_us_median=400.0,
                            loop_seconds=0.1)["beyond_floor"]
    many = floor.figure({**loop, "deadline_misses": 100}, tick_us_median=400.0,
                        loop_seconds=0.1)
    assert many["beyond_floor"]
    assert "100 of 10000, beyond the floor" in floor_line(many)


def test_the_floor_needs_both_windows_and_a_positive_one():
    floor = StallFloor(window_s=0.01, clock=clock_with_gaps({})).measure()
    with pytest.raises(RuntimeError, match="before and after"):
        floor.figure({"ticks": 1, "deadline_misses": 0, "rate_hz": 1000.0}, 100.0)
    with pytest.raises(InputError, match="positive window"):
        StallFloor(window_s=float("nan"))


def test_the_poisson_interval_is_garwoods():
    assert poisson_interval(0) == pytest.approx((0.0, 3.689), abs=1e-3)
    assert poisson_interval(10) == pytest.approx((4.795, 18.390), abs=1e-3)
