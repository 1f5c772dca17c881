"""The observer cue's rendering, on its own: proportion from the dead band to the cap at the
follower's contact limit, the contact's direction through the workspace map, and a passivity
controller that takes back the energy a lagging cue would give the hand."""

from __future__ import annotations

import numpy as np
import pytest

from acef.errors import InputError
from acef.feedback.contact import ContactCue
from acef.feedback.modes import make_cue
from acef.feedback.spring import FeedbackConfig, VirtualSpring
from acef.retarget.workspace import WorkspaceMap

ZERO = np.zeros(3)
LIMIT = 40.0


def _render(cue: ContactCue, contact, tip_velocity=ZERO, dt: float = 0.001) -> np.ndarray:
    return cue.update(ZERO, ZERO, ZERO, ZERO, np.asarray(tip_velocity, float), dt,
                      np.asarray(contact, float)).force


def test_the_cue_is_zero_in_the_dead_band_linear_above_it_and_capped_at_the_contact_limit():
    config = FeedbackConfig()
    cue = ContactCue(config, WorkspaceMap(scale=1.5), LIMIT)
    sizes = np.linspace(0.0, 60.0, 601)
    rendered = np.array([np.linalg.norm(_render(cue, (0.0, 0.0, f))) for f in sizes])
    assert np.all(rendered[sizes <= config.deadband] == 0.0)
    assert np.all(np.diff(rendered) >= -1e-12)  # monotonic
    linear = (sizes > config.deadband) & (sizes < LIMIT)
    slope = np.diff(rendered[linear]) / np.diff(sizes[linear])
    assert slope == pytest.approx(config.max_force / (LIMIT - config.deadband))
    assert rendered[sizes >= LIMIT] == pytest.approx(config.max_force)  # the cap, at the limit
    assert rendered[np.searchsorted(sizes, 0.9 * LIMIT)] < 0.95 * config.max_force


def test_the_cue_points_the_way_the_contact_pushes_through_a_rotated_workspace():
    """The robot's base is turned 90° about z from the leader's: a push along the robot's +x
    is felt along the leader's −y, where the map sends the leader's −y."""
    quarter = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    workspace = WorkspaceMap(scale=2.0, rotation=quarter)
    cue = ContactCue(FeedbackConfig(), workspace, LIMIT)
    for contact in ((20.0, 0.0, 0.0), (0.0, -15.0, 5.0), (3.0, 4.0, 12.0)):
        felt = _render(cue, contact)
        in_robot = workspace.direction_to_robot(felt)
        cosine = in_robot @ contact / (np.linalg.norm(in_robot) * np.linalg.norm(contact))
        assert cosine == pytest.approx(1.0, abs=1e-9), (contact, felt)


def test_the_passivity_controller_takes_back_what_a_lagging_cue_gives():
    """A cue that lags the hand's press (a spring whose force comes 30 ms late) gives back
    more on release than it took: its energy goes negative without the controller and stays
    at zero with it."""
    dt = 0.001
    t = np.arange(0.0, 2.0, dt)
    depth = 0.01 * np.clip(np.sin(2 * np.pi * 2.0 * t), 0.0, None)  # presses, 2 per s
    velocity = np.gradient(depth, dt)
    lag = round(0.030 / dt)
    contact_z = 2000.0 * np.concatenate([np.zeros(lag), depth[:-lag]])
    energies = {}
    for controlled in (True, False):
        config = FeedbackConfig(contact_damping=0.0)
        cue = ContactCue(config, WorkspaceMap(scale=1.0), LIMIT)
        if not controlled:
            cue._keep_passive = lambda force, v, dt: None  # the controller off
        energy = 0.0
        lowest = 0.0
        for c, v in zip(contact_z, velocity, strict=True):
            tip_velocity = np.array([0.0, 0.0, -v])  # pressing down moves the hand down
            force = _render(cue, (0.0, 0.0, c), tip_velocity, dt)
            energy += -force @ tip_velocity * dt
            lowest = min(lowest, energy)
        energies[controlled] = lowest
    assert energies[False] < -5e-3, energies
    assert energies[True] > -2e-4, energies


def test_make_cue_picks_the_mode_and_the_robots_contact_limit():
    workspace = WorkspaceMap()
    assert isinstance(make_cue(FeedbackConfig(mode="paper"), workspace, LIMIT), VirtualSpring)
    observer = make_cue(FeedbackConfig(), workspace, 25.0)
    assert isinstance(observer, ContactCue) and observer.contact_limit == 25.0
    own = make_cue(FeedbackConfig(contact_limit=30.0), workspace, 25.0)
    assert own.contact_limit == 30.0


@pytest.mark.parametrize("changes, message", [
    ({"mode": "spring"}, "unknown cue mode 'spring'; valid modes: observer, paper"),
    ({"deadband": -1.0}, "feedback deadband must be >= 0"),
    ({"contact_limit": 0.0}, "feedback contact_limit must be a positive force"),
    ({"contact_damping": float("nan")}, "feedback contact_damping must be >= 0"),
])
def test_bad_cue_settings_are_refused_in_one_line(changes, message):
    with pytest.raises(InputError, match=message):
        FeedbackConfig(**changes)


def test_a_contact_limit_inside_the_dead_band_is_refused():
    with pytest.raises(InputError, match="must exceed the cue's dead band"):
        ContactCue(FeedbackConfig(deadband=5.0), WorkspaceMap(), 4.0)
