"""The paper's Box Stacking: four blocks of unknown weight, stacked heaviest to lightest.

With touch the person lifts each block and reads its weight from the downward felt force,
turning to the balance only for neighbours it cannot tell apart; by sight it must sort the
blocks on the balance (the heavier of two pans, read from the tilt) and stacks by sight.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from acef.operator.reactive import ReactiveOperator
from acef.operator.skills import UP, grasp, release, settle_felt
from acef.operator.strategies.base import Strategy

WEIGH_HOLD_S = 1.0  # holding a lifted block still before judging its weight
WEIGHT_DOUBT = 0.25  # judged weights closer than this (relative) send a pair to the balance
FELT_THRESHOLD_N = 0.05  # ... as do pairs closer than a hand can feel at all


class BoxStackingStrategy(Strategy):
    task_name = "box_stacking"

    def plan(self, op: ReactiveOperator) -> Iterator[None]:
        self.op = op
        self.half = float(self.task.half)
        self.spots = {b: self.seen(op, b) for b in self.task.blocks}
        self.on_pan: dict[int, str | None] = {0: None, 1: None}
        if self.touch:
            order = yield from self._order_by_feel()
            yield from self._stack(order)
        else:
            yield from self._sort_on_balance_and_stack()
        yield from op.go(op.aim() + UP * 0.1, self.style.speed, label="done")

    # --- moves -----------------------------------------------------------------------------

    def _pick(self, block: str) -> Iterator[None]:
        return grasp(self.op, self.style, self.touch, block, self.table_z, self.half)

    def _put(self, centre: np.ndarray) -> Iterator[None]:
        return release(self.op, self.style, self.touch, centre, self.half)

    def _to_pan(self, block: str, pan: int) -> Iterator[None]:
        yield from self._pick(block)
        scale = self.task.scale
        top = self.op.vision.geom_position(scale.pan_names[pan]) + UP * scale.pan_half_thickness
        yield from self._put(top + UP * self.half)
        self.on_pan[pan] = block

    def _off_pan(self, pan: int, centre: np.ndarray) -> Iterator[None]:
        block = self.on_pan[pan]
        self.on_pan[pan] = None
        yield from self._pick(block)
        yield from self._put(centre)

    def _compare(self) -> Iterator[None]:
        """Both pans loaded: wait for the beam, read the tilt; returns (heavier, lighter)."""
        op = self.op
        op.label = "read scale"
        yield from op.go(op.aim() + UP * 0.05, self.style.speed)
        yield from op.wait(1.0)
        tilt = op.vision.read_sensor(f"{self.task.scale.prefix}_tilt")
        near, far = self.on_pan[0], self.on_pan[1]
        return (far, near) if tilt is not None and tilt > 0 else (near, far)

    def _level(self, base: np.ndarray, level: int) -> np.ndarray:
        return base + UP * (2 * self.half * level)

    # --- with touch: weigh by feel, check doubtful neighbours on the balance ---------------

    def _order_by_feel(self) -> Iterator[None]:
        op, st = self.op, self.style
        weights: dict[str, float] = {}
        for block in self.task.blocks:
            position, yaw = self.spots[block]
            yield from op.go(position + UP * (self.half + st.hover), st.speed, yaw=yaw,
                             label="approach")
            tare = (yield from settle_felt(op))[2]
            yield from self._pick(block)
            op.label = "weigh"
            held = (yield from settle_felt(op, WEIGH_HOLD_S))[2]
            weights[block] = op.touch.judge(max(tare - held, 0.0))
            yield from self._put(position)
        order = sorted(self.task.blocks, key=lambda b: -weights[b])
        op.notes["felt_weights_N"] = {b: round(w, 4) for b, w in weights.items()}
        op.notes["felt_order"] = list(order)
        for i in range(len(order) - 1):  # one pass of balance checks on doubtful neighbours
            a, b = order[i], order[i + 1]
            if weights[a] - weights[b] < max(WEIGHT_DOUBT * weights[a], FELT_THRESHOLD_N):
                yield from self._to_pan(a, 0)
                yield from self._to_pan(b, 1)
                heavy, light = yield from self._compare()
                yield from self._off_pan(0, self.spots[a][0])
                yield from self._off_pan(1, self.spots[b][0])
                order[i], order[i + 1] = heavy, light
        op.notes["order"] = list(order)
        return order

    def _stack(self, order: list[str]) -> Iterator[None]:
        base = self.spots[order[0]][0]
        for level, block in enumerate(order[1:], start=1):
            yield from self._pick(block)
            yield from self._put(self._level(base, level))

    # --- by sight: find the heaviest of the rest on the balance, stack it, repeat ---------

    def _sort_on_balance_and_stack(self) -> Iterator[None]:
        order: list[str] = []
        candidates = list(self.task.blocks)
        tower: np.ndarray | None = None
        on_pan = self.on_pan
        while candidates:
            if len(candidates) == 1:
                heavy = candidates[0]
            else:
                queue = [b for b in candidates if b not in on_pan.values()]
                for pan in (0, 1):
                    if on_pan[pan] is None:
                        yield from self._to_pan(queue.pop(0), pan)
                heavy, light = yield from self._compare()
                while queue:
                    pan = 0 if on_pan[0] == light else 1
                    yield from self._off_pan(pan, self.spots[light][0])
                    yield from self._to_pan(queue.pop(0), pan)
                    heavy, light = yield from self._compare()
            if tower is None:
                tower = self.spots[heavy][0].copy()
            spot = self._level(tower, len(order))
            pan = next((p for p, b in on_pan.items() if b == heavy), None)
            if pan is not None:
                yield from self._off_pan(pan, spot)
            else:
                yield from self._pick(heavy)
                yield from self._put(spot)
            order.append(heavy)
            candidates.remove(heavy)
        self.op.notes["order"] = order
