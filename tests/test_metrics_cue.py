"""Cue metrics on synthetic signals whose answers are known, and the ranking that makes them
trustworthy: on synthetic signals they score a proportional cue above an on/off contact
indicator and a sign-mirrored cue, both of which fool a correlation of magnitudes. (Whether
the real renderer in the closed loop scores well is a question for a loop test.)"""

from __future__ import annotations

import json

import numpy as np
import pytest

from acef.assembly.runlog import RunLog, smoothed
from acef.metrics.cue import (
    CueParams,
    contact_events,
    cue_direction,
    cue_report,
    free_motion_force,
    in_contact_fidelity,
    lag_search,
    onset_release,
    pooled_correlation,
    signed_correlation,
    weight_discrimination,
)
from acef.metrics.stability import feedback_correlation

FS = 1000.0
CAP = 4.0
GAIN = 0.09  # N rendered per N of contact


def presses(levels=(8.0, 20.0, 35.0, 14.0, 90.0), friction=0.3, seed=0) -> np.ndarray:
    """True contact force (N, 3): presses that ramp up, hold with some wander and let go;
    mostly vertical with a friction component along x."""
    rng = np.random.default_rng(seed)
    parts = [np.zeros(500)]
    for level in levels:
        ramp = np.linspace(0.0, level, 200)
        hold = level * (1.0 + 0.25 * np.sin(np.linspace(0, 2 * np.pi, 700)))
        parts += [ramp, hold, ramp[::-1], np.zeros(600)]
    z = np.concatenate(parts)
    x = -friction * z * (1 + 0.2 * rng.standard_normal(z.size).cumsum() / 100)
    return np.column_stack([x, 0.02 * rng.standard_normal(z.size), z])


def delayed(x: np.ndarray, seconds: float) -> np.ndarray:
    n = round(seconds * FS)
    return np.concatenate([np.repeat(x[:1] * 0, n, axis=0), x[: len(x) - n]])


def saturate(f: np.ndarray, cap: float = CAP) -> np.ndarray:
    norm = np.linalg.norm(f, axis=1, keepdims=True)
    return f * np.minimum(1.0, cap / np.maximum(norm, 1e-12))


def proportional_cue(contact: np.ndarray, seed: int = 1) -> np.ndarray:
    """A synthetic cue: proportional, 25 ms late, capped (above 44 N), with a little
    free-motion wobble."""
    wobble = 0.05 * np.sin(np.arange(len(contact)) / FS * 2 * np.pi * 1.3)[:, None]
    noise = 0.02 * np.random.default_rng(seed).standard_normal(contact.shape)
    return saturate(GAIN * delayed(contact, 0.025) + wobble + noise)


def on_off_indicator(contact: np.ndarray) -> np.ndarray:
    """The cap, along the contact direction, whenever the contact exceeds 1 N."""
    norm = np.linalg.norm(contact, axis=1, keepdims=True)
    return np.where(norm > 1.0, 0.97 * CAP * contact / np.maximum(norm, 1e-12), 0.0)


def mirrored(rendered: np.ndarray) -> np.ndarray:
    return rendered * np.array([1.0, 1.0, -1.0])


@pytest.fixture(scope="module")
def signals():
    contact = presses()
    prop = proportional_cue(contact)
    return contact, {"proportional": prop, "on/off": on_off_indicator(contact),
                     "mirror": mirrored(prop)}


def _score(report: dict) -> float:
    r = report["fidelity"]["r"]
    return -np.inf if r is None else r


def test_metrics_rank_a_proportional_cue_above_an_indicator_and_a_mirror(signals):
    """Synthetic signals only: the metrics can tell these three cues apart."""
    contact, renderers = signals
    reports = {k: cue_report(v, contact, FS, CueParams(cap=CAP)) for k, v in renderers.items()}
    real, onoff, mirror = (reports[k] for k in ("proportional", "on/off", "mirror"))
    # in-contact fidelity is the one figure that ranks the proportional cue above both
    assert _score(real) > 0.9
    assert _score(real) > _score(onoff) + 0.5
    assert _score(real) > _score(mirror) + 0.5
    # the sign error shows on its axis and in the pooled figure
    assert real["signed_correlation"]["r_z"] > 0.9 > -0.9 > mirror["signed_correlation"]["r_z"]
    assert real["signed_correlation"]["r_pooled"] > mirror["signed_correlation"]["r_pooled"]
    # the indicator says nothing about how hard: flat along the contact, or at the cap
    assert onoff["fidelity"]["share_at_cap"] < 0.01 or onoff["fidelity"]["r"] is None


