"""The paper's Box Stacking: four blocks of unknown weight, stacked heaviest to lightest.

One rule, whatever the senses: sort the blocks by insertion, and for each comparison trust
what is known when it settles the question, else weigh the pair on the balance. With touch
the person first lifts each block and judges its weight from the downward felt force (Weber
noise, and a floor below which a hand feels nothing); a pair whose judged weights differ by
more than `DOUBT_Z` times their combined uncertainty is settled by feel. Without touch
nothing is known, so every comparison is a weighing, and how many depends on the blocks'
order (3 to 6 for four blocks): the number of scale uses is an outcome, not a constant.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from acef.operator.reactive import ReactiveOperator
from acef.operator.skills import UP, grasp, release, settle_felt, travel
from acef.operator.strategies.base import Strategy

WEIGH_HOLD_S = 1.0  # holding a lifted block still before judging its weight
FELT_FLOOR_N = 0.05  # the smallest force difference a hand can feel at all
DOUBT_Z = 2.0  # judged weights closer than this many combined sds go to the balance


class BoxStackingStrategy(Strategy):
    task_name = "box_stacking"

    def plan(self, op: ReactiveOperator) -> Iterator[None]:
        self.op = op
        self.half = float(self.task.half)
        self.spots = {b: self.seen(op, b) for b in self.task.blocks}
        self.on_pan: dict[int, str | None] = {0: None, 1: None}
        self.weighed: dict[frozenset[str], str] = {}
        felt = (yield from self._feel_weights()) if self.touch else {}
        order = yield from self._insertion_sort(felt)
        op.notes["order"] = list(order)
        op.notes["weighings"] = len(self.weighed)
        yield from self._stack(order)
        yield from op.go(op.aim() + UP * 0.1, self.style.speed, label="done")

    # --- what is known ------------------------------------------------------------------------

    def _feel_weights(self) -> Iterator[None]:
        """Lift each block, hold it, judge its weight; returns block → (felt N, sd N)."""
        op, st = self.op, self.style
        felt: dict[str, tuple[float, float]] = {}
        for block in self.task.blocks:
            position, yaw = self.spots[block]
            yield from travel(op, st, position + UP * (self.half + st.hover), yaw)
            tare = (yield from settle_felt(op))[2]
            yield from self._pick(block)
            op.label = "weigh"
            held = (yield from settle_felt(op, WEIGH_HOLD_S))[2]
            weight = op.touch.judge(max(tare - held, 0.0))
            felt[block] = (weight, op.touch.weber * weight + FELT_FLOOR_N)
            yield from self._put(position)
        op.notes["felt_weights_N"] = {b: round(w, 4) for b, (w, _) in felt.items()}
        op.notes["felt_order"] = sorted(felt, key=lambda b: -felt[b][0])
        return felt

    def _heavier(self, a: str, b: str, felt: dict[str, tuple[float, float]]) -> Iterator[None]:
        """Whether `a` is heavier than `b`: by feel when it settles it, else on the balance."""
        if a in felt and b in felt:
            (wa, sa), (wb, sb) = felt[a], felt[b]
            if abs(wa - wb) > DOUBT_Z * float(np.hypot(sa, sb)):
                return wa > wb
        pair = frozenset((a, b))
        if pair not in self.weighed:
            self.weighed[pair] = yield from self._weigh(a, b)
        return self.weighed[pair] == a

    def _insertion_sort(self, felt: dict[str, tuple[float, float]]) -> Iterator[None]:
        """Heaviest first; blocks start in the order felt (or as listed, when nothing is)."""
        start = sorted(self.task.blocks, key=lambda b: -felt[b][0] if b in felt else 0.0)
        order: list[str] = []
        for block in start:
            i = len(order)
            while i > 0 and (yield from self._heavier(block, order[i - 1], felt)):
                i -= 1
            order.insert(i, block)
        return order

    # --- moves -----------------------------------------------------------------------------

    def _pick(self, block: str) -> Iterator[None]:
        return grasp(self.op, self.style, self.touch, block, self.table_z, self.half)

    def _put(self, centre: np.ndarray) -> Iterator[None]:
        return release(self.op, self.style, self.touch, centre, self.half)

    def _move_to_pan(self, block: str, pan: int) -> Iterator[None]:
        yield from self._pick(block)
        scale = self.task.scale
        top = self.op.vision.geom_position(scale.pan_names[pan]) + UP * scale.pan_half_thickness
        yield from self._put(top + UP * self.half)
        self.on_pan[pan] = block

    def _clear_pan(self, pan: int) -> Iterator[None]:
        """Put the block on `pan` back where it was found."""
        block = self.on_pan[pan]
        if block is not None:
            self.on_pan[pan] = None
            yield from self._pick(block)
            yield from self._put(self.spots[block][0])

    def _weigh(self, a: str, b: str) -> Iterator[None]:
        """Both on the pans (keeping one already there), wait for the beam, read the tilt;
        returns the heavier."""
        op = self.op
        missing = [x for x in (a, b) if x not in self.on_pan.values()]
        free = [p for p, x in self.on_pan.items() if x not in (a, b)]
        for pan in free:  # first clear, then load: no other pair ever rests on the scale
            yield from self._clear_pan(pan)
        for block, pan in zip(missing, free, strict=False):
            yield from self._move_to_pan(block, pan)
        op.label = "read scale"
        yield from op.go(op.aim() + UP * 0.05, self.style.speed)
        yield from op.wait(1.0)
        tilt = op.vision.read_sensor(f"{self.task.scale.prefix}_tilt")
        near, far = self.on_pan[0], self.on_pan[1]
        return far if tilt is not None and tilt > 0 else near

    def _stack(self, order: list[str]) -> Iterator[None]:
        """The heaviest back on its spot (if it is on a pan), the rest onto it in order."""
        base = self.spots[order[0]][0]
        if order[0] in self.on_pan.values():
            pan = next(p for p, x in self.on_pan.items() if x == order[0])
            yield from self._clear_pan(pan)
        for level, block in enumerate(order[1:], start=1):
            for pan, x in self.on_pan.items():
                if x == block:
                    self.on_pan[pan] = None
            yield from self._pick(block)
            yield from self._put(base + UP * (2 * self.half * level))
