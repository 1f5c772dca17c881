"""The link benchmark's onset measure (a local helper until the force-cue metric lands)."""

from __future__ import annotations

import numpy as np

from acef.sim.link_bench import onset_delay


def test_onset_is_from_contact_to_the_cue_and_ignores_what_came_before():
    t = np.arange(0.0, 2.0, 0.001)
    contact = np.where(t >= 1.0, 30.0, 0.0)
    rendered = np.clip((t - 1.03) * 50.0, 0.0, 4.0)
    rendered[200] = 2.0  # a free-motion bump long before the contact
    assert abs(onset_delay(t, contact, t, rendered) - 0.041) < 1.5e-3
    late = t + 0.005  # the cue's clock: rendered 5 ms later than stamped
    assert abs(onset_delay(t, contact, late, rendered) - 0.046) < 1.5e-3


def test_no_contact_or_no_cue_is_none_not_zero():
    t = np.arange(0.0, 1.0, 0.001)
    assert onset_delay(t, np.zeros_like(t), t, np.ones_like(t)) is None
    assert onset_delay(t, np.full_like(t, 5.0), t, np.zeros_like(t)) is None