def test_a_correlation_of_magnitudes_is_fooled_by_both_fakes(signals):
    """Why the cue metrics exist: the paper-style |F| correlation cannot tell a mirrored cue
    from a proportional one, and ranks an on/off indicator as high as a cue that saturates
    on a hard press (as the demo's drag does)."""
    contact = presses(levels=(60.0, 90.0, 120.0))
    real = proportional_cue(contact)
    r = {k: feedback_correlation(v, contact, FS, max_lag_s=0.1)[0]
         for k, v in (("real", real), ("on/off", on_off_indicator(contact)),
                      ("mirror", mirrored(real)))}
    assert r["mirror"] == pytest.approx(r["real"], abs=1e-9)
    assert r["on/off"] > r["real"] - 0.1, r


def test_fidelity_recovers_the_gain_and_the_share_at_the_cap():
    contact = presses(levels=(10.0, 25.0, 40.0))
    exact = in_contact_fidelity(0.07 * contact, contact, cap=CAP)
    assert exact["r"] == pytest.approx(1.0)
    assert exact["slope_N_per_N"] == pytest.approx(0.07)
    assert exact["share_at_cap"] == 0.0
    # a steeper renderer saturates above 4 / 0.2 = 20 N
    steep = in_contact_fidelity(saturate(0.2 * contact), contact, cap=CAP)
    cn = np.linalg.norm(contact, axis=1)
    band = (cn > 1.0) & (cn <= 40.0)
    assert steep["share_at_cap"] == pytest.approx(np.mean(0.2 * cn[band] >= 0.98 * CAP), abs=1e-9)
    assert steep["slope_N_per_N"] == pytest.approx(0.2)  # below the cap it is still linear


def test_a_cue_pointing_away_from_the_contact_has_negative_fidelity():
    contact = presses()
    assert in_contact_fidelity(-0.05 * contact, contact, cap=CAP)["slope_N_per_N"] < 0


def test_onset_and_release_delays_are_measured_per_event():
    contact = presses(levels=(10.0, 30.0), friction=0.0)
    late = delayed(GAIN * contact, 0.030)
    events = contact_events(np.linalg.norm(contact, axis=1), FS)
    assert len(events) == 2
    timing = onset_release(np.linalg.norm(late, axis=1), np.linalg.norm(contact, axis=1), FS,
                           events, rendered_on=0.5)
    # rendered reaches 0.5 N when 0.09·c = 0.5, i.e. c = 5.6 N, 30 ms after the contact does
    for level, onset in zip((10.0, 30.0), timing["onset"]["per_event_s"], strict=True):
        ramp_s = 0.199 / level  # the ramp climbs level N in 199 sample steps
        expected = 0.030 + ramp_s * (0.5 / GAIN - 1.0)
        assert onset == pytest.approx(expected, abs=2.5 / FS)
    assert timing["onset"]["max_s"] == max(timing["onset"]["per_event_s"])
    # a delayed copy lets go before the contact has ramped down below 1 N
    assert timing["release"]["per_event_s"] == [0.0, 0.0]
    # a cue that switches on and off 80 ms after the contact does
    cn = np.linalg.norm(contact, axis=1)
    sticky = delayed((cn > 1.0).astype(float)[:, None], 0.080)[:, 0]
    timing = onset_release(sticky, cn, FS, events, rendered_on=0.5)
    assert timing["onset"]["per_event_s"] == pytest.approx([0.080, 0.080])
    assert timing["release"]["per_event_s"] == pytest.approx([0.080, 0.080])


def test_a_cue_that_never_comes_is_a_missed_event_not_a_zero_delay():
    contact = presses(levels=(10.0,))
    events = contact_events(np.linalg.norm(contact, axis=1), FS)
    timing = onset_release(np.zeros(len(contact)), np.linalg.norm(contact, axis=1), FS, events)
    assert timing["onset"]["missed"] == 1 and timing["onset"]["median_s"] is None


def test_contact_events_merge_short_gaps_and_drop_taps():
    c = np.zeros(3000)
    c[100:600] = 5.0
    c[650:900] = 5.0  # 50 ms gap: the same press
    c[1500:1530] = 5.0  # a 30 ms tap
    c[2000:2500] = 5.0
    assert contact_events(c, FS) == [(100, 900), (2000, 2500)]


def test_free_motion_counts_every_non_contact_sample():
    rendered = np.zeros((1000, 3))
    rendered[:, 1] = 0.3
    in_contact = np.zeros(1000, dtype=bool)
    in_contact[:500] = True
    rendered[500:550, 1] = 2.0  # the tail after lift-off
    near = np.zeros(1000, dtype=bool)
    near[:600] = True
    out = free_motion_force(rendered, in_contact, near)
    assert out["samples"] == 500
    assert out["rms_N"] == pytest.approx(np.sqrt((450 * 0.09 + 50 * 4.0) / 500))
    assert out["max_N"] == 2.0 and out["rms_away_N"] == pytest.approx(0.3)


