"""robosuite's Lift: grasp the cube and raise it.

With touch the person feels the fingertips meet the table to know when to close; by sight it
goes to the seen height and hesitates.
"""

from __future__ import annotations

from collections.abc import Iterator

from acef.operator.reactive import ReactiveOperator
from acef.operator.skills import UP, grasp
from acef.operator.strategies.base import Strategy


class LiftStrategy(Strategy):
    task_name = "lift"

    def plan(self, op: ReactiveOperator) -> Iterator[None]:
        st = self.style
        yield from grasp(op, st, self.touch, "cube", self.table_z, float(self.task.half[2]))
        yield from op.go(op.aim() + UP * 0.08, st.speed, label="lift")
        yield from op.wait(0.5)
