"""Cue metrics on synthetic signals whose answers are known, and the ranking that makes them
trustworthy: the real renderer scores above an on/off contact indicator and a sign-mirrored
renderer, both of which fool a correlation of magnitudes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from acef.metrics.cue import (
    CueParams,
    contact_events,
    cue_report,
    free_motion_force,
    in_contact_fidelity,
    lag_search,
    onset_release,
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


def real_renderer(contact: np.ndarray, seed: int = 1) -> np.ndarray:
    """Proportional, 25 ms late, capped (above 44 N), with a little free-motion wobble."""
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
    real = real_renderer(contact)
    return contact, {"real": real, "on/off": on_off_indicator(contact), "mirror": mirrored(real)}


def _score(report: dict) -> float:
    r = report["fidelity"]["r"]
    return -np.inf if r is None else r


def test_cue_metrics_rank_the_real_renderer_above_both_fakes(signals):
    contact, renderers = signals
    reports = {k: cue_report(v, contact, FS, CueParams(cap=CAP)) for k, v in renderers.items()}
    real, onoff, mirror = (reports[k] for k in ("real", "on/off", "mirror"))
    # in-contact fidelity is the one figure that ranks the real renderer above both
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
    from the real one, and ranks an on/off indicator as high as a cue that saturates on a
    hard press (as the demo's drag does)."""
    contact = presses(levels=(60.0, 90.0, 120.0))
    real = real_renderer(contact)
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
