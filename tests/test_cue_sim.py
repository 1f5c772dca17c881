"""The force cue in the closed loop, the real loop on the simulated follower with its estimator
as wrong as a real arm's: the default (observer) cue meets issue 24's targets on press-hold-
release, beats the cues that would fool a weaker metric (an on/off indicator and a mirrored
copy made from its own run), beats the paper's Δee cue, points the right way in x and y when
the hand drags across the table, and grows with a payload. These fail if the estimate, the
map or its sign regresses."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from acef.assembly.cue import (
    CueSetup,
    crossing_duration,
    cue_params,
    run_payloads,
    run_press_hold_release,
    touch_clearance,
)
from acef.assembly.runlog import run_scenario
from acef.feedback import FeedbackConfig
from acef.metrics.cue import cue_report


@pytest.fixture(scope="module")
def observer():
    return run_press_hold_release(CueSetup())


@pytest.fixture(scope="module")
def paper():
    return run_press_hold_release(CueSetup(feedback=FeedbackConfig(mode="paper")))


def test_press_hold_release_meets_the_targets(observer):
    fidelity, timing = observer["fidelity"], observer["timing"]
    # only the impact of a 10 cm/s touch-down can pass the Panda's 40 N contact limit
    assert observer["reflex"] is None or observer["reflex_during"] == "press 10 cm/s"
    assert timing["events"] == 6 and timing["onset"]["missed"] == 0
    assert fidelity["r"] >= 0.85 and fidelity["samples_used"] >= 500, fidelity
    assert fidelity["share_at_cap"] <= 0.10
    assert "z" in observer["contact_axes"]
    for axis in observer["contact_axes"]:
        assert observer["signed_correlation"][f"r_{axis}"] >= 0.8, observer["signed_correlation"]
    assert observer["direction"]["angle_median_deg"] <= 20.0
    assert timing["onset"]["median_s"] <= 0.020 and timing["release"]["median_s"] <= 0.050
    assert observer["free_motion"]["rms_N"] <= 0.2
    assert min(a["min_energy_J"] for a in observer["passivity"]["per_axis"].values()) > -5e-3


def test_the_cue_beats_an_on_off_indicator_and_a_mirrored_copy_of_itself(observer):
    """Same timing and direction as the cue, only the magnitude missing (on/off) or the sign
    of z flipped (mirrored): the figures that measure those properties tell them apart."""
    on_off, mirrored = (observer["references"][k] for k in ("on/off", "mirrored z"))
    r = observer["fidelity"]["r"]
    assert r > on_off["in_contact_r"] + 0.2, (r, on_off)
    assert mirrored["signed_r_min"] < 0.0 < observer["signed_correlation"]["r_z"]
    assert mirrored["angle_median_deg"] > 90.0


def test_the_observer_cue_follows_the_force_where_the_papers_does_not(observer, paper):
    """The paper's cue, Δee through a soft follower, lags and saturates: lower in-contact r
    and later onsets on the same presses."""
    assert observer["fidelity"]["r"] > paper["fidelity"]["r"] + 0.1
    assert paper["timing"]["onset"]["median_s"] > 2 * observer["timing"]["onset"]["median_s"]


def drag_plan(clearance: float):
    """Touch down, drag 6 cm along +x pressing 4 mm, lift; again along +y."""
    def plan(home: np.ndarray, table: float):
        c = np.array([home[0] - 0.03, -0.03, table + clearance])
        up, down = np.array([0.0, 0.0, 0.02]), np.array([0.0, 0.0, -0.004])
        x, y = np.array([0.06, 0.0, 0.0]), np.array([0.0, 0.06, 0.0])
        steps = [(1.0, home, "rest"), (1.2, c + up, "hover"), (1.0, c + down, "touch"),
                 (1.5, c + x + down, "drag +x"), (0.8, c + x + up, "lift"),
                 (1.0, c + up, "hover"), (1.0, c + down, "touch"),
                 (1.5, c + y + down, "drag +y"), (0.8, c + y + up, "lift")]
        return [(d, np.asarray(p, dtype=float), label, 1.0) for d, p, label in steps]
    return plan


def test_dragging_across_the_table_is_felt_against_the_motion_in_x_and_y():
    """The table's friction pushes the robot back against the drag; the cue must push the
    hand back too, on that axis (a sign error in x or y pushes it along the drag)."""
    setup = CueSetup()
    system = setup.build(drag_plan(touch_clearance(setup.spec())))
    log, _ = run_scenario(system, system.duration)
    fs = 1.0 / system.loop.dt
    contact = log.sensed_contact(fs)
    for axis, label in ((0, "drag +x"), (1, "drag +y")):
        dragging = (log.label == label) & (np.linalg.norm(contact, axis=1) > 2.0)
        assert dragging.sum() > 300, label
        assert contact[dragging, axis].mean() < -1.0  # the premise: friction against +axis
        assert log.rendered_force[dragging, axis].mean() < -0.1, label
    report = cue_report(log.rendered_force, contact, fs, cue_params(setup.feedback, 40.0))
    for axis in ("x", "y", "z"):
        assert report["signed_correlation"][f"r_{axis}"] > 0.5, report["signed_correlation"]


def test_a_heavier_payload_pulls_the_hand_down_harder():
    weight = run_payloads(CueSetup())
    forces = weight["force_N"]
    assert all(b >= a - 1e-3 for a, b in itertools.pairwise(forces)), forces
    assert forces[-1] > forces[0] + 0.05 and weight["slope_N_per_kg"] > 0.1, weight


def test_the_press_crosses_the_surface_at_the_approach_speed():
    from acef.operator.script import min_jerk

    duration = crossing_duration(0.015, 0.010, 0.05)
    phase = np.linspace(0.0, 1.0, 20001)
    position = np.array([min_jerk(s)[0] for s in phase]) * 0.025
    at_surface = phase[np.searchsorted(position, 0.015)]
    assert min_jerk(at_surface)[1] * 0.025 / duration == pytest.approx(0.05, rel=1e-3)
