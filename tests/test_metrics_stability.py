"""Stability metrics on synthetic signals whose answers are known in closed form."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.signal import butter, sosfiltfilt

from acef.metrics import (
    feedback_correlation,
    high_frequency_energy_ratio,
    jerk_magnitude,
    leader_only_jerk_anomaly,
    max_local_jerk,
    passivity_observer,
    port_energy,
    stability_report,
    transparency,
)
from acef.metrics.stability import robust_threshold

FS = 500.0
T = np.arange(int(10 * FS)) / FS
finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)


def sine(freq_hz: float, amp: float = 1.0) -> np.ndarray:
    return amp * np.sin(2 * np.pi * freq_hz * T)


def smooth_noise(n: int, seed: int, cutoff_hz: float = 20.0) -> np.ndarray:
    white = np.random.default_rng(seed).standard_normal(n)
    return sosfiltfilt(butter(4, cutoff_hz, fs=FS, output="sos"), white)


# --- high-frequency energy ratio ---------------------------------------------------------


def test_hf_ratio_of_slow_sine_is_zero() -> None:
    assert high_frequency_energy_ratio(sine(2.0), FS) < 1e-6


def test_hf_ratio_of_fast_sine_is_one() -> None:
    assert high_frequency_energy_ratio(sine(30.0), FS) > 1 - 1e-6


def test_hf_ratio_of_equal_energy_mix_is_half() -> None:
    assert high_frequency_energy_ratio(sine(2.0) + sine(30.0), FS) == pytest.approx(0.5, abs=1e-3)


def test_hf_ratio_of_unequal_mix_follows_energy_not_amplitude() -> None:
    # amplitude 2 at 30 Hz carries 4x the energy of amplitude 1 at 2 Hz
    ratio = high_frequency_energy_ratio(sine(2.0) + sine(30.0, 2.0), FS)
    assert ratio == pytest.approx(0.8, abs=1e-3)


def test_hf_ratio_sums_per_axis_psds() -> None:
    # energy: x has 0.5 low + 0.5 high, y has 0.5 low -> 0.5 of 1.5 is high
    vec = np.column_stack([sine(2.0) + sine(30.0), sine(2.0), np.zeros_like(T)])
    assert high_frequency_energy_ratio(vec, FS) == pytest.approx(1.0 / 3.0, abs=1e-3)


def test_hf_ratio_ignores_mean_offset() -> None:
    assert high_frequency_energy_ratio(sine(30.0) + 50.0, FS) > 1 - 1e-6


def test_hf_ratio_respects_cutoff() -> None:
    assert high_frequency_energy_ratio(sine(12.0), FS, cutoff_hz=10.0) > 1 - 1e-6
    assert high_frequency_energy_ratio(sine(12.0), FS, cutoff_hz=15.0) < 1e-6


def test_hf_ratio_of_constant_is_zero() -> None:
    assert high_frequency_energy_ratio(np.full(1000, 3.0), FS) == 0.0


def test_hf_ratio_rejects_cutoff_beyond_nyquist() -> None:
    with pytest.raises(ValueError):
        high_frequency_energy_ratio(sine(2.0), FS, cutoff_hz=FS)


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(2, 600), st.integers(1, 3)), elements=finite))
def test_hf_ratio_is_a_fraction(x: np.ndarray) -> None:
    ratio = high_frequency_energy_ratio(x, FS)
    assert np.isfinite(ratio)
    assert 0.0 <= ratio <= 1.0


# --- jerk ----------------------------------------------------------------------------------


def cubic(c: float) -> np.ndarray:
    t = T[:1000]
    return np.column_stack([c * t**3, np.zeros_like(t), np.zeros_like(t)])


def test_cubic_has_constant_jerk_6c() -> None:
    c = 2.0
    assert jerk_magnitude(cubic(c), FS)[5:-5] == pytest.approx(6 * c, rel=1e-5)
    assert max_local_jerk(cubic(c), FS) == pytest.approx(6 * c, rel=1e-5)


def test_cubic_jerk_with_savgol_smoothing_is_still_6c() -> None:
    c = -1.5
    jerk = jerk_magnitude(cubic(c), FS, smooth_window_s=0.02)
    assert len(jerk) == 1000
    assert jerk == pytest.approx(6 * abs(c), rel=1e-5)
    assert max_local_jerk(cubic(c), FS, smooth_window_s=0.02) == pytest.approx(6 * abs(c), rel=1e-5)


def test_jerk_is_the_vector_norm_across_axes() -> None:
    t = T[:1000]
    pos = np.column_stack([3.0 * t**3, -4.0 * t**3, np.zeros_like(t)])
    assert max_local_jerk(pos, FS) == pytest.approx(6 * 5.0, rel=1e-5)


def test_line_has_zero_jerk() -> None:
    line = np.column_stack([0.3 + 0.2 * T, -0.1 * T, np.full_like(T, 0.5)])
    assert max_local_jerk(line, FS) == pytest.approx(0.0, abs=1e-3)


def test_max_local_jerk_averages_an_impulse_over_the_window() -> None:
    # a position impulse A gives third differences A·fs³·(1, -3, 3, -1): |.| sums to 8·A·fs³
    amp = 1e-6
    pos = np.zeros((2000, 3))
    pos[1000, 1] = amp
    window_s = 0.1
    expected = 8 * amp * FS**3 / round(window_s * FS)
    assert max_local_jerk(pos, FS, window_s=window_s) == pytest.approx(expected, rel=1e-9)
    assert max_local_jerk(pos, FS, window_s=0.2) == pytest.approx(expected / 2, rel=1e-9)


def test_max_local_jerk_of_run_shorter_than_window_is_its_mean() -> None:
    pos = cubic(1.0)[:10]
    assert max_local_jerk(pos, FS, window_s=1.0) == pytest.approx(6.0, rel=1e-4)


# --- leader-only jerk anomaly -------------------------------------------------------------

N_ANOM = 5000
SPIKES = np.arange(200, 4800, 400)  # 12 isolated impulses


def noisy_path(seed: int, scale: float = 1.0) -> np.ndarray:
    t = T[:N_ANOM]
    base = 0.1 * np.column_stack([np.sin(np.pi * t), np.cos(np.pi * t), np.sin(0.5 * t)])
    noise = 1e-6 * np.random.default_rng(seed).standard_normal((N_ANOM, 3))
    return scale * (base + noise)


def with_spikes(pos: np.ndarray, idx: np.ndarray, amp: float = 1e-4) -> np.ndarray:
    out = pos.copy()
    out[idx, 0] += amp
    return out


def expected_leader_only_pct(n_spikes: int) -> float:
    # each impulse makes 4 consecutive third-difference samples jump
    return 100.0 * 4 * n_spikes / (N_ANOM - 3)


ONE_SAMPLE_PCT = 100.0 / (N_ANOM - 3)


def test_robust_threshold_uses_normal_scaled_mad() -> None:
    # median 3, MAD 1 (the outlier does not move either), scaled by 1.4826 to a σ estimate
    values = np.array([1.0, 2.0, 3.0, 4.0, 100.0])
    assert robust_threshold(values, k=2.0) == pytest.approx(3.0 + 2.0 * 1.482602218505602)


def test_spikes_only_in_leader_are_counted() -> None:
    leader_ref, follower_ref = noisy_path(1), noisy_path(2, scale=2.5)  # other frame and scale
    leader = with_spikes(leader_ref, SPIKES)
    pct = leader_only_jerk_anomaly(leader, follower_ref, leader_ref, follower_ref, FS)
    assert pct == pytest.approx(expected_leader_only_pct(len(SPIKES)), abs=ONE_SAMPLE_PCT)


def test_a_run_identical_to_its_reference_has_no_anomaly() -> None:
    """The motion's own jerk (here: sharp noise and impulses in both runs) is not the
    renderer's: only what the feedback added counts."""
    leader = with_spikes(noisy_path(1), SPIKES)
    follower = noisy_path(2, scale=2.5)
    assert leader_only_jerk_anomaly(leader, follower, leader.copy(), follower.copy(), FS) == 0.0


