"""Simulated tasks: robosuite's Lift, Stack and Wipe, the paper's Box Stacking, Box Dragging
and Table Mopping, the practice arena and a dexterous can lift, behind one small `Task` interface.

    task = make_task("box_stacking")
    scene = build_scene(spec); task.build(scene, rng)
    follower = SimFollower(spec, scene=scene); task.reset(follower.model, follower.data, rng)
    ... every physics step: follower.step(...); task.step_metrics(follower.model, follower.data)
    task.success(model, data), task.metrics(), task.contact_force(model, data)
"""

from __future__ import annotations

from collections.abc import Callable

from acef.errors import InputError
from acef.sim.tasks.base import Task, TaskBase
from acef.sim.tasks.box_dragging import BoxDragging
from acef.sim.tasks.box_stacking import BoxStacking
from acef.sim.tasks.can_lift import CanLift
from acef.sim.tasks.lift import Lift
from acef.sim.tasks.practice import Practice
from acef.sim.tasks.stack import Stack
from acef.sim.tasks.table_mopping import TableMopping
from acef.sim.tasks.wipe import Wipe

TASKS: dict[str, Callable[..., TaskBase]] = {
    "lift": Lift,
    "stack": Stack,
    "wipe": Wipe,
    "box_stacking": BoxStacking,
    "box_dragging": BoxDragging,
    "table_mopping": TableMopping,
    "practice": Practice,
    "can_lift": CanLift,
}


def make_task(name: str, **kwargs: object) -> TaskBase:
    """A task by name, with its keyword parameters (e.g. direction="forward_backward")."""
    if name not in TASKS:
        raise InputError(f"unknown task '{name}'; valid tasks: {', '.join(TASKS)}")
    return TASKS[name](**kwargs)


__all__ = [
    "TASKS",
    "BoxDragging",
    "BoxStacking",
    "CanLift",
    "Lift",
    "Practice",
    "Stack",
    "TableMopping",
    "Task",
    "TaskBase",
    "Wipe",
    "make_task",
]
