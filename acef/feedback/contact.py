"""Observer-mode force cue: the estimated contact force, scaled onto what the leader renders.

The follower's estimate of the force the world exerts on it (`acef.feedback.observer`, or the
vendor's own estimate on a real arm) is rendered on the operator's hand in its own direction,
mapped from the follower's contact envelope onto the leader's: zero inside a dead band that
swallows the estimate's model error (unmodelled friction, a wrong mass), then linear up to
the cap, reached at the follower's contact limit (where a real arm's collision reflex stops
it), so 40 N and 185 N no longer feel alike at a 160 N cap:

    |F_leader| = cap·(|F| − deadband) / (limit − deadband),  at most cap

Linear because a steeper map at light touch (a logarithmic one was tried) raised the loop's
gain at contact until the follower bounced on the table. A damper on the handle, engaged in
proportion to the cue, takes out most of the energy the estimate's lag would put into the hand
at release, without making free motion heavy; a passivity controller (Hannaford and Ryu's
observer and controller, per axis) takes out the rest: it sums the energy the hand has put
into the cue, and while that sum is negative (the cue has given back more than it took) it
damps that axis just enough to dissipate the deficit, at most `PC_MAX_DAMPING`.
"""

from __future__ import annotations

import math

import numpy as np

from acef.errors import InputError
from acef.feedback.spring import FeedbackConfig, FeedbackState
from acef.retarget.workspace import WorkspaceMap

PC_MAX_DAMPING = 200.0  # N·s/m: the passivity controller's ceiling (a firm hand's damping)


class ContactCue:
    """Contact force (robot base frame, N) → force at the leader's tip (leader frame, N)."""

    def __init__(self, config: FeedbackConfig, workspace: WorkspaceMap, contact_limit: float):
        self.config = config
        self.workspace = workspace
        self.contact_limit = contact_limit
        if contact_limit <= config.deadband:
            raise InputError(f"the contact limit ({contact_limit:g} N) must exceed the cue's "
                             f"dead band ({config.deadband:g} N); lower the dead band")
        self._gain = config.max_force / (contact_limit - config.deadband)
        zero = np.zeros(3)
        self.state = FeedbackState(zero.copy(), 0.0, zero.copy(), zero.copy())
        self.energy = np.zeros(3)  # J per leader axis: what the hand has put into the cue
        self._last = np.zeros(3)

    def magnitude(self, contact_norm: float) -> float:
        """The rendered magnitude (N at the leader) for a contact force of this size."""
        c = self.config
        x = contact_norm - c.deadband
        if x <= 0.0:
            return 0.0
        return min(self._gain * x, c.max_force)

    def update(self, ee_target: np.ndarray, ee_current: np.ndarray, ee_velocity: np.ndarray,
               tip: np.ndarray, tip_velocity: np.ndarray, dt: float,
               contact: np.ndarray | None = None) -> FeedbackState:
        """One tick: the follower's contact estimate → the force at the leader tip."""
        c = self.config
        delta = ee_target - ee_current
        force = np.zeros(3)
        engage = 0.0
        if contact is not None:
            norm = math.sqrt(contact.dot(contact))
            size = self.magnitude(norm)
            if size > 0.0:
                engage = size / c.max_force
                force = (size / norm) * (self.workspace.rotation.T @ contact)
                force -= c.contact_damping * engage * tip_velocity
        if not c.enabled:
            force = np.zeros(3)
        self._keep_passive(force, tip_velocity, dt)
        total = math.sqrt(force.dot(force))
        if total > c.max_force:
            force *= c.max_force / total
        self.energy -= force * tip_velocity * dt  # the hand's force on the handle is −force
        self._last = force
        self.state = FeedbackState(delta, engage, tip.copy(), force)
        return self.state

    def _keep_passive(self, force: np.ndarray, velocity: np.ndarray, dt: float) -> None:
        """Per axis whose energy is negative, add the damping that dissipates the deficit
        over this tick (at most `PC_MAX_DAMPING`)."""
        for i in range(3):
            v = velocity[i]
            if self.energy[i] < 0.0 and v * v > 1e-12:
                force[i] -= min(-self.energy[i] / (dt * v * v), PC_MAX_DAMPING) * v
