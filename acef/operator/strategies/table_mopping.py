"""The paper's Table Mopping: stroke along a painted line, edge to edge and back, pressing.

With touch the person touches down gently and regulates the felt pressure; by sight it
presses to a visually chosen depth below the seen table.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from acef.operator.reactive import ReactiveOperator
from acef.operator.skills import press_along
from acef.operator.strategies.base import Strategy

VISION_PRESS_M = (0.005, 0.015)  # how deep below the seen table a sight-only operator aims


class TableMoppingStrategy(Strategy):
    task_name = "table_mopping"

    def plan(self, op: ReactiveOperator) -> Iterator[None]:
        line, top = self.task.line, self.task.table_top
        ends = [op.vision.point(np.r_[p, top], "table")[:2] for p in (line.start, line.end)]
        there = np.array([np.r_[ends[0], 0.0], np.r_[ends[1], 0.0]])
        path = np.vstack([there, there[-2::-1]])  # edge to edge and back
        depth = self.table_z - float(op.rng.uniform(*VISION_PRESS_M))
        yield from press_along(op, self.style, self.touch, path, depth)
        op.label = "done"
