"""How the simulated robot differs from the model its estimator knows, as a real arm does.

A real arm's identified model is a few per cent off in mass, knows nothing of part of its
joint friction, and its torque and velocity readings are noisy. So that every cue figure a
user sees in simulation is the one a real arm would give, the default `ModelError` makes the
simulated plant and the follower's estimator disagree that way: the estimator's model is
`mass_scale` heavier, the plant's joints carry Coulomb friction the estimator does not model,
and the estimator reads the commanded torque and the joint velocity with noise. `EXACT` is the
upper bound (the estimator knows the plant), labelled as such wherever it is reported.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from acef.errors import InputError
from acef.feedback.observer import FRICTION_MIN_NM, FRICTION_SHARE, friction_bound


@dataclass(frozen=True)
class ModelError:
    """`mass_scale`: the estimator's masses and inertias over the plant's. Unmodelled Coulomb
    friction per plant joint: `friction_share` of its torque limit, at least `friction_min`
    N·m (a Panda: 0.8 N·m on its 87 N·m joints, 0.4 on its 12 N·m ones; the observer's
    friction bound defaults to the same figures: the bound is tight). Noise σ on what the
    estimator reads: `torque_noise` N·m, `velocity_noise` rad/s."""

    mass_scale: float = 1.1
    friction_share: float = FRICTION_SHARE
    friction_min: float = FRICTION_MIN_NM
    torque_noise: float = 0.2
    velocity_noise: float = 1e-3

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mass_scale) and self.mass_scale > 0):
            raise InputError(f"model error mass_scale must be positive, got {self.mass_scale}")
        for name in ("friction_share", "friction_min", "torque_noise", "velocity_noise"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"model error {name} must be >= 0, got {value}")

    @property
    def exact(self) -> bool:
        return self == EXACT

    def friction(self, torque_limits: np.ndarray) -> np.ndarray:
        """The plant's unmodelled Coulomb friction per joint (N·m)."""
        return friction_bound(torque_limits, self.friction_share, self.friction_min)

    def label(self) -> str:
        """How a summary names the estimator's model."""
        if self.exact:
            return "exact model (upper bound)"
        return (f"perturbed model: mass x{self.mass_scale:g}, unmodelled friction "
                f"{self.friction_share:.0%} of the torque limit (>= {self.friction_min:g} N·m), "
                f"noise {self.torque_noise:g} N·m / {self.velocity_noise:g} rad/s")

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


EXACT = ModelError(mass_scale=1.0, friction_share=0.0, friction_min=0.0, torque_noise=0.0,
                   velocity_noise=0.0)
