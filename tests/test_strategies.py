"""Simulated operators: they act only through the leader, and their strategies do what the
paper's users did (feel a block's weight, feel a stall, weigh on the balance when numb)."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from acef.feedback.spring import FeedbackConfig
from acef.operator.strategies import SENSES, behaviour_for
from acef.sim.builder import TaskOperator, build_sim_teleop
from acef.sim.follower import SimFollower
from acef.sim.tasks import make_task
from acef.sim.trial import run_trial

logging.getLogger("acef.teleop").setLevel(logging.ERROR)  # missed deadlines are not at issue


def _system(task: str, senses: str, **kwargs):
    return build_sim_teleop("panda", TaskOperator(senses), task, **kwargs)


def _tick_until(system, done, max_seconds: float) -> None:
    model, data = system.follower.model, system.follower.data
    for _ in range(round(max_seconds / system.loop.dt)):
        system.loop.tick()
        system.task.step_metrics(model, data)
        if done():
            return
    raise AssertionError("condition not reached in time")


def _reachable_objects(obj, depth: int = 0, seen: set | None = None):
    """Everything an object's attributes lead to (a few levels), to see what it holds."""
    seen = set() if seen is None else seen
    if id(obj) in seen or depth > 4:
        return
    seen.add(id(obj))
    yield obj
    for value in getattr(obj, "__dict__", {}).values():
        items = value.values() if isinstance(value, dict) else (
            value if isinstance(value, list | tuple) else [value])
        for item in items:
            yield from _reachable_objects(item, depth + 1, seen)


@pytest.mark.parametrize("strategy", SENSES)
def test_operator_acts_only_through_the_leader(strategy, monkeypatch):
    """The operator holds no follower, and the follower is stepped once per loop tick only."""
    system = _system("lift", strategy, seed=3)
    assert not any(isinstance(o, SimFollower) for o in _reachable_objects(system.operator))
    calls = {"step": 0, "grip": 0}
    step, grip = system.follower.step, system.follower.set_gripper

    def counted_step(*args, **kwargs):
        calls["step"] += 1
        return step(*args, **kwargs)

    def counted_grip(*args, **kwargs):
        calls["grip"] += 1
        return grip(*args, **kwargs)

    monkeypatch.setattr(system.follower, "step", counted_step)
    monkeypatch.setattr(system.follower, "set_gripper", counted_grip)
    ticks = 0
    original = system.loop.tick

    def tick():
        nonlocal ticks
        ticks += 1
        return original()

    monkeypatch.setattr(system.loop, "tick", tick)
    result = run_trial(system, 8.0)
    assert calls == {"step": ticks, "grip": ticks}
    assert np.all(system.follower.data.xfrc_applied == 0.0)
    assert result["success"], result


def test_unknown_strategy_and_task_are_refused():
    with pytest.raises(ValueError, match="valid: force, vision"):
        _system("lift", "telepathy")
    with pytest.raises(ValueError, match="no simulated operator"):
        behaviour_for(make_task("practice"), "force")


def test_vision_hides_the_obstacle_and_sees_nothing_in_the_dark():
    lit = _system("box_dragging", "vision", seed=1)
    dark = _system("box_dragging", "force", seed=1, lights_on=False)
    assert not lit.operator.vision.visible("drag_obstacle")
    assert lit.operator.vision.visible("drag_block")
    assert not dark.operator.vision.visible("drag_block")
    assert dark.operator.vision.tcp() is None
    remembered = dark.operator.vision.look("drag_block")  # seen before the lights went out
    true = dark.task.block_position(dark.follower.model, dark.follower.data) - dark.follower.base
    assert np.linalg.norm(remembered.position - true) < 0.03


def test_force_strategy_orders_blocks_by_feel_without_the_scale():
    """Lift, feel, put back: the order felt is the true one, before any use of the balance.
    (Seed 5: the person of seed 3 misjudges its two heaviest blocks by -2 and +2 sigma of
    Weber noise, which the cue before the cue study survived by 3 mN; over seeds 0-7 the
    felt orders under both cues are the same but for that one.)"""
    system = _system("box_stacking", "force", seed=5)
    _tick_until(system, lambda: "felt_order" in system.operator.notes, 60.0)
    assert system.operator.notes["felt_order"] == system.task.order()
    assert system.task.metrics()["scale_uses"] == 0


def test_vision_strategy_weighs_on_the_scale():
    system = _system("box_stacking", "vision", feedback=FeedbackConfig(enabled=False), seed=1)
    _tick_until(system, lambda: system.task.metrics()["scale_uses"] >= 1, 40.0)


def test_force_strategy_stops_dragging_before_the_line_in_the_dark():
    system = _system("box_dragging", "force", seed=1, lights_on=False)
    result = run_trial(system, 25.0)
    assert result["success"], result
    assert -0.05 <= result["stop_distance_m"] <= 0.002
    assert result["released"]


def test_trials_are_reproducible():
    def once() -> dict:
        system = _system("box_dragging", "vision", feedback=FeedbackConfig(enabled=False), seed=2)
        result = run_trial(system, 25.0)
        del result["loop"]  # wall-clock figures
        return result

    assert once() == once()


def test_mopping_feedback_presses_lighter_but_its_touchdown_peaks():
    """What the simulation shows on a seeded instance, against the paper's direction in part.

    With the cue the operator keeps a lighter, regulated pressure (lower mean normal force, as
    in the paper), but its touchdown overshoot — felt only after contact, plus a reaction
    time — sets the maximum, so its max/avg ratio comes out *higher* than the sight-only
    operator's, who presses deeper on average. The paper reports a lower ratio with ACE-F.
    """
    def mop(strategy: str, feedback: bool) -> dict:
        system = _system("table_mopping", strategy, feedback=FeedbackConfig(enabled=feedback),
                         seed=0)
        return run_trial(system, 30.0, stop_on_success=False)

    felt, seen = mop("force", True), mop("vision", False)
    assert felt["success"] and seen["success"]
    assert felt["force"]["mean_N"] < seen["force"]["mean_N"]
    assert felt["force"]["max_over_mean"] > seen["force"]["max_over_mean"]
