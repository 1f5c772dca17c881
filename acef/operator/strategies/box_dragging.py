"""The paper's Box Dragging: pull the block by its handle until it meets the hidden ridge.

With touch the person stops when the felt resistance rises; by sight it stops when it sees
the block stall, and with the lights off drags blind to a guess of the far half.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from acef.operator.reactive import ReactiveOperator
from acef.operator.skills import CONTACT_CONFIRM, UP, feel_down, look_down
from acef.operator.strategies.base import Strategy

DRAG_SPEED = 0.08  # dragging speed (robot m/s)
DIRECTION = np.array([0.0, -1.0, 0.0])  # towards the far side of the table, where the line is
RESISTANCE_RISE_N = 0.4  # felt rise of the dragging resistance read as "it is stuck"
RESISTANCE_WINDOW = 50  # decisions: the steady pull felt over the previous half second
STALL_WINDOW = 20  # decisions (0.2 s) between the looks compared
STALL_RATIO = 0.3  # seen block speed below this share of the hand's reads as a stall


class BoxDraggingStrategy(Strategy):
    task_name = "box_dragging"

    def plan(self, op: ReactiveOperator) -> Iterator[None]:
        st, task = self.style, self.task
        position, _ = self.seen(op, "drag_block")
        handle_top = float(task.half[2] + 2 * task.handle_half[2])
        handle = position + UP * (task.half[2] + task.handle_half[2])
        above = np.r_[handle[:2], position[2] + handle_top + st.hover]
        yield from op.go(above, st.speed, yaw=0.0, label="approach")
        if self.touch:  # the fingertips meet the block's top around the handle
            contact = yield from feel_down(op, st, float(position[2]))
            if contact is not None:
                yield from op.go(np.r_[handle[:2], contact + st.back_off], st.careful,
                                 label="back off")
        else:
            yield from look_down(op, st, float(handle[2]))
        yield from op.squeeze(1.0, 0.4)
        if not self.touch and not op.vision.lit:  # blind and numb: drag to a guess
            guess = op.aim().copy()
            guess[1] = float(position[1]) - 0.35
            yield from op.go(guess, DRAG_SPEED, label="drag blind")
        else:
            op.label = "drag"
            op.reach(op.aim() + DIRECTION * 0.7, DRAG_SPEED, linear=True)
            yield from op.wait(1.0)  # the pull builds up and the block gets going
            if self.touch:
                yield from self._until_resistance(op)
                yield from op.wait(st.haptic_reaction)
            else:
                yield from self._until_stall(op)
                yield from op.wait(st.visual_reaction)
            op.stop()
        op.label = "release"
        yield from op.squeeze(0.0, 0.3)
        yield from op.go(op.aim() + UP * 0.1, st.speed, label="done")

    @staticmethod
    def _until_resistance(op: ReactiveOperator) -> Iterator[None]:
        """Drag on until the felt pull rises above its steady level of the last half second."""
        resistance: list[float] = []
        rising = 0
        while op.moving():
            yield
            resistance.append(float(op.touch.felt @ -DIRECTION))
            if len(resistance) < 2 * RESISTANCE_WINDOW:
                continue
            baseline = float(np.median(resistance[-2 * RESISTANCE_WINDOW:-RESISTANCE_WINDOW]))
            rising = rising + 1 if resistance[-1] - baseline > RESISTANCE_RISE_N else 0
            if rising >= CONTACT_CONFIRM:
                return

    @staticmethod
    def _until_stall(op: ReactiveOperator) -> Iterator[None]:
        """Drag on until the block is seen to move much less than the hand."""
        seen = [op.vision.look("drag_block").position]
        hand = [op.aim()]
        while op.moving():
            yield
            seen.append(op.vision.look("drag_block").position)
            hand.append(op.aim())
            if len(seen) > STALL_WINDOW:
                block_step = float((seen[-1] - seen[-STALL_WINDOW]) @ DIRECTION)
                hand_step = float((hand[-1] - hand[-STALL_WINDOW]) @ DIRECTION)
                if hand_step > 0.005 and block_step < STALL_RATIO * hand_step:
                    return
