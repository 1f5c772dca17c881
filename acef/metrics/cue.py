"""How good the force cue is, measured as a haptics engineer would (DESIGN.md §13).

The rendered force and the true contact force are compared as *signed vectors in one frame*
(the robot's base frame): a cue that points the wrong way must score badly, which a
correlation of magnitudes cannot see. Each figure answers one question an operator has:

- does it point the right way?          signed per-axis and pooled correlation
- is it felt early, and let go of?      onset and release delay per contact event
- does it grow with the contact?        in-contact r and slope below the cap, share at the cap
- how far off its direction is it?      angle between cue and contact while both are on
- can I tell a heavy load from a light? weight discrimination (N per kg, smallest mass step)
- is free motion free?                  rendered force over every non-contact sample
- how late is it overall?               lag search over a window that leaves the optimum inside

Pure functions: arrays in, plain dicts out (JSON-ready; an undefined figure is None, never NaN).
Forces are (N, 3) in newtons, time on axis 0, sample rate ``fs`` in Hz.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
AXES = ("x", "y", "z")


@dataclass(frozen=True)
class CueParams:
    """Thresholds (N) and windows (s) of the cue metrics; printed beside every figure."""

    contact_on: float = 1.0  # true contact above this is "in contact"
    rendered_on: float = 0.5  # rendered force above this is "felt"
    cap: float = 4.0  # the renderer's saturation
    cap_margin: float = 0.98  # a sample at ≥ margin·cap counts as saturated
    proportional_up_to: float = 40.0  # the contact range the cue should be proportional over
    merge_gap_s: float = 0.1  # contact gaps shorter than this belong to one event
    min_event_s: float = 0.1  # shorter contacts (a bounce at lift-off) are not events
    settle_s: float = 0.25  # "away from contact": this long after (or before) any event
    contact_axis_share: float = 0.2  # an axis carries contact at this share of the norm's rms
    min_lag_s: float = -0.05
    max_lag_s: float = 0.5
    min_fidelity_s: float = 0.5  # in-contact r needs this much data below the cap

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def _vectors(x: ArrayLike, name: str) -> FloatArray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3 or a.shape[0] == 0:
        raise ValueError(f"{name} must have shape (N, 3) with N > 0, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains non-finite values")
    return a


def _pair(rendered: ArrayLike, contact: ArrayLike) -> tuple[FloatArray, FloatArray]:
    a, b = _vectors(rendered, "rendered"), _vectors(contact, "contact")
    if a.shape != b.shape:
        raise ValueError(f"rendered {a.shape} and contact {b.shape} must have the same shape")
    return a, b


def _norm(x: FloatArray) -> FloatArray:
    return np.sqrt(np.einsum("ij,ij->i", x, x))


# A series varies only if its spread (standard deviation) exceeds both floors. The absolute
# one is in newtons: 1 µN is three orders below any force sensor's resolution, yet six above
# the rounding noise of float64 arithmetic on forces of a few hundred newtons. The relative one
# covers large values: float64 rounding is ~1e-16 of the scale per operation, so 1e-9 leaves
# room for a million accumulated roundings. Below either, r would correlate rounding noise.
SPREAD_ABS_N = 1e-6
SPREAD_REL = 1e-9


def _varies(x: FloatArray) -> bool:
    """Whether a force series (any shape, time on axis 0) has a spread above rounding noise:
    total standard deviation over the axes above SPREAD_ABS_N and SPREAD_REL·max|x|."""
    spread = float(np.sqrt(np.sum(np.var(x, axis=0))))
    scale = float(np.abs(x).max()) if x.size else 0.0
    return spread > max(SPREAD_ABS_N, SPREAD_REL * scale)


def _pearson(x: FloatArray, y: FloatArray) -> float | None:
    """Pearson r of two force series, or None where it is undefined (fewer than 3 samples,
    or a series whose spread is below rounding noise: see `_varies`)."""
    if x.size < 3 or not (_varies(x) and _varies(y)):
        return None
    xc, yc = x - x.mean(), y - y.mean()
    denom = float(np.sqrt(np.dot(xc, xc) * np.dot(yc, yc)))
    return float(np.clip(np.dot(xc, yc) / denom, -1.0, 1.0))


def pooled_correlation(a: FloatArray, b: FloatArray) -> float | None:
    """Signed vector correlation: Σ_axes cov / √(Σ_axes var_a · Σ_axes var_b).

    One number for the whole vector that is +1 for a positively scaled copy, −1 for a
    negated one, and that a mirror of the dominant axis drives negative. None with fewer
    than 3 samples or a (near-)constant vector series (see `_varies`).
    """
    if len(a) < 3 or not (_varies(a) and _varies(b)):
        return None
    ac, bc = a - a.mean(axis=0), b - b.mean(axis=0)
    denom = float(np.sqrt(np.sum(ac * ac) * np.sum(bc * bc)))
    return float(np.clip(np.sum(ac * bc) / denom, -1.0, 1.0))


def signed_correlation(rendered: ArrayLike, contact: ArrayLike) -> dict[str, float | None]:
    """Per-axis Pearson r of rendered vs contact force (same frame), and the pooled r."""
    a, b = _pair(rendered, contact)
    out: dict[str, float | None] = {f"r_{ax}": _pearson(a[:, i], b[:, i])
                                    for i, ax in enumerate(AXES)}
    out["r_pooled"] = pooled_correlation(a, b)
    return out


def lag_search(
    rendered: ArrayLike, contact: ArrayLike, fs: float, min_lag_s: float = -0.05,
    max_lag_s: float = 0.5,
) -> dict[str, Any]:
    """The lag (rendered behind contact, s) that maximises the pooled signed correlation.

    `at_bound` says the optimum sits on an end of the window, so the true lag lies outside
    it and the figure is a bound, not a measurement.
    """
    a, b = _pair(rendered, contact)
    n = len(a)
    lo, hi = round(min_lag_s * fs), round(max_lag_s * fs)
    lo, hi = max(lo, -(n - 3)), min(hi, n - 3)
    best_r: float | None = None
    best = lo
    for lag in range(lo, hi + 1):
        if lag >= 0:
            r = pooled_correlation(a[lag:], b[: n - lag])
        else:
            r = pooled_correlation(a[: n + lag], b[-lag:])
        if r is not None and (best_r is None or r > best_r):
            best_r, best = r, lag
    return {"r": best_r, "lag_s": best / fs if best_r is not None else None,
            "at_bound": best_r is not None and best in (lo, hi),
            "window_s": [lo / fs, hi / fs]}


def contact_events(
    contact_norm: ArrayLike, fs: float, on: float = 1.0, merge_gap_s: float = 0.1,
    min_event_s: float = 0.1,
) -> list[tuple[int, int]]:
    """Contact events as [start, end) sample ranges where the contact exceeds `on`.

    Gaps shorter than `merge_gap_s` (a bounce, a stick-slip) join their neighbours; events
    shorter than `min_event_s` are dropped.
    """
    above = np.asarray(contact_norm, dtype=float) > on
    edges = np.diff(np.concatenate([[0], above.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    events: list[list[int]] = []
    gap = round(merge_gap_s * fs)
    for s, e in zip(starts, ends, strict=True):
        if events and s - events[-1][1] < gap:
            events[-1][1] = int(e)
        else:
            events.append([int(s), int(e)])
    return [(s, e) for s, e in events if e - s >= round(min_event_s * fs)]


def _summary(delays: list[float | None]) -> dict[str, Any]:
    seen = [d for d in delays if d is not None]
    return {
        "median_s": float(np.median(seen)) if seen else None,
        "max_s": float(np.max(seen)) if seen else None,
        "per_event_s": delays,
        "missed": len(delays) - len(seen),
    }


def onset_release(
    rendered_norm: ArrayLike, contact_norm: ArrayLike, fs: float,
    events: list[tuple[int, int]], rendered_on: float = 0.5,
) -> dict[str, Any]:
    """Per event: onset delay (contact > on → rendered > `rendered_on`) and release delay
    (contact back below on → rendered back below `rendered_on`).

    The onset is searched up to the event's end, the release up to the next event's start
    (or the run's end); one not found there is None and counted as missed. A cue already on
    when contact begins has onset 0; that it was on without contact is the free-motion
    figure's business.
    """
    f = np.asarray(rendered_norm, dtype=float)
    felt = f > rendered_on
    onsets: list[float | None] = []
    releases: list[float | None] = []
    for k, (s, e) in enumerate(events):
        hit = np.flatnonzero(felt[s:e])
        onsets.append(float(hit[0]) / fs if hit.size else None)
        stop = events[k + 1][0] if k + 1 < len(events) else len(f)
        gone = np.flatnonzero(~felt[e:stop])
        releases.append(float(gone[0]) / fs if gone.size else None)
    return {"events": len(events), "onset": _summary(onsets), "release": _summary(releases)}


def in_contact_fidelity(
    rendered: ArrayLike, contact: ArrayLike, cap: float, on: float = 1.0,
    up_to: float = 40.0, cap_margin: float = 0.98, *, fs: float | None = None,
    min_s: float = 0.5,
) -> dict[str, Any]:
    """Does the cue grow with the contact? Over in-contact samples with on < |contact| ≤ up_to:

    the rendered force's component along the contact force (signed: a cue pointing away from
    the contact counts negative) against the contact's magnitude — Pearson r and the least-
    squares slope (N rendered per N contact) over the samples below the cap — and the share
    of samples at the cap. `share_at_cap_all` counts every in-contact sample, any force.

    r and slope need at least `min_s` seconds of samples below the cap (round(min_s·fs)):
    a few samples of a touch-down give an r that says nothing about proportionality. Short
    of that they are None and `r_reason` says why. Without `fs` the duration cannot be
    checked and only the 3 samples any r needs are required (`min_samples` says which).
    """
    a, b = _pair(rendered, contact)
    cn = _norm(b)
    in_contact = cn > on
    in_range = in_contact & (cn <= up_to)
    saturated = _norm(a) >= cap_margin * cap
    along = np.einsum("ij,ij->i", a, b) / np.maximum(cn, 1e-12)
    use = in_range & ~saturated
    used = int(use.sum())
    min_samples = 3 if fs is None else max(3, round(min_s * fs))
    r, slope, reason = None, None, None
    if used < min_samples:
        span = "" if fs is None else f" ({used / fs:g} s); need >= {min_s:g} s"
        reason = f"only {used} in-contact samples below the cap{span}"
        if fs is None:
            reason += f"; need >= {min_samples}"
    else:
        r = _pearson(along[use], cn[use])
        if r is None:
            reason = "the rendered component or the contact force is constant over the samples"
        else:
            x, y = cn[use] - cn[use].mean(), along[use] - along[use].mean()
            slope = float(np.dot(x, y) / np.dot(x, x))
    return {
        "r": r,
        "slope_N_per_N": slope,
        "r_reason": reason,
        "share_at_cap": float(saturated[in_range].mean()) if in_range.any() else None,
        "share_at_cap_all": float(saturated[in_contact].mean()) if in_contact.any() else None,
        "samples": int(in_range.sum()),
        "samples_used": used,
        "min_samples": min_samples,
        "contact_max_N": float(cn.max()),
    }


def cue_direction(rendered: ArrayLike, contact: ArrayLike, contact_on: float = 1.0,
                  rendered_on: float = 0.5) -> dict[str, Any]:
    """The angle (degrees) between the rendered cue and the contact force, over the samples
    where both are on (|contact| > `contact_on`, |rendered| > `rendered_on`): 0° points the
    way the contact pushes, 180° straight against it. Median and 95th percentile, or None
    with `reason` where there are no such samples (a cue too weak to have a direction)."""
    a, b = _pair(rendered, contact)
    an, bn = _norm(a), _norm(b)
    both = (bn > contact_on) & (an > rendered_on)
    out: dict[str, Any] = {"angle_median_deg": None, "angle_p95_deg": None,
                           "samples": int(both.sum()), "reason": None}
    if not both.any():
        out["reason"] = (f"no sample with contact above {contact_on:g} N and the cue above "
                         f"{rendered_on:g} N")
        return out
    cos = np.einsum("ij,ij->i", a[both], b[both]) / (an[both] * bn[both])
    angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    out.update(angle_median_deg=float(np.median(angle)),
               angle_p95_deg=float(np.percentile(angle, 95)))
    return out


def free_motion_force(rendered: ArrayLike, in_contact: ArrayLike,
                      near_contact: ArrayLike | None = None) -> dict[str, Any]:
    """Rendered force over every sample without contact: rms, 95th percentile and maximum;
    and the rms away from contact (outside `near_contact`), which leaves out the tail a cue
    keeps after lift-off while the follower catches up."""
    a = _vectors(rendered, "rendered")
    free = ~np.asarray(in_contact, dtype=bool)
    f = _norm(a)
    away = free if near_contact is None else free & ~np.asarray(near_contact, dtype=bool)
    out: dict[str, Any] = {"samples": int(free.sum()), "rms_N": None, "p95_N": None,
                           "max_N": None, "rms_away_N": None}
    if free.any():
        out.update(rms_N=_rms(f[free]), p95_N=float(np.percentile(f[free], 95)),
                   max_N=float(f[free].max()))
    if away.any():
        out["rms_away_N"] = _rms(f[away])
    return out


def _rms(x: FloatArray) -> float:
    return float(np.sqrt(np.mean(x * x)))


def _near(events: list[tuple[int, int]], n: int, reach: int) -> NDArray[np.bool_]:
    mask = np.zeros(n, dtype=bool)
    for s, e in events:
        mask[max(0, s - reach):min(n, e + reach)] = True
    return mask


def weight_discrimination(
    masses_kg: ArrayLike, downward_force_N: ArrayLike, step_N: float = 0.2
) -> dict[str, Any]:
    """Rendered downward force per kg of payload, and the smallest mass step it resolves.

    `downward_force_N[i]` is the mean rendered force along gravity while holding
    `masses_kg[i]`. The slope is a least-squares fit; the smallest step is the mass change
    that moves the cue by `step_N` (None if the cue does not grow with mass: a cue that
    pushes the hand up under a heavier load has a negative slope). `span_N` is the
    difference between the heaviest and the lightest payload's force.
    """
    m = np.asarray(masses_kg, dtype=float)
    f = np.asarray(downward_force_N, dtype=float)
    if m.shape != f.shape or m.ndim != 1 or m.size < 2 or np.ptp(m) == 0:
        raise ValueError("need at least two distinct masses, each with one force")
    slope = float(np.polyfit(m, f, 1)[0])
    order = np.argsort(m)
    return {
        "slope_N_per_kg": slope,
        "span_N": float(f[order[-1]] - f[order[0]]),
        "min_step_kg": step_N / slope if slope > 0 else None,
        "masses_kg": m.tolist(),
        "force_N": f.tolist(),
        "step_N": step_N,
    }


def contact_axes(contact: ArrayLike, on: float = 1.0, share: float = 0.2) -> list[str]:
    """The axes that carry contact: over in-contact samples (|contact| > `on`), an axis whose
    rms is at least `share` of the contact norm's (a press: z; a drag: z and the drag's axis).
    The direction targets hold on these; an axis with next to no contact has no sign to get
    right."""
    b = _vectors(contact, "contact")
    norm = _norm(b)
    inside = norm > on
    if not inside.any():
        return []
    rms = np.sqrt(np.mean(b[inside] ** 2, axis=0))
    total = float(np.sqrt(np.mean(norm[inside] ** 2)))
    return [axis for axis, r in zip(AXES, rms, strict=True) if r >= share * total]


def reference_cues(rendered: ArrayLike, contact: ArrayLike,
                   params: CueParams | None = None) -> dict[str, FloatArray]:
    """What a cue must beat, made from the run's own cue so that only one property differs:
    "on/off" is felt when and where the cue is (same onset, release and direction) but always
    at 0.97 of the cap, so it says "touching", not "how hard"; "mirrored <axis>" is the cue
    with one contact-carrying axis flipped, the same magnitudes pointing the wrong way."""
    p = params or CueParams()
    a, b = _pair(rendered, contact)
    norm = _norm(a)
    felt = norm > p.rendered_on
    on_off = np.zeros_like(a)
    on_off[felt] = 0.97 * p.cap * a[felt] / norm[felt, None]
    out = {"on/off": on_off}
    for axis in contact_axes(b, p.contact_on, p.contact_axis_share):
        mirrored = a.copy()
        mirrored[:, AXES.index(axis)] *= -1.0
        out[f"mirrored {axis}"] = mirrored
    return out


def cue_report(rendered: ArrayLike, contact: ArrayLike, fs: float,
               params: CueParams | None = None) -> dict[str, Any]:
    """Every per-run cue figure for one logged run (both forces in the robot's base frame)."""
    p = params or CueParams()
    a, b = _pair(rendered, contact)
    cn = _norm(b)
    events = contact_events(cn, fs, p.contact_on, p.merge_gap_s, p.min_event_s)
    return {
        "signed_correlation": signed_correlation(a, b),
        "contact_axes": contact_axes(b, p.contact_on, p.contact_axis_share),
        "timing": onset_release(_norm(a), cn, fs, events, p.rendered_on),
        "fidelity": in_contact_fidelity(a, b, p.cap, p.contact_on, p.proportional_up_to,
                                        p.cap_margin, fs=fs, min_s=p.min_fidelity_s),
        "direction": cue_direction(a, b, p.contact_on, p.rendered_on),
        "free_motion": free_motion_force(a, cn > p.contact_on,
                                         _near(events, len(a), round(p.settle_s * fs))),
        "lag": lag_search(a, b, fs, p.min_lag_s, p.max_lag_s),
        "event_times_s": [[s / fs, e / fs] for s, e in events],
        "params": {**p.as_dict(), "fs": fs, "frame": "robot base",
                   "fidelity_on": "rendered component along the contact force"},
    }
