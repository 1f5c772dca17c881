"""How often this machine takes the CPU from a busy thread: the floor under missed deadlines.

A tick misses its deadline when its work plus the time its thread did not run exceeds the
period. The second part belongs to the machine, not to the loop: an interrupt, another
process scheduled on the loop's CPU or, in a virtual machine, the host running something else
(*steal time*). `measure_stalls` spins on the clock on the loop's own CPU (pinned as
`LoopCpu` pins the loop) and counts every gap between two clock readings longer than each
threshold, as `cyclictest` does for a sleeping thread. A simulated recording runs its ticks
back to back, so each stall longer than a tick's slack (period − tick time) costs it one
missed deadline whatever the loop does; on hardware, where the loop sleeps between ticks,
only the stalls that land inside a tick do.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence

from acef.errors import InputError
from acef.processes import LoopCpu

THRESHOLDS_MS = (0.1, 0.5, 0.8, 1.0, 5.0)


def steal_ms(cpu: int | None) -> float | None:
    """The hypervisor's steal time so far (ms), of one CPU or of all; None where the kernel
    does not report it (not Linux, or no steal column)."""
    try:
        with open("/proc/stat") as stat:
            lines = stat.read().splitlines()
    except OSError:
        return None
    name = "cpu" if cpu is None else f"cpu{cpu}"
    fields = next((line.split() for line in lines if line.split()[:1] == [name]), None)
    if fields is None or len(fields) < 9:
        return None
    return int(fields[8]) * 1000.0 / os.sysconf("SC_CLK_TCK")


def measure_stalls(seconds: float, thresholds_ms: Sequence[float] = THRESHOLDS_MS,
                   clock: Callable[[], float] = time.perf_counter) -> dict:
    """Spin for `seconds` on the loop's CPU; count the gaps between clock readings longer
    than each threshold, the worst gap, and the steal time the kernel booked meanwhile."""
    if not seconds > 0:
        raise InputError(f"stall measurement needs a positive --seconds, got {seconds}")
    shortest = min(thresholds_ms) * 1e-3
    gaps: list[float] = []
    with LoopCpu() as pinned:
        cpu = pinned.loop
        steal_before = steal_ms(cpu)
        start = last = clock()
        readings = 0
        while last - start < seconds:
            now = clock()
            if now - last > shortest:
                gaps.append(now - last)
            last = now
            readings += 1
        steal_after = steal_ms(cpu)
    return {
        "seconds": last - start,
        "cpu": cpu,
        "readings": readings,
        "stalls": {f"{t:g}": sum(gap > t * 1e-3 for gap in gaps) for t in thresholds_ms},
        "worst_ms": max(gaps, default=0.0) * 1e3,
        "steal_ms": None if steal_before is None or steal_after is None
        else steal_after - steal_before,
    }


def format_stalls(result: dict) -> str:
    where = f"CPU {result['cpu']} (the loop's)" if result["cpu"] is not None \
        else "any CPU (not pinned)"
    counts = ", ".join(f"> {t} ms: {n}" for t, n in result["stalls"].items())
    steal = "not reported" if result["steal_ms"] is None else f"{result['steal_ms']:.0f} ms"
    return (f"a busy thread on {where} for {result['seconds']:.1f} s: stalls {counts}; "
            f"worst {result['worst_ms']:.2f} ms; steal time {steal}")