def test_spikes_in_both_are_not_leader_only() -> None:
    leader_ref, follower_ref = noisy_path(1), noisy_path(2, scale=2.5)
    leader = with_spikes(leader_ref, SPIKES)
    follower = with_spikes(follower_ref, SPIKES, amp=2.5e-4)
    assert leader_only_jerk_anomaly(leader, follower, leader_ref, follower_ref, FS) \
        <= ONE_SAMPLE_PCT


def test_coincidence_window_absorbs_follower_lag() -> None:
    leader_ref, follower_ref = noisy_path(1), noisy_path(2)
    leader = with_spikes(leader_ref, SPIKES)
    follower = with_spikes(follower_ref, SPIKES + 5)  # follower 10 ms late
    paths = (leader, follower, leader_ref, follower_ref)
    assert leader_only_jerk_anomaly(*paths, FS, coincidence_s=0.02) <= ONE_SAMPLE_PCT
    strict = leader_only_jerk_anomaly(*paths, FS, coincidence_s=0.0)
    assert strict == pytest.approx(expected_leader_only_pct(len(SPIKES)), abs=ONE_SAMPLE_PCT)


def test_larger_k_flags_fewer_samples() -> None:
    leader_ref, follower = noisy_path(1), noisy_path(2)
    leader = leader_ref + 2e-6 * np.random.default_rng(3).standard_normal(leader_ref.shape)
    leader = with_spikes(leader, SPIKES)
    paths = (leader, follower, leader_ref, follower)
    assert leader_only_jerk_anomaly(*paths, FS, k=1.0) > leader_only_jerk_anomaly(*paths, FS, k=5.0)


