"""The link benchmark's onset: the force-cue metric on forces sampled on two clocks."""

from __future__ import annotations

import numpy as np

from acef.assembly.link_bench import cue_onset, on_grid


def test_on_grid_holds_the_newest_value_and_is_zero_before_the_first():
    times = np.array([1.0, 2.0, 2.0, 3.0])
    values = np.array([[1.0], [2.0], [3.0], [4.0]])
    grid = np.array([0.5, 1.0, 1.5, 2.0, 2.9, 3.5])
    assert on_grid(times, values, grid)[:, 0].tolist() == [0.0, 1.0, 1.0, 3.0, 3.0, 4.0]


def test_onset_is_from_contact_to_the_cue_on_the_leaders_clock():
    rng = np.random.default_rng(0)
    # the leader's ticks are irregular (a loaded machine); the cue ramps in 30 ms after the
    # contact and crosses 0.5 N 10 ms later; a free-motion bump long before does not count
    ticks = np.cumsum(rng.uniform(0.0005, 0.0015, 2000))
    rendered = np.zeros((ticks.size, 3))
    rendered[:, 2] = np.clip((ticks - 1.03) * 50.0, 0.0, 4.0)
    rendered[100, 2] = 2.0
    # the robot's states arrive every 1 ms, stamped on its clock (already on the leader's)
    states = np.arange(0.0, ticks[-1], 0.001)
    contact = np.zeros((states.size, 3))
    contact[states >= 1.0, 0] = -30.0
    onset = cue_onset(ticks, rendered, states, contact)
    assert abs(onset - 0.040) < 2.5e-3
    # the same cue felt 5 ms later on the leader's clock: the onset grows by 5 ms
    later = cue_onset(ticks + 0.005, rendered, states, contact)
    assert abs(later - onset - 0.005) < 2.5e-3


def test_no_contact_or_no_cue_is_none_not_zero():
    t = np.arange(0.0, 1.0, 0.001)
    felt = np.zeros((t.size, 3))
    felt[:, 1] = 1.0
    assert cue_onset(t, felt, t, np.zeros((t.size, 3))) is None
    pressed = np.zeros((t.size, 3))
    pressed[:, 2] = 5.0
    assert cue_onset(t, np.zeros((t.size, 3)), t, pressed) is None