def test_lag_search_finds_an_interior_optimum_and_flags_a_bound():
    contact = presses()
    late = delayed(GAIN * contact, 0.150)
    wide = lag_search(late, contact, FS, max_lag_s=0.5)
    assert wide["lag_s"] == pytest.approx(0.150, abs=1.0 / FS) and not wide["at_bound"]
    narrow = lag_search(late, contact, FS, max_lag_s=0.05)
    assert narrow["lag_s"] == pytest.approx(0.05) and narrow["at_bound"]


def test_signed_correlation_shows_the_mirrored_axis_only():
    contact = presses()
    out = signed_correlation(contact * np.array([0.1, 0.1, -0.1]), contact)
    assert out["r_x"] == pytest.approx(1.0) and out["r_z"] == pytest.approx(-1.0)
    assert out["r_pooled"] < 0


def test_weight_discrimination_slope_and_smallest_step():
    masses = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    out = weight_discrimination(masses, 0.2 + 4.0 * masses)
    assert out["slope_N_per_kg"] == pytest.approx(4.0)
    assert out["span_N"] == pytest.approx(2.0)
    assert out["min_step_kg"] == pytest.approx(0.05)
    pushes_up = weight_discrimination(masses, -4.0 * masses)
    assert pushes_up["min_step_kg"] is None
    with pytest.raises(ValueError, match="two distinct masses"):
        weight_discrimination([0.1], [1.0])


def test_undefined_figures_are_null_never_nan():
    contact = np.zeros((2000, 3))
    report = cue_report(np.zeros((2000, 3)), contact, FS)
    text = json.dumps(report, allow_nan=False)  # raises on NaN
    assert report["signed_correlation"]["r_z"] is None
    assert report["fidelity"]["r"] is None and report["timing"]["events"] == 0
    assert '"median_s": null' in text


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        cue_report(np.zeros(10), np.zeros(10), FS)
    with pytest.raises(ValueError, match="same shape"):
        signed_correlation(np.zeros((10, 3)), np.zeros((11, 3)))


# --- in-contact fidelity needs enough data ---------------------------------------------------


def test_fidelity_of_a_few_samples_is_none_and_says_why():
    contact = np.zeros((1000, 3))
    contact[500:504, 2] = [2.0, 4.0, 6.0, 8.0]  # a 4 ms touch: r would be exactly 1
    out = in_contact_fidelity(0.09 * contact, contact, cap=CAP, fs=FS, min_s=0.5)
    assert out["r"] is None and out["slope_N_per_N"] is None
    assert out["r_reason"] == "only 4 in-contact samples below the cap (0.004 s); need >= 0.5 s"
    assert out["samples"] == 4 and out["samples_used"] == 4


def test_fidelity_needs_half_a_second_below_the_cap_at_fs():
    def press(n: int) -> np.ndarray:
        c = np.zeros((2000, 3))
        c[100:100 + n, 2] = np.linspace(2.0, 30.0, n)
        return c

    short, enough = press(round(0.5 * FS) - 1), press(round(0.5 * FS))
    assert in_contact_fidelity(0.09 * short, short, cap=CAP, fs=FS)["r"] is None
    assert in_contact_fidelity(0.09 * enough, enough, cap=CAP, fs=FS)["r"] == pytest.approx(1.0)
    # the same 500 samples are 0.25 s at 2 kHz: too short there
    assert in_contact_fidelity(0.09 * enough, enough, cap=CAP, fs=2 * FS)["r"] is None
    # samples at the cap do not count towards the minimum
    capped = in_contact_fidelity(saturate(0.2 * enough), enough, cap=CAP, fs=FS)
    assert capped["samples"] == 500 and capped["samples_used"] < 500 and capped["r"] is None


def test_cue_report_applies_the_minimum_from_its_params():
    contact = np.zeros((3000, 3))
    contact[1000:1300, 2] = 10.0 + 5.0 * np.sin(np.linspace(0.0, 3.0, 300))  # a 0.3 s press
    rendered = 0.09 * contact
    strict = cue_report(rendered, contact, FS, CueParams(cap=CAP))
    assert strict["fidelity"]["r"] is None and "need >= 0.5 s" in strict["fidelity"]["r_reason"]
    assert strict["params"]["min_fidelity_s"] == 0.5
    lenient = cue_report(rendered, contact, FS, CueParams(cap=CAP, min_fidelity_s=0.2))
    assert lenient["fidelity"]["r"] == pytest.approx(1.0)
    assert lenient["fidelity"]["r_reason"] is None


# --- near-constant series have no correlation ------------------------------------------------


