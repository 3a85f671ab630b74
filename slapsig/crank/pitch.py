"""Tooth-pitch (per-tooth spacing) correction of an encoder wheel, learned over its revolutions.

No wheel is cut perfectly: its teeth are a fraction of a percent off their
nominal pitch, and the gap of a missing-tooth wheel (60-2) is often several
percent off its nominal ``missing_teeth + 1`` pitches.  Taken as nominal,
these errors show as speed spikes at every revolution (real 60-2 wheels give
+-9 % at the gap), and as angle errors of a fraction of a degree.  The
correction is the standard one of crank-angle analysis: the errors repeat
every revolution while the speed changes smoothly, so each tooth slot's true
span is learned as the mean over the revolutions of its interval against a
smooth local speed.

:func:`learn_pitch`, in one pass over the edges at their nominal angles (a
second pass with the corrected angles drifts along the patterns that speed
and pitch share, which no single recording separates):

1. the local rate ``dt/dtheta`` at each edge from quadratic fits of the edge
   times against the (corrected) angle over :data:`WINDOW_DEG` before it,
   and over as much after it: one-sided, so that the fits for an interval
   (the gap above all) do not span it, and exact for a speed changing
   linearly;
2. each interval's true span = its duration over the mean of the rates at
   its two ends (the trapezoid rule);
3. each slot's span = the mean over the revolutions of its regular intervals
   (repaired ones left out); the spans normalised to one revolution.

The correction is applied when the wheel's errors stand out of the edge-
timing noise (:data:`SIGNIFICANCE`: the chi-square of the slots' deviations
from nominal over their standard errors), when the two halves of the record
learn the same errors (:data:`REPEATABILITY`, the correlation of their
deviations: a wheel's errors repeat, noise does not, nor does the pattern of
sampling quantisation once the speed varies), when some slot is off by
:data:`MIN_ERROR` or more and by :data:`MIN_SAMPLES` samples or more,
and when at least :data:`MIN_REVOLUTIONS` revolutions were seen.  A perfect wheel (a synthetic one) is left as it is.

Smooth, low-order patterns of pitch error (an eccentric wheel) cannot be
told from speed fluctuations in one recording and stay in the speed; what
the correction removes is what changes from tooth to tooth, the gap first.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

__all__ = [
    "ToothPitch",
    "learn_pitch",
    "corrected_positions",
    "WINDOW_DEG",
    "MIN_REVOLUTIONS",
    "SIGNIFICANCE",
    "REPEATABILITY",
    "MIN_ERROR",
    "MIN_SAMPLES",
]

#: Reach of each one-sided speed fit in degrees: short enough that a quadratic
#: follows the speed (orders up to ~5 per revolution), long enough to average
#: the neighbouring teeth's own errors.
WINDOW_DEG = 24.0
#: Revolutions needed to learn the pitch (each slot's mean and its scatter).
MIN_REVOLUTIONS = 4
#: The correction is applied when the chi-square of the slots' deviations
#: exceeds its expectation (the number of slots K) by this many of its
#: standard deviations sqrt(2 K).
SIGNIFICANCE = 6.0
#: Correlation the two halves' deviations from nominal must reach for the correction to be applied.
REPEATABILITY = 0.8
#: The correction is applied only when some slot is at least this far off its
#: nominal pitch (relatively): a wheel within 0.5 % everywhere gains a few
#: hundredths of a degree at most.
MIN_ERROR = 0.005
#: ... and by at least this many samples: edge detection on sharp edges does
#: not resolve less, and at a constant speed its quantisation repeats every
#: revolution like a wheel's error would.
MIN_SAMPLES = 1.5


@dataclass(frozen=True)
class ToothPitch:
    """A wheel's learned tooth pitch.

    Attributes
    ----------
    span : ndarray, shape (pulses_per_rev,)
        True span, in nominal tooth pitches, of the interval that starts at
        each tooth position of the wheel (counted from the decode's first
        edge, modulo ``pulses_per_rev``); 0 at positions inside a gap.
        Sums to ``pulses_per_rev``.
    nominal : ndarray
        The nominal spans (1, ``missing_teeth + 1`` at the gap, 0 inside it).
    n_revolutions : int
        Revolutions the spans were learned over.
    chi2, dof : float, int
        Chi-square of the deviations from nominal over their standard errors,
        and the number of slots.
    repeatability : float
        Correlation of the deviations learned from the two halves of the record
        (NaN with too few revolutions).
    applied : bool
        Whether the correction is applied (significant and enough revolutions).
    """

    span: np.ndarray
    nominal: np.ndarray
    n_revolutions: int
    chi2: float
    dof: int
    repeatability: float
    applied: bool

    @property
    def max_error(self) -> float:
        """Largest relative deviation of a slot's span from nominal."""
        used = self.nominal > 0
        return float(np.max(np.abs(self.span[used] / self.nominal[used] - 1.0))) if used.any() else 0.0


