"""Simulated operators per task, one strategy per file, each with or without touch.

    behaviour = behaviour_for(task, "force")   # or "vision": the person's senses
    operator = ReactiveOperator(..., behaviour, rng)
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from acef.errors import InputError
from acef.operator.reactive import Behaviour, ReactiveOperator
from acef.operator.skills import draw_style
from acef.operator.strategies.base import SENSES, Strategy
from acef.operator.strategies.box_dragging import BoxDraggingStrategy
from acef.operator.strategies.box_stacking import BoxStackingStrategy
from acef.operator.strategies.lift import LiftStrategy
from acef.operator.strategies.stack import StackStrategy
from acef.operator.strategies.table_mopping import TableMoppingStrategy
from acef.operator.strategies.wipe import WipeStrategy

STRATEGIES: dict[str, type[Strategy]] = {
    cls.task_name: cls
    for cls in (BoxStackingStrategy, BoxDraggingStrategy, TableMoppingStrategy, WipeStrategy,
                LiftStrategy, StackStrategy)
}


def behaviour_for(task: Any, senses: str) -> Behaviour:
    """The state machine of the task's strategy with `senses`, for a person drawn from the
    operator's rng; the strategy gets the task's brief, never the task itself."""
    if senses not in SENSES:
        raise InputError(f"unknown operator senses '{senses}'; valid: {', '.join(SENSES)}")
    if task.name not in STRATEGIES:
        raise InputError(f"no simulated operator for task '{task.name}'; "
                         f"available: {', '.join(STRATEGIES)}")
    strategy_class = STRATEGIES[task.name]
    brief = task.brief()

    def behaviour(op: ReactiveOperator) -> Iterator[None]:
        strategy = strategy_class(brief, senses == "force", draw_style(op.rng))
        yield from strategy.run(op)

    return behaviour


__all__ = ["SENSES", "STRATEGIES", "Strategy", "behaviour_for"]