# --- feedback correlation ----------------------------------------------------------------


def test_identical_signals_correlate_fully() -> None:
    x = smooth_noise(3000, 0)
    r, lag = feedback_correlation(x, x, FS)
    assert r == pytest.approx(1.0)
    assert lag == 0.0


def test_negated_signal_anticorrelates() -> None:
    x = smooth_noise(3000, 0)
    r, lag = feedback_correlation(-x, x, FS)
    assert r == pytest.approx(-1.0)
    assert lag == 0.0


def test_finds_injected_lag_within_one_sample() -> None:
    delay = round(0.020 * FS)
    base = smooth_noise(3000 + delay, 3)
    true, rendered = base[delay:], base[:-delay]  # rendered[n] == true[n - delay]
    r, lag = feedback_correlation(rendered, true, FS, max_lag_s=0.05)
    assert lag == pytest.approx(0.020, abs=1.0 / FS)
    assert r == pytest.approx(1.0, abs=1e-9)


def test_vectors_are_compared_by_magnitude() -> None:
    # rendered force: mirrored, rotated and scaled copy of the contact force
    true = np.column_stack([smooth_noise(3000, s) for s in (4, 5, 6)])
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    r, lag = feedback_correlation(0.02 * true @ rot.T, true, FS)
    assert r == pytest.approx(1.0)
    assert lag == 0.0


def test_constant_signal_gives_zero_not_nan() -> None:
    x = smooth_noise(1000, 0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert feedback_correlation(np.full(1000, 0.1), x, FS) == (0.0, 0.0)
        assert feedback_correlation(x, np.zeros(1000), FS) == (0.0, 0.0)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(3, 200).flatmap(
        lambda n: st.tuples(
            arrays(np.float64, n, elements=finite), arrays(np.float64, n, elements=finite)
        )
    )
)
def test_correlation_is_bounded_and_finite(pair: tuple[np.ndarray, np.ndarray]) -> None:
    r, lag = feedback_correlation(*pair, FS, max_lag_s=0.05)
    assert np.isfinite(r)
    assert -1.0 <= r <= 1.0
    assert 0.0 <= lag <= 0.05 + 1e-12


# --- passivity ---------------------------------------------------------------------------

FS_P = 1000.0
T_P = np.arange(3 * 500) / FS_P  # exactly three periods of 2 Hz
W = 2 * np.pi * 2.0


def test_spring_stores_no_net_energy_over_whole_periods() -> None:
    amp, k = 0.01, 500.0
    x = np.column_stack([amp * np.sin(W * T_P), np.zeros_like(T_P), np.zeros_like(T_P)])
    v = np.column_stack([amp * W * np.cos(W * T_P), np.zeros_like(T_P), np.zeros_like(T_P)])
    out = passivity_observer(-k * x, v, FS_P)
    assert abs(out["final_energy_J"]) < 1e-9 * k * amp**2
    assert out["min_energy_J"] < -0.4 * k * amp**2 / 2  # energy swings while the spring stores


def test_damper_absorbs_b_times_integral_of_v_squared() -> None:
    b, vel_amp = 3.0, 0.2
    v = np.column_stack([vel_amp * np.sin(W * T_P), 0.5 * vel_amp * np.cos(W * T_P), 0 * T_P])
    out = passivity_observer(b * v, v, FS_P)
    duration = len(T_P) / FS_P
    expected = b * (vel_amp**2 + (0.5 * vel_amp) ** 2) / 2 * duration
    assert out["final_energy_J"] == pytest.approx(expected, rel=1e-9)
    assert out["min_energy_J"] >= 0.0
    assert out["fraction_time_negative"] == 0.0


def test_active_element_shows_negative_energy() -> None:
    v = np.column_stack([0.1 + 0 * T_P, 0 * T_P, 0 * T_P])
    out = passivity_observer(-2.0 * v, v, FS_P)
    assert out["final_energy_J"] == pytest.approx(-2.0 * 0.01 * len(T_P) / FS_P)
    assert out["fraction_time_negative"] == 1.0