def corrected_positions(position: np.ndarray, span: np.ndarray, nominal: np.ndarray) -> np.ndarray:
    """Corrected angle, in nominal pitches, of tooth positions ``position`` (from
    the first edge; fractional ones, and those inside a gap, interpolated
    linearly between the slots' starts): whole revolutions plus the
    cumulative true spans within one."""
    ppr = span.size
    starts = np.flatnonzero(nominal > 0)
    knots = np.concatenate((starts, [starts[0] + ppr]))
    values = np.concatenate(([0.0], np.cumsum(span[starts])))
    x = np.asarray(position, dtype=np.float64) - starts[0]
    rev = np.floor(x / ppr)
    return rev * ppr + np.interp(x - rev * ppr + starts[0], knots, values) - values[0] + starts[0]


def _one_sided_rates(
    theta: np.ndarray, t: np.ndarray, single: np.ndarray, w: int, chunk: int = 1 << 17
) -> tuple[np.ndarray, np.ndarray]:
    """``dt/dtheta`` at each edge from quadratic least-squares fits to the
    edges before it (up to ``w`` of them), and to those after it, stopping at
    any interval that is not a single tooth (``single``: a gap, a repaired
    pulse), so that no fit spans a gap; NaN where fewer than four edges are
    left.  One-sided, so that no fit spans the interval it is used for."""
    n = t.size
    barrier = np.concatenate(([0], np.cumsum(~single)))  # intervals that are not single teeth, before each edge
    out = []
    for sign in (-1, 1):
        rate = np.full(n, np.nan)
        for a in range(0, n, chunk):
            i = np.arange(a, min(n, a + chunk))
            j = i[:, None] + sign * np.arange(w + 1)[None, :]
            inside = (j >= 0) & (j < n)
            jc = np.clip(j, 0, n - 1)
            wt = (inside & (barrier[jc] == barrier[i][:, None])).astype(np.float64)
            x = (theta[jc] - theta[i][:, None]) * wt
            y = (t[jc] - t[i][:, None]) * wt
            sx = [np.sum(wt * x**p, axis=1) for p in range(5)]
            sy = [np.sum(wt * y * x**p, axis=1) for p in range(3)]
            ok = sx[0] >= 4
            m = np.stack([np.stack([sx[r + c] for c in range(3)], axis=-1) for r in range(3)], axis=-2)
            m[~ok] = np.eye(3)
            coef = np.linalg.solve(m, np.stack(sy, axis=-1)[..., None])[..., 0]
            rate[i[ok]] = coef[ok, 1]
        out.append(rate)
    return out[0], out[1]


