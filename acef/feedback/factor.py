"""The paper's force-feedback factor and its velocity regulation.

factor = sqrt(α·|Δee|² / (1 + h(v))), with v the follower's Cartesian speed. The paper's
formula uses h(v) = v² and its ablation swaps in |v|, exp(v) and tanh(v). The paper leaves v's
unit open; we use v / v_ref (v_ref in m/s), so that "fast" means fast for a hand, and α in
1/m², so that factor = 1 at rest when |Δee| = 1/√α.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from acef.errors import InputError

VELOCITY_TERMS: dict[str, Callable[[float], float]] = {
    "v2": lambda v: v * v,
    "abs": abs,
    "exp": lambda v: math.exp(min(v, 50.0)),
    "tanh": math.tanh,
}


def velocity_term(name: str) -> Callable[[float], float]:
    try:
        return VELOCITY_TERMS[name]
    except KeyError:
        raise InputError(
            f"unknown velocity term '{name}'; valid terms: {', '.join(VELOCITY_TERMS)}"
        ) from None


def feedback_factor(
    deviation_norm: float, speed: float, alpha: float, v_ref: float, term: Callable[[float], float]
) -> float:
    """sqrt(α·|Δee|² / (1 + h(|v| / v_ref)))."""
    return math.sqrt(alpha * deviation_norm * deviation_norm / (1.0 + term(speed / v_ref)))
