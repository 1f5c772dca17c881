"""The machine's stall floor (`acef bench stalls`): gaps in a busy thread's clock readings."""

from __future__ import annotations

import json
import multiprocessing
import os
import subprocess
import sys

import pytest

from acef.errors import InputError
from acef.teleop.stalls import measure_stalls, steal_ms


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
