"""Helper processes: started clean with headless GL, and off the control loop's CPU."""

from __future__ import annotations

import multiprocessing
import os
import sys

import pytest

from acef.processes import LoopCpu, start_helper

linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="CPU affinity: Linux")


def _report(results: multiprocessing.Queue) -> None:
    results.put((sorted(os.sched_getaffinity(0)), os.environ.get("MUJOCO_GL")))


def _start_reporter(gl: str | None = None) -> tuple[list[int], str | None]:
    ctx = multiprocessing.get_context("spawn")
    results = ctx.Queue()
    process = ctx.Process(target=_report, args=(results,))
    start_helper(process, gl=gl)
    try:
        return results.get(timeout=60)
    finally:
        process.join(10)


def test_a_helper_gets_headless_gl_unless_told_otherwise(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    assert _start_reporter()[1] == "egl"
    assert _start_reporter(gl="glfw")[1] == "glfw"
    assert "MUJOCO_GL" not in os.environ  # the caller's environment is left as it was


@linux_only
def test_while_the_loop_holds_its_cpu_helpers_start_on_the_others():
    allowed = os.sched_getaffinity(0)
    if len(allowed) < 2:
        pytest.skip("one CPU: nothing to split")
    with LoopCpu() as loop:
        assert os.sched_getaffinity(0) == {max(allowed)}
        helper_cpus, _ = _start_reporter()
        assert set(helper_cpus) == allowed - {max(allowed)}
        assert os.sched_getaffinity(0) == {max(allowed)}  # the loop's thread is back on its CPU
        with LoopCpu():  # a second loop in the process changes nothing
            assert os.sched_getaffinity(0) == {max(allowed)}
        assert LoopCpu.held is loop
    assert os.sched_getaffinity(0) == allowed
    assert set(_start_reporter()[0]) == allowed  # no loop held: helpers may use every CPU
