"""The paper's Box Dragging: pull the block by its handle until it meets the hidden ridge.

One rule, whatever the senses: drag on until some sense says the block is stuck, then let
go. Touch says so when the felt pull rises above its steady level; sight says so when the
block is seen to move much less than the hand (only while the lights are on: the paper's
blind condition turns them off for the latter half). With no sense left that could tell,
the person stops where they guess the obstacle to be (the middle of the far half).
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
GUESS_TRAVEL = 0.35  # with no sense to tell, how far the person drags (m, robot frame)


class Resistance:
    """Touch: the felt pull along the drag rises above its level of half a second before."""

    def __init__(self) -> None:
        self.pull: list[float] = []
        self.rising = 0

    def stuck(self, op: ReactiveOperator) -> bool:
        self.pull.append(float(op.touch.felt @ -DIRECTION))
        if len(self.pull) < 2 * RESISTANCE_WINDOW:
            return False
        baseline = float(np.median(self.pull[-2 * RESISTANCE_WINDOW:-RESISTANCE_WINDOW]))
        self.rising = self.rising + 1 if self.pull[-1] - baseline > RESISTANCE_RISE_N else 0
        return self.rising >= CONTACT_CONFIRM


class Stall:
    """Sight: over `STALL_WINDOW` fresh looks the block moved much less than the hand."""

    def __init__(self) -> None:
        self.looks: list[tuple[np.ndarray, np.ndarray]] = []

    def stuck(self, op: ReactiveOperator) -> bool:
        if not op.vision.sees("drag_block"):
            self.looks.clear()  # nothing fresh to compare (the lights are off)
            return False
        self.looks.append((op.vision.look("drag_block").position, op.aim()))
        if len(self.looks) <= STALL_WINDOW:
            return False
        (block0, hand0), (block1, hand1) = self.looks[-STALL_WINDOW], self.looks[-1]
        hand_step = float((hand1 - hand0) @ DIRECTION)
        return hand_step > 0.005 and float((block1 - block0) @ DIRECTION) < STALL_RATIO * hand_step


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
        op.label = "drag"
        guess = float(op.aim() @ DIRECTION) + GUESS_TRAVEL
        op.reach(op.aim() + DIRECTION * 0.7, DRAG_SPEED, linear=True)
        yield from op.wait(1.0)  # the pull builds up and the block gets going
        resistance, stall = Resistance(), Stall()
        while op.moving():
            yield
            if self.touch and resistance.stuck(op):
                op.notes["stopped_by"] = "touch"
                yield from op.wait(st.haptic_reaction)
                break
            if stall.stuck(op):
                op.notes["stopped_by"] = "sight"
                yield from op.wait(st.visual_reaction)
                break
            if not (self.touch or op.vision.lit) and float(op.aim() @ DIRECTION) >= guess:
                op.notes["stopped_by"] = "guess"
                break
        op.stop()
        op.label = "release"
        yield from op.squeeze(0.0, 0.3)
        yield from op.go(op.aim() + UP * 0.1, st.speed, label="done")
