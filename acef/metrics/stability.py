"""Stability and fidelity metrics for a haptic teleoperation run (DESIGN.md §6).

The paper's ablation (Table I) names four figures without defining them; each is defined here
with explicit parameters so that a number can always be reproduced and printed with its setup.
Every function is pure: arrays in, floats or dicts out, sample rate ``fs`` (Hz) always explicit.

Shape conventions: a *signal* is ``(N,)`` or ``(N, d)`` (time on axis 0). Positions are in
metres, forces in newtons, velocities in m/s, so jerk is in m/s³ and energy in joules.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import maximum_filter1d
from scipy.signal import savgol_filter, welch
from scipy.stats import median_abs_deviation

FloatArray = NDArray[np.float64]
AXES = ("x", "y", "z")


def _as_2d(x: ArrayLike, name: str) -> FloatArray:
    """Return ``x`` as a finite ``(N, d)`` float array; a ``(N,)`` series becomes ``(N, 1)``."""
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] == 0:
        raise ValueError(f"{name} must have shape (N,) or (N, d) with N > 0, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains non-finite values")
    return a


def _series(x: ArrayLike, name: str) -> FloatArray:
    """Reduce a signal to one series: a scalar series keeps its sign, a vector one its norm."""
    a = np.asarray(x, dtype=float)
    b = _as_2d(a, name)
    return b[:, 0] if a.ndim == 1 else np.linalg.norm(b, axis=1)


def _same_length(*arrays: FloatArray) -> int:
    n = {len(a) for a in arrays}
    if len(n) != 1:
        raise ValueError(f"signals must have the same number of samples, got {sorted(n)}")
    return n.pop()


def _samples(duration_s: float, fs: float) -> int:
    return round(duration_s * fs)


def resolve_nperseg(n_samples: int, fs: float, nperseg: int | None = None) -> int:
    """Welch segment length actually used: default one second (≈1 Hz bins), never above N."""
    wanted = _samples(1.0, fs) if nperseg is None else int(nperseg)
    return max(1, min(n_samples, wanted))


def high_frequency_energy_ratio(
    signal: ArrayLike, fs: float, cutoff_hz: float = 10.0, nperseg: int | None = None
) -> float:
    """Fraction of spectral energy above ``cutoff_hz`` (Welch PSD, Hann, 50 % overlap).

    Voluntary hand motion lies mostly below ~10 Hz, so energy above it in the rendered feedback
    is buzz or chatter the operator did not cause. Each segment's mean is removed
    (``detrend="constant"``) so an offset force does not count as low-frequency energy.
    For an ``(N, d)`` signal the per-axis PSDs are summed: this is the PSD of the vector's
    total energy, rotation-invariant, and, unlike the norm, it does not rectify an oscillation
    into its double frequency. Bins strictly above the cutoff are "high".
    ``nperseg`` defaults to one second of samples (≈1 Hz resolution), capped at N.
    A signal with no variation has no spectrum to split and returns 0.0.
    """
    x = _as_2d(signal, "signal")
    if not 0.0 < cutoff_hz < fs / 2.0:
        raise ValueError(f"cutoff_hz must lie in (0, fs/2) = (0, {fs / 2.0}), got {cutoff_hz}")
    seg = resolve_nperseg(len(x), fs, nperseg)
    freqs, psd = welch(x, fs=fs, nperseg=seg, detrend="constant", axis=0)
    power = psd.sum(axis=1)
    high = float(power[freqs > cutoff_hz].sum())
    total = high + float(power[freqs <= cutoff_hz].sum())
    return high / total if total > 0.0 else 0.0


def jerk_magnitude(
    position: ArrayLike, fs: float, smooth_window_s: float | None = None
) -> FloatArray:
    """|d³p/dt³| per sample, in position units per s³.

    Without smoothing it is the third finite difference times fs³ (exact for cubics; N - 3
    values, each centred between samples i+1 and i+2). With ``smooth_window_s`` it is a
    Savitzky–Golay cubic fit over that window (odd length, at least 5 samples), which
    suppresses sensor quantisation that fs³ would otherwise amplify; N values.
    """
    p = _as_2d(position, "position")
    if smooth_window_s is None:
        if len(p) < 4:
            raise ValueError("need at least 4 samples for a third difference")
        jerk = np.diff(p, n=3, axis=0) * fs**3
    else:
        win = max(5, _samples(smooth_window_s, fs) | 1)
        if len(p) < win:
            raise ValueError(f"need at least {win} samples for a {smooth_window_s} s smoothing")
        jerk = savgol_filter(p, win, polyorder=3, deriv=3, delta=1.0 / fs, axis=0, mode="interp")
    return np.linalg.norm(jerk, axis=1)


def max_local_jerk(
    position: ArrayLike, fs: float, window_s: float = 0.1, smooth_window_s: float | None = None
) -> float:
    """Largest moving mean of |jerk| over ``window_s`` (see :func:`jerk_magnitude`).

    A windowed mean rather than the raw peak, so one quantisation glitch does not define the
    run, while a sustained shudder of about the window's length still does.
    A run shorter than the window is averaged whole.
    """
    jerk = jerk_magnitude(position, fs, smooth_window_s)
    win = min(len(jerk), max(1, _samples(window_s, fs)))
    return float(np.convolve(jerk, np.full(win, 1.0 / win), mode="valid").max())


def robust_threshold(values: FloatArray, k: float) -> float:
    """median + k·MAD with the MAD scaled to σ for normal data (×1.4826), so k reads as σ's."""
    return float(np.median(values) + k * median_abs_deviation(values, scale="normal"))


