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

With `busy_helpers` every other CPU runs a spinning process meanwhile (started as the
recorder's renderer is, off the loop's CPU): a virtual machine whose host cannot run all its
virtual CPUs at once then steals from the loop's CPU whenever the others are busy, as they
are while a recording renders its cameras.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import multiprocessing.synchronize
import os
import time
from collections.abc import Callable, Iterator, Sequence

from acef.errors import InputError
from acef.processes import LoopCpu, start_helper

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


def _spin(ready: multiprocessing.synchronize.Semaphore,
          stop: multiprocessing.synchronize.Event) -> None:
    ready.release()
    while not stop.is_set():
        for _ in range(10_000):
            pass


@contextlib.contextmanager
def _busy(cpus: frozenset[int]) -> Iterator[None]:
    """One spinning process per CPU in `cpus` (helpers land there), until the block ends."""
    ctx = multiprocessing.get_context("spawn")
    ready, stop = ctx.Semaphore(0), ctx.Event()
    spinners = [ctx.Process(target=_spin, args=(ready, stop), daemon=True) for _ in cpus]
    try:
        for process in spinners:
            start_helper(process)
        for _ in spinners:
            if not ready.acquire(timeout=60):
                raise RuntimeError("a spinning helper did not start within 60 s")
        yield
    finally:
        stop.set()
        for process in spinners:
            process.join(timeout=10)
            if process.is_alive():
                process.kill()


def measure_stalls(seconds: float, thresholds_ms: Sequence[float] = THRESHOLDS_MS,
                   clock: Callable[[], float] = time.perf_counter,
                   busy_helpers: bool = False) -> dict:
    """Spin for `seconds` on the loop's CPU; count the gaps between clock readings longer
    than each threshold, the worst gap, and the steal time the kernel booked meanwhile."""
    if not seconds > 0:
        raise InputError(f"stall measurement needs a positive --seconds, got {seconds}")
    shortest = min(thresholds_ms) * 1e-3
    gaps: list[float] = []
    with LoopCpu() as pinned, _busy(pinned.helpers if busy_helpers else frozenset()):
        cpu, busy = pinned.loop, sorted(pinned.helpers) if busy_helpers else []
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
        "busy_helpers": busy,
        "readings": readings,
        "stalls": {f"{t:g}": sum(gap > t * 1e-3 for gap in gaps) for t in thresholds_ms},
        "worst_ms": max(gaps, default=0.0) * 1e3,
        "steal_ms": None if steal_before is None or steal_after is None
        else steal_after - steal_before,
    }


def format_stalls(result: dict) -> str:
    where = f"CPU {result['cpu']} (the loop's)" if result["cpu"] is not None \
        else "any CPU (not pinned)"
    if result["busy_helpers"]:
        where += f", the others ({', '.join(map(str, result['busy_helpers']))}) busy"
    counts = ", ".join(f"> {t} ms: {n}" for t, n in result["stalls"].items())
    steal = "not reported" if result["steal_ms"] is None else f"{result['steal_ms']:.0f} ms"
    return (f"a busy thread on {where} for {result['seconds']:.1f} s: stalls {counts}; "
            f"worst {result['worst_ms']:.2f} ms; steal time {steal}")
