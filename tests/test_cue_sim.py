"""The force cue in the closed loop: it points the way the contact pushes, comes early, grows
with the press, stays off in free motion and is passive. These fail if the cue's sign, onset
or proportionality regresses (e.g. a mirrored map, the old quadratic onset, an on/off cue)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from acef.assembly.cue import (
    PASSIVITY_TOLERANCE_J,
    CueSetup,
    crossing_duration,
    press_hold_release_plan,
    run_payloads,
    touch_clearance,
)
from acef.assembly.runlog import run_scenario
from acef.feedback import FeedbackConfig


@pytest.fixture(scope="module")
def pressed():
    """The press-hold-release scenario with acef's defaults: its log and cue report."""
    from acef.assembly.cue import cue_params, leader_passivity, onset_by_speed
    from acef.metrics.cue import cue_report

    setup = CueSetup()
    system = setup.build(press_hold_release_plan(clearance=touch_clearance(setup.spec())))
    log, _ = run_scenario(system, system.duration)
    fs = 1.0 / system.loop.dt
    report = cue_report(log.rendered_force, log.sensed_contact(fs), fs,
                        cue_params(setup.feedback))
    report["onset_by_speed"] = onset_by_speed(report, log.label, fs)
    report["passivity"] = leader_passivity(log, fs)
    return log, fs, report


def test_the_cue_points_the_way_the_table_pushes(pressed):
    """Up, as the table pushes the robot up (a mirrored cue scores the negative). The impacts
    at touch-down, ~20 ms spikes of up to 150 N that no tracking-error cue follows, keep r
    well below 1 on this scenario; the demo's press reaches r_z > 0.9 (test_teleop)."""
    log, _, report = pressed
    assert report["signed_correlation"]["r_z"] > 0.3, report["signed_correlation"]
    assert report["signed_correlation"]["r_pooled"] > 0.2
    holding = np.char.startswith(log.label.astype(str), "hold")
    assert log.rendered_force[holding, 2].mean() > 0.2


def test_the_cue_is_felt_within_40_ms_of_a_brisk_touch(pressed):
    _, _, report = pressed
    by_speed = report["onset_by_speed"]
    assert set(by_speed) == {"2 cm/s", "5 cm/s", "10 cm/s"}
    assert by_speed["10 cm/s"] is not None and by_speed["10 cm/s"] <= 0.040, by_speed
    assert report["timing"]["onset"]["missed"] == 0
    assert report["timing"]["onset"]["max_s"] < 0.6


def test_a_firmer_press_is_felt_as_a_larger_force(pressed):
    """Per hold: the rendered push-back grows with the contact force, at a gain below the
    cap (no on/off cue: the firm presses render clearly more than the light ones)."""
    log, fs, _ = pressed
    contact = log.sensed_contact(fs)
    holding = np.char.startswith(log.label.astype(str), "hold")
    idx = np.flatnonzero(holding)
    pairs = []
    for seg in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1):
        tail = seg[len(seg) // 2:]  # settled: the second half of each hold
        pairs.append((float(contact[tail, 2].mean()), float(log.rendered_force[tail, 2].mean())))
    pairs.sort()
    light, firm = pairs[: len(pairs) // 2], pairs[len(pairs) // 2:]
    assert len(pairs) == 6 and firm[0][0] > 1.5 * light[-1][0], pairs
    c_light, f_light = np.mean(light, axis=0)
    c_firm, f_firm = np.mean(firm, axis=0)
    assert f_light > 0.1 and f_firm > 1.5 * f_light, (light, firm)
    assert f_firm < 0.98 * FeedbackConfig().max_force
    gain = (f_firm - f_light) / (c_firm - c_light)
    assert 0.01 < gain < 0.2, gain


def test_free_motion_stays_light_and_the_cue_passive(pressed):
    _, _, report = pressed
    assert report["free_motion"]["rms_N"] < 0.3, report["free_motion"]
    assert report["passivity"]["min_energy_J"] > -PASSIVITY_TOLERANCE_J


def test_a_heavier_payload_pulls_the_hand_down_harder():
    weight = run_payloads(CueSetup())
    forces = weight["force_N"]
    assert all(b > a for a, b in itertools.pairwise(forces)), forces
    assert weight["slope_N_per_kg"] > 0.5


def test_the_press_crosses_the_surface_at_the_approach_speed():
    from acef.operator.script import min_jerk

    duration = crossing_duration(0.015, 0.010, 0.05)
    phase = np.linspace(0.0, 1.0, 20001)
    position = np.array([min_jerk(s)[0] for s in phase]) * 0.025
    at_surface = phase[np.searchsorted(position, 0.015)]
    assert min_jerk(at_surface)[1] * 0.025 / duration == pytest.approx(0.05, rel=1e-3)