def leader_only_jerk_anomaly(
    leader_pos: ArrayLike,
    follower_pos: ArrayLike,
    leader_ref: ArrayLike,
    follower_ref: ArrayLike,
    fs: float,
    k: float = 5.0,
    smooth_window_s: float | None = None,
    coincidence_s: float = 0.02,
) -> float:
    """Percent of samples where the feedback made the leader jerk and not the follower.

    Measured against a feedback-free reference run of the same scripted motion (same seed,
    same person): the jerk the feedback *added* is the jerk of the difference of the two
    paths, |d³(p − p_ref)/dt³|, and it is anomalous above the jerk the motion itself
    produces, median + k·MAD of the reference's |d³p_ref/dt³| (:func:`robust_threshold`).
    Leader-only: the leader's added jerk is anomalous while the follower's (same rule,
    against its own reference) is not within ±``coincidence_s``. A jerk the follower shares
    was caused by the task (an impact); one only the leader shows was made by the renderer.
    Runs identical to their reference give exactly 0, whatever the motion. All four paths
    must be logged at the same rate and length; the denominator is the number of jerk samples.
    """
    added = {}
    for name, run, ref in (("leader", leader_pos, leader_ref),
                           ("follower", follower_pos, follower_ref)):
        p, r = _as_2d(run, f"{name}_pos"), _as_2d(ref, f"{name}_ref")
        if p.shape != r.shape:
            raise ValueError(f"{name} run {p.shape} and reference {r.shape} must match")
        jerk_ref = jerk_magnitude(r, fs, smooth_window_s)
        added[name] = jerk_magnitude(p - r, fs, smooth_window_s) > robust_threshold(jerk_ref, k)
    _same_length(added["leader"], added["follower"])
    reach = max(0, _samples(coincidence_s, fs))
    follower_near = maximum_filter1d(added["follower"].astype(np.uint8), size=2 * reach + 1) > 0
    return 100.0 * float(np.mean(added["leader"] & ~follower_near))


def _pearson(x: FloatArray, y: FloatArray) -> float:
    """Pearson r that returns 0.0 for a constant series and never overflows."""
    if np.ptp(x) == 0.0 or np.ptp(y) == 0.0:
        return 0.0
    xc = x / np.abs(x).max()
    yc = y / np.abs(y).max()
    xc = xc - xc.mean()
    yc = yc - yc.mean()
    denom = np.sqrt(np.dot(xc, xc) * np.dot(yc, yc))
    return float(np.clip(np.dot(xc, yc) / denom, -1.0, 1.0)) if denom > 0.0 else 0.0


