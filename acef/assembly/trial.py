"""A task trial: tick a simulated system until the task succeeds, the task ends the episode
(a robosuite termination: `task.failure`), the operator is done, or time runs out; grade it."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from acef.assembly.builder import SimTeleop

SETTLE_S = 0.5  # after the operator stops, the scene settles before it is graded


def run_trial(system: SimTeleop, max_seconds: float, stop_on_success: bool = True,
              check_period: float = 0.05, tick: Callable[[], Any] | None = None
              ) -> dict[str, Any]:
    """Tick until success (if `stop_on_success`), a task failure, the operator is done, or
    `max_seconds`.

    `tick` advances the system by one loop tick (default `system.loop.tick`; a recording
    session passes its own, which records as it ticks).

    Returns the task's metrics plus `success`, `time_s` (simulated), `timed_out`, `failure`
    (what ended a failed episode: the task's cause, "timed out", or "incomplete" when the
    operator stopped short; None on success), the device, the operator's senses, whether
    feedback was on, the operator's notes (what it believed) and the loop's telemetry under
    "loop" (deadline misses, IK ticks without a solution).
    """
    loop, task, follower = system.loop, system.task, system.follower
    step = tick or loop.tick
    if task is None:
        raise ValueError("run_trial needs a system built with a task")
    model, data = follower.model, follower.data
    every = max(1, round(check_period / loop.dt))
    settle = round(SETTLE_S / loop.dt)
    succeeded = False
    ticks = 0
    limit = round(max_seconds / loop.dt)
    while ticks < limit:
        step()
        task.step_metrics(model, data)
        ticks += 1
        if ticks % every:
            continue
        if stop_on_success and task.success(model, data):
            succeeded = True
            break
        if task.failure is not None:
            break
        if system.operator.done:
            for _ in range(settle):
                step()
                task.step_metrics(model, data)
            break
    task.finish(model, data)
    metrics = task.metrics()
    success = succeeded or task.success(model, data)
    timed_out = ticks >= limit and not success
    telemetry = loop.telemetry()
    del telemetry["stages"]
    metrics.update({
        "success": bool(success),
        "timed_out": timed_out,
        "failure": None if success else task.failure or ("timed out" if timed_out
                                                         else "incomplete"),
        "time_s": float(metrics.get("time_s", ticks * loop.dt)),
        "device": system.device,
        "senses": system.senses,
        "feedback": system.feedback.enabled,
        "operator": dict(getattr(system.operator, "notes", {})),
        "loop": telemetry,  # wall-clock figures: these differ from run to run
    })
    return metrics
