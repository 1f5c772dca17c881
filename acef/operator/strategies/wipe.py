"""robosuite's Wipe: fingers closed, press along the seen markers until none is left (five
passes at most).

With touch the person regulates the felt pressure; by sight it presses to a chosen depth, and
deeper on each pass where it sees dirt left.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from acef.operator.reactive import ReactiveOperator
from acef.operator.skills import press_along
from acef.operator.strategies.base import Strategy
from acef.operator.strategies.table_mopping import VISION_PRESS_M

PASSES = 5  # a person keeps going while dirt is left, within reason
DEEPER_M = 0.004  # dirt was left: press this much harder on the next pass


class WipeStrategy(Strategy):
    task_name = "wipe"

    def plan(self, op: ReactiveOperator) -> Iterator[None]:
        yield from op.squeeze(1.0)  # fingers together: open, only one fingertip would wipe
        depth = self.table_z - float(op.rng.uniform(*VISION_PRESS_M))
        for attempt in range(PASSES):
            dirt = [op.vision.geom_position(f"marker{i}") for i in range(self.task.num_markers)]
            left = np.array([p for p in dirt if p is not None])
            if not len(left):
                break
            yield from press_along(op, self.style, self.touch, left, depth)
            depth -= DEEPER_M
            op.notes["passes"] = attempt + 1
        op.label = "done"
