"""What every task strategy of a simulated operator shares: the task brief and a small base.

A strategy is how a person does one task. Its `plan` is a generator (the task's state
machine) that `ReactiveOperator` advances every decision period; it acts only through the
operator (hand target, wrist yaw, trigger) and perceives only through `op.vision` (noisy,
camera-limited snapshots) and `op.touch` (the felt handle force). What it is *told* is the
task's brief (`TaskBase.brief()`: object names and sizes, the goal, a plain copy); hidden
state (block masses, the dragging line) and the simulator are out of its reach.

One policy per task, parameterised by the senses: `touch` says whether the person can feel
the force cue (feedback on) or only see (feedback off, or a joint-copy leader, which renders
nothing). The same decision rules run either way; a sense the person lacks simply gives no
evidence, so what it costs (scale uses, late stops, uneven pressure) comes out of the rules.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any, ClassVar

import numpy as np

from acef.operator.reactive import ReactiveOperator
from acef.operator.skills import Style, square_yaw

SENSES = ("force", "vision")  # "force": touch and sight; "vision": sight only


class Strategy:
    """One task's behaviour; subclasses set `task_name` and write `plan`."""

    task_name: ClassVar[str]

    def __init__(self, task: Any, touch: bool, style: Style):
        self.task = task  # the task's public description: names, sizes, goal
        self.touch = touch
        self.style = style
        self.table_z = 0.0

    def run(self, op: ReactiveOperator) -> Iterator[None]:
        """Look at the table (its seen height, `table_z`), then carry out the plan."""
        self.table_z = op.vision.surface_height(self.task.table_top)
        yield from self.plan(op)

    def plan(self, op: ReactiveOperator) -> Iterator[None]:
        raise NotImplementedError

    @staticmethod
    def seen(op: ReactiveOperator, body: str) -> tuple[np.ndarray, float]:
        """Where `body` seems to be and its grasp yaw; the operator must have seen it."""
        sighting = op.vision.look(body)
        if sighting is None:
            raise RuntimeError(f"the operator never saw '{body}'")
        return sighting.position, square_yaw(sighting.yaw)
