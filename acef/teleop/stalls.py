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

`StallFloor` makes this the figure beside a loop's missed deadlines: measured in the same
run, on the loop's CPU, just before and just after the loop, and scaled to its duration
(`acef bench tick` and `acef record` print both; the target is no misses beyond the floor).
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import multiprocessing.synchronize
import os
import time
from collections.abc import Callable, Iterator, Sequence

from acef.errors import InputError
from acef.metrics.intervals import poisson_interval
from acef.processes import LoopCpu, start_helper

THRESHOLDS_MS = (0.1, 0.5, 0.8, 1.0, 5.0)
FLOOR_WINDOW_S = 5.0  # before and after the loop: one CPU-stall rate each
FLOOR_SHORTEST_MS = 0.05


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


def _spin_gaps(seconds: float, shortest_s: float, clock: Callable[[], float],
               busy_helpers: bool) -> tuple[dict, list[float]]:
    """Spin on the loop's CPU for `seconds`: the run's facts and every gap over `shortest_s`."""
    if not seconds > 0 or not math.isfinite(seconds):
        raise InputError(f"stall measurement needs a positive --seconds, got {seconds}")
    gaps: list[float] = []
    with LoopCpu() as pinned, _busy(pinned.helpers if busy_helpers else frozenset()):
        cpu, busy = pinned.loop, sorted(pinned.helpers) if busy_helpers else []
        steal_before = steal_ms(cpu)
        start = last = clock()
        readings = 0
        while last - start < seconds:
            now = clock()
            if now - last > shortest_s:
                gaps.append(now - last)
            last = now
            readings += 1
        steal_after = steal_ms(cpu)
    return {
        "seconds": last - start,
        "cpu": cpu,
        "busy_helpers": busy,
        "readings": readings,
        "worst_ms": max(gaps, default=0.0) * 1e3,
        "steal_ms": None if steal_before is None or steal_after is None
        else steal_after - steal_before,
    }, gaps


def measure_stalls(seconds: float, thresholds_ms: Sequence[float] = THRESHOLDS_MS,
                   clock: Callable[[], float] = time.perf_counter,
                   busy_helpers: bool = False) -> dict:
    """Spin for `seconds` on the loop's CPU; count the gaps between clock readings longer
    than each threshold, the worst gap, and the steal time the kernel booked meanwhile."""
    run, gaps = _spin_gaps(seconds, min(thresholds_ms) * 1e-3, clock, busy_helpers)
    return {**run, "stalls": {f"{t:g}": sum(gap > t * 1e-3 for gap in gaps)
                              for t in thresholds_ms}}


class StallFloor:
    """The machine's stall floor under one loop run, measured in the same run.

    The loop's misses and the floor cannot be measured at once on one CPU (a thread spinning
    beside the loop would take the CPU from it, and on another CPU it measures another
    CPU), so the clock-reading thread runs `window_s` on the loop's CPU just before the loop
    and `window_s` just after (`with StallFloor() as floor: run the loop`). `figure` then
    counts the stalls longer than the loop's slack (its period less its median tick: a
    stall that long makes a back-to-back tick miss) and scales their rate to the loop's own
    duration, with its 95 % interval: the misses the machine alone would have caused.
    `busy_helpers` keeps the other CPUs busy meanwhile, as a recording's renderer does.
    """

    def __init__(self, window_s: float = FLOOR_WINDOW_S, busy_helpers: bool = False,
                 clock: Callable[[], float] = time.perf_counter):
        if not window_s > 0 or not math.isfinite(window_s):
            raise InputError(f"the stall floor needs a positive window, got {window_s} s")
        self.window_s, self.busy_helpers, self.clock = window_s, busy_helpers, clock
        self.runs: list[dict] = []
        self.gaps: list[list[float]] = []

    def measure(self) -> StallFloor:
        """One window: call it just before the loop, and again just after."""
        run, gaps = _spin_gaps(self.window_s, FLOOR_SHORTEST_MS * 1e-3, self.clock,
                               self.busy_helpers)
        self.runs.append(run)
        self.gaps.append(gaps)
        return self

    def __enter__(self) -> StallFloor:
        return self.measure()

    def __exit__(self, kind: object, *exc: object) -> None:
        if kind is None:
            self.measure()

    def figure(self, loop: dict, tick_us_median: float, loop_seconds: float | None = None
               ) -> dict:
        """The loop's misses (`loop`: its telemetry) beside the floor over `loop_seconds`,
        the time its ticks took (by default ticks × median tick, which leaves out the
        stalls' own time: pass ticks × mean tick where the mean is known)."""
        if len(self.runs) != 2:
            raise RuntimeError("StallFloor.figure needs the windows before and after the loop")
        slack_ms = max(1e3 / loop["rate_hz"] - tick_us_median * 1e-3, FLOOR_SHORTEST_MS)
        counts = [sum(g > slack_ms * 1e-3 for g in gaps) for gaps in self.gaps]
        measured_s = sum(r["seconds"] for r in self.runs)
        loop_s = loop["ticks"] * tick_us_median * 1e-6 if loop_seconds is None else loop_seconds
        low, high = poisson_interval(sum(counts))
        scale = loop_s / measured_s
        return {
            "misses": loop["deadline_misses"], "ticks": loop["ticks"],
            "loop_seconds": loop_s, "slack_ms": slack_ms,
            "stalls_before": counts[0], "stalls_after": counts[1],
            "window_s": [r["seconds"] for r in self.runs], "cpu": self.runs[0]["cpu"],
            "busy_helpers": self.runs[0]["busy_helpers"],
            "worst_stall_ms": max(r["worst_ms"] for r in self.runs),
            "steal_ms": [r["steal_ms"] for r in self.runs],
            "floor": sum(counts) * scale, "floor_ci95": [low * scale, high * scale],
            "beyond_floor": loop["deadline_misses"] > high * scale,
        }


def floor_line(figure: dict) -> str:
    """The loop's misses beside the machine's floor, in one line."""
    where = "the loop's CPU" if figure["cpu"] is None else f"CPU {figure['cpu']}, the loop's"
    if figure["busy_helpers"]:
        where += ", the others busy"
    low, high = figure["floor_ci95"]
    verdict = "beyond the floor" if figure["beyond_floor"] else "within the floor"
    return (f"  missed deadlines {figure['misses']} of {figure['ticks']}, {verdict}: the "
            f"machine's stall floor over the loop's {figure['loop_seconds']:.1f} s is "
            f"{figure['floor']:.0f} (95 % {low:.0f}-{high:.0f}; stalls over the "
            f"{figure['slack_ms']:.2f} ms slack: {figure['stalls_before']} before, "
            f"{figure['stalls_after']} after, in {figure['window_s'][0]:.0f} s each on "
            f"{where})")


def format_stalls(result: dict) -> str:
    where = f"CPU {result['cpu']} (the loop's)" if result["cpu"] is not None \
        else "any CPU (not pinned)"
    if result["busy_helpers"]:
        where += f", the others ({', '.join(map(str, result['busy_helpers']))}) busy"
    counts = ", ".join(f"> {t} ms: {n}" for t, n in result["stalls"].items())
    steal = "not reported" if result["steal_ms"] is None else f"{result['steal_ms']:.0f} ms"
    return (f"a busy thread on {where} for {result['seconds']:.1f} s: stalls {counts}; "
            f"worst {result['worst_ms']:.2f} ms; steal time {steal}")
