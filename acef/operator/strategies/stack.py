"""robosuite's Stack: put cube A on cube B.

With touch the person feels the lower cube to know when to let go; by sight it releases at
the seen height.
"""

from __future__ import annotations

from collections.abc import Iterator

from acef.operator.reactive import ReactiveOperator
from acef.operator.skills import UP, grasp, release
from acef.operator.strategies.base import Strategy


class StackStrategy(Strategy):
    task_name = "stack"

    def plan(self, op: ReactiveOperator) -> Iterator[None]:
        st = self.style
        a, b = self.task.half["cubeA"], self.task.half["cubeB"]
        yield from grasp(op, st, self.touch, "cubeA", self.table_z, a)
        target, _ = self.seen(op, "cubeB")
        yield from release(op, st, self.touch, target + UP * (b + a), a)
        yield from op.wait(0.5)