def test_a_series_with_rounding_noise_spread_has_no_correlation():
    contact = presses()
    flat = np.full(contact.shape, 0.5)
    flat[:, 2] += 1e-15 * np.sin(np.arange(len(contact)))  # a few ulps of 0.5 N
    assert np.ptp(flat[:, 2]) > 0.0  # not exactly constant
    out = signed_correlation(flat, contact)
    assert out["r_z"] is None and out["r_pooled"] is None
    assert pooled_correlation(flat, contact) is None
    # a large force that wanders by a few µN is constant at its scale (relative floor)
    heavy = np.full(contact.shape, 1e4)
    heavy[:, 2] += 5e-6 * np.sin(np.arange(len(contact)))
    assert signed_correlation(heavy, contact)["r_z"] is None
    # a real but small variation still correlates
    small = 1e-4 * contact
    assert signed_correlation(small, contact)["r_z"] == pytest.approx(1.0)


# --- the reference contact force is smoothed causally ----------------------------------------


def test_the_smoothed_reference_does_not_see_a_step_before_it_happens():
    k, window = 300, 20
    step = np.zeros((1000, 3))
    step[k:, 2] = 10.0
    out = smoothed(step, window)
    assert np.all(out[:k] == 0.0)
    assert out[k, 2] == pytest.approx(10.0 / window)
    assert out[k + window - 1, 2] == pytest.approx(10.0)
    # the first samples average what exists
    ramp = np.arange(10.0)
    assert smoothed(ramp, 4)[:4] == pytest.approx([0.0, 0.5, 1.0, 1.5])
    assert smoothed(ramp, 4)[4] == pytest.approx(np.mean(ramp[1:5]))


def test_sensed_contact_is_a_trailing_20_ms_average():
    n, k = 400, 150
    contact = np.zeros((n, 3))
    contact[k:, 2] = 8.0
    zeros3, zeros1 = np.zeros((n, 3)), np.zeros(n)
    log = RunLog(np.arange(n) / FS, np.array(["x"] * n), zeros3, zeros3, contact, zeros1,
                 zeros3, zeros3, zeros3, zeros3, zeros1, zeros3, zeros3, zeros3)
    sensed = log.sensed_contact(FS)
    assert np.all(sensed[:k] == 0.0)
    assert sensed[k + 9, 2] == pytest.approx(8.0 * 10 / 20)  # 20 ms window at 1 kHz
    assert sensed[k + 19:, 2] == pytest.approx(8.0)


# --- the cue's direction -----------------------------------------------------------------------


def _about_z(deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_a_cue_rotated_30_degrees_reports_30_degrees():
    contact = presses(friction=0.0)[:, [2, 1, 0]]  # presses along x, in the plane z rotates
    rotated = 0.09 * contact @ _about_z(30.0).T
    out = cue_direction(rotated, contact)
    assert out["angle_median_deg"] == pytest.approx(30.0, abs=0.5)
    assert out["angle_p95_deg"] == pytest.approx(30.0, abs=1.5)
    report = cue_report(rotated, contact, FS, CueParams(cap=CAP))["direction"]
    assert report["angle_median_deg"] == pytest.approx(out["angle_median_deg"])
    assert report["samples"] == out["samples"] > 0


def test_a_mirrored_cue_points_against_the_contact():
    contact = presses(friction=0.0)
    out = cue_direction(mirrored(0.09 * contact), contact)
    assert out["angle_median_deg"] == pytest.approx(180.0, abs=1.0)
    assert cue_direction(0.09 * contact, contact)["angle_median_deg"] == pytest.approx(0.0,
                                                                                        abs=1.0)


def test_direction_counts_only_samples_where_both_are_on():
    contact = presses(friction=0.0)
    cue = 0.09 * contact
    cue[np.linalg.norm(cue, axis=1) <= 0.5] *= -1.0  # unfelt: its wrong way must not count
    cue[np.linalg.norm(contact, axis=1) > 60.0, 2] *= -1.0  # the 90 N press felt the wrong way
    contact[100:300, 2], cue[100:300, 2] = 0.5, -1.0  # a felt cue against a brush below 1 N
    out = cue_direction(cue, contact, contact_on=1.0, rendered_on=0.5)
    cn = np.linalg.norm(contact, axis=1)
    both = (cn > 1.0) & (np.linalg.norm(cue, axis=1) > 0.5)
    assert out["samples"] == int(both.sum()) < int((cn > 1.0).sum())
    flipped = np.mean(cn[both] > 60.0)
    assert 0.05 < flipped < 0.5  # so the median stays near 0 and the p95 sees the flip
    assert out["angle_median_deg"] == pytest.approx(0.0, abs=1.0)
    assert out["angle_p95_deg"] == pytest.approx(180.0, abs=1.0)


def test_direction_without_a_felt_cue_is_none_with_a_reason():
    contact = presses()
    out = cue_report(np.zeros_like(contact), contact, FS)["direction"]
    assert out["angle_median_deg"] is None and out["angle_p95_deg"] is None
    assert out["samples"] == 0 and "no sample" in out["reason"]
    json.dumps(out, allow_nan=False)