def feedback_correlation(
    rendered: ArrayLike, true_force: ArrayLike, fs: float, max_lag_s: float = 0.05
) -> tuple[float, float]:
    """Pearson r between rendered feedback and the true contact force, best lag in [0, max].

    Returns ``(r, lag_s)`` where the rendered series is taken to lag the true one by ``lag_s``
    (the loop can only react after contact). The lag maximising |r| is chosen, ties to the
    smallest, and the signed r at that lag is returned. An ``(N, d)`` input is reduced to its
    magnitude: the rendered force lives in the leader's scaled, mirrored frame, so only its
    size is comparable without the workspace map; an ``(N,)`` input is used as is. At least 3
    overlapping samples are kept at every lag. A constant series gives 0.0, not NaN.
    """
    a = _series(rendered, "rendered")
    b = _series(true_force, "true_force")
    n = _same_length(a, b)
    max_lag = max(0, min(_samples(max_lag_s, fs), n - 3))
    best_r, best_lag = 0.0, 0
    for lag in range(max_lag + 1):
        r = _pearson(a[lag:], b[: n - lag])
        if abs(r) > abs(best_r):
            best_r, best_lag = r, lag
    return best_r, best_lag / fs


def _port_power(force: ArrayLike, velocity: ArrayLike) -> FloatArray:
    """Per-axis power F_i·v_i into the port, (N, d)."""
    f = _as_2d(force, "force")
    v = _as_2d(velocity, "velocity")
    if f.shape != v.shape:
        raise ValueError(f"force {f.shape} and velocity {v.shape} must have the same shape")
    return f * v


def port_energy(force: ArrayLike, velocity: ArrayLike, fs: float) -> FloatArray:
    """Cumulative energy E_k = Σ_{i≤k} F_i·v_i·Δt flowing *into* a port (rectangle rule).

    ``force`` is what the outside (the operator's hand) applies to the device and ``velocity``
    the port's velocity, so E ≥ 0 means the device has absorbed energy (it is passive so far).
    For a leader arm pass minus the force it renders onto the hand.
    """
    return np.cumsum(_port_power(force, velocity).sum(axis=1)) / fs


def _energy_summary(energy: FloatArray) -> dict[str, float]:
    return {
        "final_energy_J": float(energy[-1]),
        "min_energy_J": float(energy.min()),
        "fraction_time_negative": float(np.mean(energy < 0.0)),
    }


def passivity_observer(force: ArrayLike, velocity: ArrayLike, fs: float) -> dict[str, Any]:
    """Hannaford–Ryu passivity observer summary at one port (sign convention: :func:`port_energy`).

    A renderer that is passive never makes E negative; the depth (``min_energy_J``) and the
    share of time below zero say how much energy it injected into the operator's hand.
    ``per_axis`` runs the same observer on each axis's power F_i·v_i alone (axes x, y, z; a
    fourth onwards by index): an axis that injects energy can hide in the total behind one
    that absorbs more, and the per-axis figures say which axis is active.
    """
    power = _port_power(force, velocity)
    per_axis = np.cumsum(power, axis=0) / fs
    names = [AXES[i] if i < len(AXES) else str(i) for i in range(power.shape[1])]
    return {
        **_energy_summary(np.cumsum(power.sum(axis=1)) / fs),
        "per_axis": {name: _energy_summary(per_axis[:, i]) for i, name in enumerate(names)},
    }


def _rms(err: FloatArray) -> float:
    return float(np.sqrt(np.mean(np.sum(err**2, axis=1))))