def _slot_means(
    t: np.ndarray, theta: np.ndarray, base: np.ndarray, regular: np.ndarray, ppr: int, step_deg: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean span, its standard error and the count of each slot's regular
    intervals: an interval's span is its duration over the mean of the rates
    at its two ends (the trapezoid rule, exact for a rate changing linearly),
    each from a fit on its own side (module notes)."""
    w = max(int(round(WINDOW_DEG / step_deg)), 3)
    left, right = _one_sided_rates(theta, t, np.diff(base) == 1, w)
    # at an interval's start the rate from before it, at its end from after it (the other side where a gap stops one)
    start = np.where(np.isfinite(left[:-1]), left[:-1], right[:-1])
    end = np.where(np.isfinite(right[1:]), right[1:], left[1:])
    rho = np.diff(t) / (0.5 * (start + end))
    slot = base[:-1] % ppr
    sel = regular & np.isfinite(rho)
    cnt = np.bincount(slot[sel], minlength=ppr).astype(np.float64)
    s1 = np.bincount(slot[sel], weights=rho[sel], minlength=ppr)
    s2 = np.bincount(slot[sel], weights=rho[sel] ** 2, minlength=ppr)
    mean = np.divide(s1, cnt, out=np.zeros(ppr), where=cnt > 0)
    var = np.divide(s2 - cnt * mean**2, cnt - 1, out=np.zeros(ppr), where=cnt > 1)
    se = np.sqrt(np.maximum(var, 0.0) / np.maximum(cnt, 1.0))
    return mean, se, cnt


def learn_pitch(edge_times: np.ndarray, base: np.ndarray, ppr: int, fs: float | None = None) -> ToothPitch | None:
    """Learn the tooth pitch of a decoded wheel (module notes).

    Parameters
    ----------
    edge_times : ndarray
        Times of the kept edges in s.
    base : ndarray of int
        Their tooth positions counted from the first edge (consecutive ones
        differ by 1, by ``missing_teeth + 1`` at the gap, more at a repaired
        missing pulse).
    ppr : int
        Tooth positions per revolution.
    fs : float, optional
        The encoder's sample rate: the correction is applied only where some
        slot is off by :data:`MIN_SAMPLES` samples or more, which edge
        detection on sharp edges resolves (a pattern of quantisation that
        repeats every revolution at a constant speed is not the wheel's).

    Returns
    -------
    ToothPitch or None
        None when fewer than two revolutions of edges are there.
    """
    t = np.asarray(edge_times, dtype=np.float64)
    base = np.asarray(base, dtype=np.int64)
    n_rev = int((base[-1] - base[0]) // ppr)
    if n_rev < 2 or t.size < 3 * ppr // 2:
        return None
    steps = np.diff(base)
    slot = base[:-1] % ppr
    # each slot's regular span: the most common of its intervals (a repaired missing pulse spans more)
    nominal = np.zeros(ppr)
    for j in np.unique(slot):
        vals, counts = np.unique(steps[slot == j], return_counts=True)
        nominal[j] = vals[np.argmax(counts)]
    regular = steps == nominal[slot]
    # positions inside a gap start no interval of their own
    covered = np.zeros(ppr, dtype=bool)
    for j in np.flatnonzero(nominal > 0):
        covered[(j + np.arange(int(nominal[j]))) % ppr] = True
    if not covered.all() or abs(nominal.sum() - ppr) > 0.5:
        return None  # an inconsistent layout: leave the wheel as it is
    span, se, cnt = _learn(t, base, regular, nominal, ppr)
    used = (nominal > 0) & (cnt > 1) & (se > 0)
    z = (span[used] - nominal[used]) / se[used]
    chi2, dof = float(np.sum(z**2)), int(used.sum())
    rep = _repeatability(t, base, regular, nominal, ppr, n_rev)
    result = ToothPitch(span, nominal, n_rev, chi2, dof, rep, False)
    applied = (
        n_rev >= MIN_REVOLUTIONS
        and dof > 0
        and chi2 > dof + SIGNIFICANCE * np.sqrt(2.0 * dof)
        and bool(rep >= REPEATABILITY)
        and result.max_error >= MIN_ERROR
        and _largest_shift_samples(result, t, base, fs) >= MIN_SAMPLES
    )
    return dataclasses.replace(result, applied=bool(applied))


def _largest_shift_samples(pitch: ToothPitch, t: np.ndarray, base: np.ndarray, fs: float | None) -> float:
    """The largest slot deviation from nominal in samples (infinite without a sample rate)."""
    if fs is None or not fs > 0:
        return float("inf")
    used = pitch.nominal > 0
    samples_per_pitch = (t[-1] - t[0]) / (base[-1] - base[0]) * fs
    return float(np.max(np.abs(pitch.span[used] - pitch.nominal[used]))) * samples_per_pitch


def _learn(
    t: np.ndarray, base: np.ndarray, regular: np.ndarray, nominal: np.ndarray, ppr: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Slot spans normalised to one revolution, their standard errors and counts."""
    mean, se, cnt = _slot_means(t, base.astype(np.float64), base, regular, ppr, 360.0 / ppr)
    new = np.where((nominal > 0) & (cnt > 0), mean, nominal)
    return new * (ppr / new.sum()), se, cnt


def _repeatability(
    t: np.ndarray, base: np.ndarray, regular: np.ndarray, nominal: np.ndarray, ppr: int, n_rev: int
) -> float:
    """Correlation of the slots' deviations from nominal learned from each half of the record."""
    if n_rev < MIN_REVOLUTIONS:
        return float("nan")
    cut = int(np.searchsorted(base, base[0] + (n_rev // 2) * ppr))
    halves = [(slice(0, cut + 1), slice(0, cut)), (slice(cut, None), slice(cut, None))]
    dev = []
    for edges, ivals in halves:
        span, _, cnt = _learn(t[edges], base[edges], regular[ivals], nominal, ppr)
        dev.append(np.where(cnt > 0, span - nominal, 0.0))
    used = nominal > 0
    a, b = dev[0][used], dev[1][used]
    if np.std(a) == 0 or np.std(b) == 0:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])
