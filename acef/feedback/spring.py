"""Virtual force feedback: the follower's tracking error rendered as a spring on the leader.

Δee = EE target − follower EE. Mapped back through the workspace map it offsets a virtual
target from the leader's tip (virtual target = tip − s·Δee_leader), and the leader is pulled
towards it by a spring whose stiffness and damping grow with the feedback factor:

    F = K(f)·(x_virtual − x_tip) − D(f)·ẋ_tip,   K(f) = K·min(f, 1),   D(f) = D·min(f, 1)

A spring towards the follower, not a raw wrench, so impulses do not become torque spikes; and
a factor that is small for the lags of fast free motion and large in contact (where the
follower stops), so free motion feels free and contact feels firm.

The defaults come from the cue study (`acef bench feedback --study`, README "Force
feedback"): α = 10⁶ m⁻² makes the factor reach 1 at 1 mm of error at rest, so the cue is
linear in the error almost from the first touch instead of growing with its square (the old
α = 10⁴ needed 1 cm: ~100 ms of onset); v_ref = 2 mm/s then keeps fast free motion as light
as before; D = 8 N·s/m keeps the passivity observer positive through press-and-release
cycles. The speed is the follower's instantaneous speed, as in the paper: the optional
decaying peak detector (`speed_hold_s` > 0) softens turning points of a fast back-and-forth
but holds the approach speed into the contact, delaying the cue by about as long.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acef.errors import InputError
from acef.feedback.factor import feedback_factor, velocity_term
from acef.retarget.workspace import WorkspaceMap

CUE_MODES = ("observer", "paper")


@dataclass(frozen=True)
class FeedbackConfig:
    """Parameters of the force cue. Stiffness in N/m and damping in N·s/m at the leader tip.

    `mode`: "observer" renders the follower's contact-force estimate (`acef.feedback.contact`:
    `deadband` N of contact, the cap reached at `contact_limit` N, None: the robot's; a damper
    of up to `contact_damping` N·s/m, engaged as the cue is, for passivity); "paper" renders
    the tracking error through the paper's factor and this spring (`alpha`, `v_ref`,
    `velocity_term`, `offset_scale`, `stiffness`, `damping`, `speed_hold_s`). `max_force`
    caps both.
    """

    enabled: bool = True
    velocity_term: str = "v2"
    alpha: float = 1.0 / 0.001**2
    v_ref: float = 0.002
    offset_scale: float = 1.0
    stiffness: float = 150.0
    damping: float = 8.0
    max_force: float = 4.0
    speed_hold_s: float = 0.0
    mode: str = "observer"
    deadband: float = 1.5
    contact_limit: float | None = None
    contact_damping: float = 60.0

    def __post_init__(self) -> None:
        velocity_term(self.velocity_term)
        if self.mode not in CUE_MODES:
            raise InputError(f"unknown cue mode '{self.mode}'; valid modes: {', '.join(CUE_MODES)}")
        limit = self.contact_limit
        if limit is not None and not (math.isfinite(limit) and limit > 0):
            raise InputError(f"feedback contact_limit must be a positive force (N), got {limit}")
        for name in ("deadband", "contact_damping"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"feedback {name} must be >= 0, got {value}")
        for name in ("alpha", "v_ref", "stiffness", "max_force"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"feedback {name} must be a positive number, got {value}")
        if not (math.isfinite(self.speed_hold_s) and self.speed_hold_s >= 0):
            raise InputError(f"feedback speed_hold_s must be >= 0, got {self.speed_hold_s}")


@dataclass
class FeedbackState:
    """What one tick of the feedback computed (kept for telemetry and recording)."""

    delta_ee: np.ndarray
    factor: float
    virtual_target: np.ndarray
    force: np.ndarray


class VirtualSpring:
    def __init__(self, config: FeedbackConfig, workspace: WorkspaceMap):
        self.config = config
        self.workspace = workspace
        self._term = velocity_term(config.velocity_term)
        zero = np.zeros(3)
        self.state = FeedbackState(zero.copy(), 0.0, zero.copy(), zero.copy())
        self.held_speed = 0.0

    def update(
        self,
        ee_target: np.ndarray,
        ee_current: np.ndarray,
        ee_velocity: np.ndarray,
        tip: np.ndarray,
        tip_velocity: np.ndarray,
        dt: float,
        contact: np.ndarray | None = None,
    ) -> FeedbackState:
        """One tick: follower error and speed (robot frame) → force at the leader tip (the
        paper's cue: the contact estimate is not used)."""
        c = self.config
        delta = ee_target - ee_current
        speed = math.sqrt(ee_velocity.dot(ee_velocity))
        decay = math.exp(-dt / c.speed_hold_s) if c.speed_hold_s > 0 else 0.0
        self.held_speed = max(speed, self.held_speed * decay)
        factor = feedback_factor(
            math.sqrt(delta.dot(delta)), self.held_speed, c.alpha, c.v_ref, self._term
        )
        virtual = tip - c.offset_scale * self.workspace.vector_to_leader(delta)
        engage = min(factor, 1.0)
        force = c.stiffness * engage * (virtual - tip) - c.damping * engage * tip_velocity
        norm = math.sqrt(force.dot(force))
        if norm > c.max_force:
            force *= c.max_force / norm
        if not c.enabled:
            force = np.zeros(3)
        self.state = FeedbackState(delta, factor, virtual, force)
        return self.state