def transparency(
    leader_pos_mapped: ArrayLike,
    follower_pos: ArrayLike,
    rendered_force: ArrayLike,
    true_force: ArrayLike,
    force_scale: float = 1.0,
) -> dict[str, float]:
    """RMS position and force tracking errors: how well the loop hides itself from the user.

    ``leader_pos_mapped`` must already be mapped into the follower's frame (the workspace map);
    ``rendered_force`` is multiplied by ``force_scale`` (the follower-to-leader force scaling
    inverted) and must be expressed in the same frame as ``true_force``. RMS is of the error
    vector's norm, so a 3-D offset of length L gives L.
    """
    lp = _as_2d(leader_pos_mapped, "leader_pos_mapped")
    fp = _as_2d(follower_pos, "follower_pos")
    rf = _as_2d(rendered_force, "rendered_force") * force_scale
    tf = _as_2d(true_force, "true_force")
    if lp.shape != fp.shape or rf.shape != tf.shape:
        raise ValueError("positions and forces must each come in matching shapes")
    return {"position_rms_m": _rms(lp - fp), "force_rms_N": _rms(rf - tf)}


def stability_report(
    fs: float,
    leader_pos: ArrayLike,
    follower_pos: ArrayLike,
    rendered_force: ArrayLike,
    true_force: ArrayLike,
    leader_vel: ArrayLike | None = None,
    *,
    reference: tuple[ArrayLike, ArrayLike] | None = None,
    cutoff_hz: float = 10.0,
    nperseg: int | None = None,
    jerk_window_s: float = 0.1,
    smooth_window_s: float | None = None,
    k: float = 5.0,
    coincidence_s: float = 0.02,
    max_lag_s: float = 0.5,
) -> dict[str, Any]:
    """Table-I figures plus the passivity observer for one logged run, with the parameters used.

    Inputs are the run's arrays at ``fs``: leader EE position (N, 3), follower EE position
    (N, 3), the force rendered on the leader (N, 3), and the true contact force at the follower
    ((N,) or (N, 3)). The HF ratio is of the rendered force, jerk figures are of the leader EE,
    passivity uses −rendered force with ``leader_vel`` (central differences of ``leader_pos``
    when omitted). The leader-only jerk anomaly needs ``reference``, the (leader, follower)
    EE paths of a feedback-free run of the same motion; without one it is None. The lag
    search for the correlation reaches ``max_lag_s``; ``feedback_lag_at_bound`` says the best
    lag sat on that bound (the true one lies beyond it). The passivity observer's per-axis
    figures come as ``passivity_x_min_energy_J`` and so on. Metrics are flat numeric fields so
    runs aggregate with ``summarise_trials``; ``params`` holds every setting, resolved, for
    printing beside them.
    """
    lp = _as_2d(leader_pos, "leader_pos")
    rf = _as_2d(rendered_force, "rendered_force")
    vel = np.gradient(lp, 1.0 / fs, axis=0) if leader_vel is None else leader_vel
    r, lag_s = feedback_correlation(rf, true_force, fs, max_lag_s)
    passivity = passivity_observer(-rf, vel, fs)
    return {
        "hf_energy_ratio": high_frequency_energy_ratio(rf, fs, cutoff_hz, nperseg),
        "max_local_jerk_m_s3": max_local_jerk(lp, fs, jerk_window_s, smooth_window_s),
        "leader_only_jerk_anomaly_pct": None if reference is None else leader_only_jerk_anomaly(
            lp, follower_pos, *reference, fs, k, smooth_window_s, coincidence_s
        ),
        "feedback_correlation": r,
        "feedback_lag_s": lag_s,
        "feedback_lag_at_bound": lag_s >= max_lag_s - 0.5 / fs,
        **{f"passivity_{key}": value for key, value in passivity.items() if key != "per_axis"},
        **{f"passivity_{axis}_{key}": value for axis, summary in passivity["per_axis"].items()
           for key, value in summary.items()},
        "params": {
            "fs": fs,
            "cutoff_hz": cutoff_hz,
            "nperseg": resolve_nperseg(len(rf), fs, nperseg),
            "jerk_window_s": jerk_window_s,
            "smooth_window_s": smooth_window_s,
            "k": k,
            "mad_scale": "normal",
            "coincidence_s": coincidence_s,
            "max_lag_s": max_lag_s,
            "correlation_on": "magnitudes of (N, d) inputs",
            "anomaly_against": "feedback-free reference run" if reference is not None
            else None,
        },
    }
