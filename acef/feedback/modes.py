"""The force cue behind one interface, whichever signal it renders (`FeedbackConfig.mode`)."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from acef.feedback.contact import ContactCue
from acef.feedback.spring import FeedbackConfig, FeedbackState, VirtualSpring
from acef.retarget.workspace import WorkspaceMap


class Cue(Protocol):
    """One tick of the cue: the follower's target, pose, velocity and contact estimate (robot
    frame) and the leader's tip → the force to render at the tip (leader frame)."""

    config: FeedbackConfig
    state: FeedbackState

    def update(self, ee_target: np.ndarray, ee_current: np.ndarray, ee_velocity: np.ndarray,
               tip: np.ndarray, tip_velocity: np.ndarray, dt: float,
               contact: np.ndarray | None = None) -> FeedbackState: ...


def make_cue(config: FeedbackConfig, workspace: WorkspaceMap,
             robot_contact_limit: float) -> VirtualSpring | ContactCue:
    """The cue `config.mode` names; the observer's cap sits at the config's contact limit, or
    the robot's (its spec's `contact_limit`)."""
    if config.mode == "paper":
        return VirtualSpring(config, workspace)
    limit = config.contact_limit if config.contact_limit is not None else robot_contact_limit
    return ContactCue(config, workspace, limit)