def test_per_axis_passivity_tells_an_active_axis_from_a_passive_one() -> None:
    """x injects energy (F = -2·v) while y absorbs more (F = 5·v): the total looks passive,
    the per-axis observer names x as active."""
    v = np.column_stack([0.1 + 0 * T_P, 0.1 + 0 * T_P, 0 * T_P])
    force = v * np.array([-2.0, 5.0, 0.0])
    out = passivity_observer(force, v, FS_P)
    duration = len(T_P) / FS_P
    assert out["min_energy_J"] >= 0.0 and out["fraction_time_negative"] == 0.0
    x, y, z = (out["per_axis"][axis] for axis in ("x", "y", "z"))
    assert x["min_energy_J"] == pytest.approx(-2.0 * 0.01 * duration)
    assert x["final_energy_J"] == pytest.approx(-2.0 * 0.01 * duration)
    assert x["fraction_time_negative"] == 1.0
    assert y["min_energy_J"] > 0.0 and y["final_energy_J"] == pytest.approx(5.0 * 0.01 * duration)
    assert z["final_energy_J"] == 0.0
    assert out["final_energy_J"] == pytest.approx(sum(a["final_energy_J"] for a in (x, y, z)))
    report = stability_report(FS_P, np.cumsum(v, axis=0) / FS_P, np.zeros_like(v), -force,
                              np.zeros(len(v)), leader_vel=v)
    assert report["passivity_x_min_energy_J"] == pytest.approx(x["min_energy_J"])
    assert report["passivity_y_final_energy_J"] == pytest.approx(y["final_energy_J"])


def test_port_energy_is_cumulative() -> None:
    energy = port_energy(np.ones((4, 3)), np.full((4, 3), 0.5), fs=10.0)
    assert energy == pytest.approx([0.15, 0.30, 0.45, 0.60])


def test_passivity_rejects_mismatched_shapes() -> None:
    with pytest.raises(ValueError):
        passivity_observer(np.ones((10, 3)), np.ones((10, 2)), FS)


@settings(max_examples=40, deadline=None)
@given(
    arrays(np.float64, st.tuples(st.integers(1, 300), st.just(3)), elements=st.floats(-10, 10)),
    st.floats(0.0, 100.0),
)
def test_damper_never_goes_negative(v: np.ndarray, b: float) -> None:
    out = passivity_observer(b * v, v, FS)
    assert out["min_energy_J"] >= 0.0
    assert out["fraction_time_negative"] == 0.0


# --- transparency ------------------------------------------------------------------------


def test_transparency_rms_of_constant_offset_and_scaled_force() -> None:
    follower = np.column_stack([np.sin(T), np.cos(T), T])
    leader = follower + np.array([0.003, 0.004, 0.0])
    true = np.column_stack([10 * np.sin(T), 0 * T, 5 + 0 * T])
    out = transparency(leader, follower, true / 50.0, true + np.array([0.0, 0.0, 2.0]), 50.0)
    assert out["position_rms_m"] == pytest.approx(0.005)
    assert out["force_rms_N"] == pytest.approx(2.0)


# --- report ------------------------------------------------------------------------------


def test_stability_report_matches_parts_and_lists_params() -> None:
    n = 3000
    leader = noisy_path(7)[:n]
    follower = noisy_path(8, scale=1.5)[:n]
    contact = np.abs(smooth_noise(n, 9))
    rendered = np.column_stack([0 * contact, 0 * contact, -0.05 * contact])
    report = stability_report(FS, leader, follower, rendered, contact, max_lag_s=0.03)
    r, lag = feedback_correlation(rendered, contact, FS, 0.03)
    assert report["feedback_correlation"] == r
    assert report["feedback_lag_s"] == lag
    assert report["hf_energy_ratio"] == high_frequency_energy_ratio(rendered, FS)
    assert report["max_local_jerk_m_s3"] == max_local_jerk(leader, FS)
    assert report["leader_only_jerk_anomaly_pct"] is None  # no reference run given
    with_ref = stability_report(FS, leader, follower, rendered, contact, max_lag_s=0.03,
                                reference=(noisy_path(1)[:n], noisy_path(2)[:n]))
    assert with_ref["leader_only_jerk_anomaly_pct"] == leader_only_jerk_anomaly(
        leader, follower, noisy_path(1)[:n], noisy_path(2)[:n], FS)
    assert {"passivity_final_energy_J", "passivity_min_energy_J"} <= report.keys()
    assert report["params"] == {
        "fs": FS,
        "cutoff_hz": 10.0,
        "nperseg": 500,
        "jerk_window_s": 0.1,
        "smooth_window_s": None,
        "k": 5.0,
        "mad_scale": "normal",
        "coincidence_s": 0.02,
        "max_lag_s": 0.03,
        "correlation_on": "magnitudes of (N, d) inputs",
        "anomaly_against": None,
    }


def test_stability_report_counts_a_damping_renderer_as_passive() -> None:
    # the leader renders F = -b·v onto the hand: the hand does work on it, E grows
    leader = noisy_path(7)[:2000]
    vel = np.gradient(leader, 1.0 / FS, axis=0)
    report = stability_report(FS, leader, leader, -4.0 * vel, np.linalg.norm(vel, axis=1))
    assert report["passivity_final_energy_J"] > 0.0
    assert report["passivity_fraction_time_negative"] == 0.0
