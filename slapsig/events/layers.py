"""Trigger layers of the slap-event detector, on plain arrays (ObsPy style).

The detector is built from small layers that each take and return arrays,
so that each can be tested and replaced on its own:

1. a *characteristic function* ``cf``: the scale-averaged CWT band power of
   a channel (:func:`slapsig.signal.wavelets.band_power`), usually decimated;
2. a *robust background* (:func:`background`): the band power that is
   always there, which must not trigger.  Stationary tones and broadband
   noise are followed by a running low quantile over time; the floor that
   repeats every cycle at the same crank angle (combustion noise, say) by
   :func:`cycle_floor`, the per-crank-angle median across cycles with the
   narrow peaks (the events themselves, which also repeat) opened away;
3. *triggers* with hysteresis on the ratio ``cf / background``
   (:func:`trigger_onset`, as ObsPy's), split at troughs into single events
   that keep a minimum separation (:func:`pick_events`), and split again
   where a sharper characteristic function (the sub-bands of good time
   resolution alone) shows two maxima that the smooth one merged
   (:func:`split_picks`);
4. an *onset* refined on the full-resolution band-passed waveform by the
   AIC picker (:func:`aic_onset`; Maeda 1985, as in ObsPy's ``aic_simple``),
   because the wavelet's time spread (about 1.3 ms at 1 kHz for omega0 = 8)
   blurs the band power's rise;
5. the *noise* power around each event with the triggered samples masked
   out (:func:`masked_running_mean`), for the event's SNR.

Event attribution, labels and features live in :mod:`slapsig.events`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage, signal

from slapsig.errors import SignalError

__all__ = [
    "CycleFloor",
    "Background",
    "Picks",
    "running_quantile",
    "CyclePhases",
    "cycle_phases",
    "cycle_floor",
    "background",
    "trigger_onset",
    "pick_events",
    "split_picks",
    "envelope_power",
    "aic",
    "aic_onset",
    "refine_onsets",
    "masked_running_mean",
]


@dataclass(frozen=True)
class CycleFloor:
    """The band-power floor that repeats every cycle, against crank angle.

    Attributes
    ----------
    crank_deg : ndarray
        Bin centres in [0, 720).
    floor : ndarray
        The floor's shape: ``level`` normalised to median 1.
    level : ndarray
        The pooled quantile at each angle (units of ``cf``).
    n_cycles : int
        Complete cycles that went into the median.
    window_deg : float
        Width of the angle window.
    """

    crank_deg: np.ndarray
    floor: np.ndarray
    level: np.ndarray
    n_cycles: int
    window_deg: float

    def at(self, crank_deg: np.ndarray) -> np.ndarray:
        """The floor shape at (unwrapped) crank angles."""
        return np.interp(np.mod(crank_deg, 720.0), self.crank_deg, self.floor, period=720.0)


@dataclass(frozen=True)
class Background:
    """Robust background of a characteristic function.

    Attributes
    ----------
    level : ndarray
        Background level per sample of ``cf`` (same units): the running
        ``quantile`` of ``cf / shape`` times ``shape``.
    shape : ndarray
        Cycle-floor shape per sample (ones without a cycle floor).
    quantile : float
        Quantile of the noise that ``level`` tracks (a low one, so that
        events occupying up to ``1 - quantile`` of the time do not lift it).
    window_s : float
        Running window in s.
    cycle_floor : CycleFloor or None
        The cycle floor used, if any.
    """

    level: np.ndarray
    shape: np.ndarray
    quantile: float
    window_s: float
    cycle_floor: CycleFloor | None


@dataclass(frozen=True)
class Picks:
    """Events picked on a characteristic function (indices into ``cf``).

    Attributes
    ----------
    peak : ndarray of int
        Index of each event's band-power maximum.
    start, stop : ndarray of int
        Event extent ``[start, stop)``: where the ratio rose above / fell
        below the off threshold, or the trough that splits it from a
        neighbour.
    ratio_db : ndarray
        ``10 log10(cf / background)`` at each peak.
    """

    peak: np.ndarray
    start: np.ndarray
    stop: np.ndarray
    ratio_db: np.ndarray

    def __len__(self) -> int:
        return int(self.peak.size)


def _as_cf(cf: np.ndarray) -> np.ndarray:
    cf = np.asarray(cf, dtype=np.float64)
    if cf.ndim != 1 or cf.size < 3:
        raise SignalError(f"characteristic function must be 1-D with at least 3 samples, got shape {cf.shape}")
    if not np.all(np.isfinite(cf)) or np.any(cf < 0):
        raise SignalError("characteristic function (band power) must be finite and non-negative")
    return cf


def _row_quantile(rows: np.ndarray, q: float) -> np.ndarray:
    """``q``-quantile of each row ignoring NaN (linear interpolation, as
    numpy's default), vectorised: ``np.nanquantile`` along an axis loops in
    Python over the rows."""
    srt = np.sort(rows, axis=1)  # NaN last
    k = np.sum(~np.isnan(rows), axis=1)
    pos = q * (k - 1)
    lo = np.floor(pos).astype(np.int64)
    hi = np.minimum(lo + 1, k - 1)
    frac = pos - lo
    r = np.arange(rows.shape[0])
    return srt[r, lo] * (1.0 - frac) + srt[r, hi] * frac


def running_quantile(
    x: np.ndarray, window: int, q: float = 0.2, *, blocks: int = 8, mask: np.ndarray | None = None
) -> np.ndarray:
    """Running ``q``-quantile of ``x`` over ``window`` samples, in O(N).

    The quantile is taken in blocks of ``window / blocks`` samples, the
    running median of ``blocks`` neighbouring block quantiles is interpolated
    back to every sample.  This approximates the exact running quantile,
    robust in the same way (a few blocks filled by events do not move it),
    at the cost of one partition of the data instead of one per sample.
    Samples where ``mask`` is True are left out; blocks left empty take the
    value of their neighbours.
    """
    x = np.asarray(x, dtype=np.float64)
    n = x.size
    if not 0.0 < q < 1.0:
        raise SignalError(f"quantile {q!r} must lie strictly between 0 and 1")
    blk = max(1, int(window) // max(1, blocks))
    nb = -(-n // blk)
    padded = np.full(nb * blk, np.nan)
    padded[:n] = x if mask is None else np.where(mask, np.nan, x)
    rows = padded.reshape(nb, blk)
    ok = ~np.all(np.isnan(rows), axis=1)
    if not np.any(ok):
        return np.full(n, float(np.quantile(x, q)))
    bq = np.full(nb, np.nan)
    bq[ok] = _row_quantile(rows[ok], q)
    if not np.all(ok):
        bq = np.interp(np.arange(nb), np.flatnonzero(ok), bq[ok])
    k = min(nb, max(1, blocks)) | 1  # odd, so that the median is a block value
    smooth = ndimage.median_filter(bq, size=k, mode="nearest")
    centres = np.arange(nb) * blk + (np.minimum(blk, n - np.arange(nb) * blk) - 1) / 2.0
    return np.interp(np.arange(n), centres, smooth)


@dataclass(frozen=True, eq=False)
class CyclePhases:
    """Samples of the complete cycles ordered by their angle in the cycle.

    What :func:`cycle_floor` needs of the crank angle and the mask alone,
    made once (:func:`cycle_phases`) for every characteristic function on
    the same samples.

    Attributes
    ----------
    crank_deg : ndarray
        The unwrapped crank angle of every sample.
    mask : ndarray of bool or None
        Samples left out.
    n_cycles : int
        Complete cycles.
    index : ndarray of int
        Indices of the samples of the complete cycles not masked, in order
        of their angle in the cycle.
    phase : ndarray
        Their angles in the cycle, sorted, thrice (-720, +0, +720 deg) so
        that windows wrap around the cycle.
    """

    crank_deg: np.ndarray
    mask: np.ndarray | None
    n_cycles: int
    index: np.ndarray
    phase: np.ndarray


def cycle_phases(crank_deg: np.ndarray, mask: np.ndarray | None = None) -> CyclePhases:
    """The :class:`CyclePhases` of samples at unwrapped crank angles ``crank_deg``
    (0 = firing TDC), leaving out those where ``mask`` is True."""
    a = np.asarray(crank_deg, dtype=np.float64)
    cyc = np.floor(a / 720.0).astype(np.int64)
    first = cyc[0] + (1 if a[0] > 720.0 * cyc[0] + 1e-9 else 0)
    last = cyc[-1] - 1  # the cycle holding the last sample is not complete
    sel = (cyc >= first) & (cyc <= last)
    if mask is not None:
        sel &= ~np.asarray(mask, dtype=bool)
    idx = np.flatnonzero(sel)
    ph = np.mod(a[idx], 720.0)
    order = np.argsort(ph, kind="stable")
    ps = ph[order]
    return CyclePhases(crank_deg, mask, int(last - first + 1), idx[order], np.concatenate([ps - 720.0, ps, ps + 720.0]))


def cycle_floor(
    cf: np.ndarray,
    crank_deg: np.ndarray,
    *,
    mask: np.ndarray | None = None,
    bin_deg: float = 4.0,
    window_deg: float = 90.0,
    quantile: float = 0.2,
    min_cycles: int = 3,
    iterations: int = 2,
    phases: CyclePhases | None = None,
) -> CycleFloor | None:
    """The per-crank-angle floor of ``cf`` that repeats every cycle.

    At each angle, the ``quantile`` of all ``cf`` samples of the complete
    cycles within ``window_deg / 2`` of it, pooled across cycles (the
    samples where ``mask`` is True, the events of a first pass, left out).
    Slap events repeat every cycle at nearly the same angle too, so a plain
    per-angle median across cycles would make them floor; a low quantile
    over a window several events wide leaves them out as long as events fill
    less than ``1 - quantile`` of it.  The floor follows stroke-scale changes
    (e.g. a power and exhaust stroke louder than intake and compression);
    within about half a window of a sharp edge of such a change it lies
    between the two levels.

    Parameters
    ----------
    cf : ndarray
        Characteristic function (band power), one value per sample.
    crank_deg : ndarray
        Unwrapped crank angle of each ``cf`` sample (0 = firing TDC).
    mask : ndarray of bool, optional
        Samples to leave out (events).
    bin_deg : float
        Angle step of the floor.
    window_deg : float
        Width of the angle window.
    quantile : float
        Quantile of the pooled samples (the same as the time background's).
    min_cycles : int
        Fewest complete cycles for a floor; with fewer, ``None``.
    iterations : int
        Passes; each takes the quantile of ``cf`` over the floor of the pass
        before, which removes the bias of a window on a slope of the floor.
    phases : CyclePhases, optional
        ``cycle_phases(crank_deg, mask)`` made once for several functions on
        the same samples (the sort by angle is most of the work).

    Returns
    -------
    CycleFloor or None
    """
    cf = _as_cf(cf)
    a = np.asarray(crank_deg, dtype=np.float64)
    if a.shape != cf.shape:
        raise SignalError(f"crank angle has {a.shape} samples, cf {cf.shape}; give one angle per sample")
    if phases is None:
        phases = cycle_phases(a, mask)
    elif phases.crank_deg is not crank_deg or phases.mask is not mask:
        raise SignalError(
            "phases were made for another crank angle or mask; make them with cycle_phases(crank_deg, mask)"
        )
    nbins = max(1, int(round(720.0 / bin_deg)))
    width = 720.0 / nbins
    if phases.n_cycles < min_cycles:
        return None
    ps2 = phases.phase
    ps = ps2[ps2.size // 3 : 2 * (ps2.size // 3)]
    vs = cf[phases.index]
    centres = (np.arange(nbins) + 0.5) * width
    half = min(window_deg, 720.0) / 2.0
    lo = np.searchsorted(ps2, centres - half, side="left")
    hi = np.searchsorted(ps2, centres + half, side="left")
    min_n = 3 * phases.n_cycles
    level = np.ones(nbins)
    for _ in range(max(1, iterations)):
        # each pass takes the quantile of cf over the previous pass's floor,
        # so that a window on a slope of the floor no longer leans to its low side
        prev = np.interp(ps, centres, level, period=720.0)
        vn = vs / prev
        floor_q = np.full(nbins, np.nan)
        m = hi - lo
        ok = m >= min_n
        if np.any(ok):
            # a quantile of 4000 evenly strided samples is as good as of all
            # of them, and keeps long records linear in cost; all bins at
            # once, as rows padded with NaN
            step = np.maximum(1, m[ok] // 4000)
            cnt = -(-m[ok] // step)
            j = np.arange(int(cnt.max()))
            idx = lo[ok][:, None] + step[:, None] * j[None, :]
            # indices into the thrice-repeated phases wrap onto the samples
            rows = np.where(j[None, :] < cnt[:, None], vn[np.minimum(idx, 3 * vn.size - 1) % vn.size], np.nan)
            floor_q[ok] = _row_quantile(rows, quantile)
        good = np.isfinite(floor_q)
        if not np.any(good):
            return None
        floor_q = np.interp(centres, centres[good], floor_q[good], period=720.0) * level
        level = floor_q
    norm = np.median(floor_q)
    floor = floor_q / norm if norm > 0 else np.ones(nbins)
    return CycleFloor(centres, floor, floor_q, int(phases.n_cycles), float(window_deg))


def background(
    cf: np.ndarray,
    fs: float,
    *,
    crank_deg: np.ndarray | None = None,
    mask: np.ndarray | None = None,
    window_s: float = 0.03,
    quantile: float = 0.2,
    floor_bin_deg: float | None = None,
    floor_window_s: float = 4e-3,
    min_cycles: int = 3,
    phases: CyclePhases | None = None,
) -> Background:
    """Robust background of a characteristic function.

    ``level = shape(angle) * running_quantile(cf / shape(angle))``, where
    ``shape`` is the normalised :func:`cycle_floor` (when ``crank_deg`` is
    given and at least ``min_cycles`` cycles are complete) and the running
    quantile follows slow changes in time: stationary tones and noise raise
    the level, not the ratio ``cf / level``.

    Parameters
    ----------
    cf : ndarray
        Characteristic function (band power).
    fs : float
        Sample rate of ``cf`` in Hz (after any decimation).
    crank_deg : ndarray, optional
        Unwrapped crank angle of each ``cf`` sample.
    mask : ndarray of bool, optional
        Samples known to hold events (a first pass), left out of both the
        cycle floor and the running quantile.
    window_s : float
        Running window in s (about a cycle).
    quantile : float
        Quantile tracked; low, so that events up to ``1 - quantile`` of the
        time do not lift the background.
    floor_bin_deg : float, optional
        Cycle-floor bin; default 2 samples of ``cf`` at the mean speed, at
        least 1 deg.
    floor_window_s : float
        Angle window of the cycle floor, in s (converted to degrees at the
        mean speed): wider than an event's band power.
    min_cycles : int
        Fewest complete cycles for a cycle floor.
    phases : CyclePhases, optional
        ``cycle_phases(crank_deg, mask)``, made once for several functions
        on the same samples (:func:`cycle_floor`).
    """
    cf = _as_cf(cf)
    if not fs > 0:
        raise SignalError(f"sample rate {fs!r} Hz must be positive")
    shape = np.ones_like(cf)
    floor = None
    if crank_deg is not None:
        a = np.asarray(crank_deg, dtype=np.float64)
        deg_per_s = (a[-1] - a[0]) / ((cf.size - 1) / fs)
        if deg_per_s > 0:
            bin_deg = floor_bin_deg or max(1.0, 2.0 * deg_per_s / fs)
            floor = cycle_floor(
                cf,
                a,
                mask=mask,
                bin_deg=bin_deg,
                window_deg=floor_window_s * deg_per_s,
                quantile=quantile,
                min_cycles=min_cycles,
                phases=phases,
            )
            if floor is not None:
                shape = np.maximum(floor.at(a), 1e-12)
    window = max(3, int(round(window_s * fs)))
    level = shape * running_quantile(cf / shape, window, quantile, mask=mask)
    tiny = np.finfo(np.float64).tiny
    return Background(np.maximum(level, tiny), shape, float(quantile), float(window_s), floor)


def trigger_onset(ratio: np.ndarray, on: float, off: float) -> np.ndarray:
    """Trigger windows with hysteresis, as ObsPy's ``trigger_onset``.

    A window opens at the first sample with ``ratio > on`` and closes at the
    first later sample with ``ratio < off``; ``off < on`` so that the window
    does not chatter.  Vectorised: the state at each sample is that of the
    last sample that was above ``on`` or below ``off``.

    Returns
    -------
    ndarray, shape (k, 2)
        ``[start, stop)`` index pairs (``stop`` is the first sample below
        ``off``, or ``len(ratio)``).
    """
    r = np.asarray(ratio, dtype=np.float64)
    if not off < on:
        raise SignalError(f"off threshold {off!r} must lie below the on threshold {on!r} (hysteresis)")
    state = np.zeros(r.size, dtype=np.int8)
    state[r > on] = 1
    state[r < off] = -1
    idx = np.where(state != 0, np.arange(r.size), -1)
    last = np.maximum.accumulate(idx)
    active = np.where(last >= 0, state[np.maximum(last, 0)] == 1, False)
    d = np.diff(active.astype(np.int8), prepend=np.int8(0), append=np.int8(0))
    return np.column_stack([np.flatnonzero(d == 1), np.flatnonzero(d == -1)])


def pick_events(
    ratio_db: np.ndarray,
    *,
    on_db: float = 9.0,
    off_db: float = 4.5,
    prominence_db: float = 3.0,
    min_separation: int = 1,
) -> Picks:
    """Single events in the hysteresis windows of ``ratio_db``.

    Each window (:func:`trigger_onset` with ``on_db``/``off_db``) is
    extended back to where the ratio last was below ``off_db``; inside, the
    maxima above ``on_db`` that stand out by ``prominence_db`` and lie at
    least ``min_separation`` samples apart (the larger wins) are events,
    split from each other at the lowest point between them.
    """
    r = np.asarray(ratio_db, dtype=np.float64)
    win = trigger_onset(r, on_db, off_db)
    empty = np.empty(0, dtype=np.int64)
    if win.shape[0] == 0:
        return Picks(empty, empty, empty, np.empty(0))
    below = np.where(r < off_db, np.arange(r.size), -1)
    last_below = np.maximum.accumulate(below)
    wstart = last_below[win[:, 0]] + 1
    wstop = win[:, 1]
    # pad so that maxima on the first/last sample are found too
    rp = np.concatenate([[-np.inf], r, [-np.inf]])
    pk, _ = signal.find_peaks(rp, height=on_db, prominence=prominence_db, distance=max(1, int(min_separation)))
    pk = pk - 1
    w = np.searchsorted(wstart, pk, side="right") - 1
    inside = (w >= 0) & (pk < wstop[np.maximum(w, 0)])
    pk, w = pk[inside], w[inside]
    start = wstart[w].copy()
    stop = wstop[w].copy()
    same = np.flatnonzero(w[1:] == w[:-1])
    for i in same:  # split neighbours sharing a window at their trough
        cut = pk[i] + int(np.argmin(r[pk[i] : pk[i + 1] + 1]))
        stop[i] = cut
        start[i + 1] = cut
    return Picks(pk.astype(np.int64), start.astype(np.int64), stop.astype(np.int64), r[pk])


def envelope_power(
    y: np.ndarray, fs: float, *, smooth_s: float = 1e-4, decimate: int = 1, block: int = 1 << 16, pad: int = 4096
) -> np.ndarray:
    """Squared Hilbert envelope of a band-passed waveform, smoothed by a
    Gaussian of ``smooth_s`` (s), every ``decimate``-th sample.

    A characteristic function of much better time resolution than the band
    power (whose wavelets last milliseconds at the low end of the band), for
    telling apart events a millisecond apart (:func:`split_picks`).  The
    analytic signal is taken by FFT in blocks of ``block`` samples with
    ``pad`` samples of overlap on each side (memory stays bounded): the
    Hilbert transformer's response decays slowly, but for a band-passed
    ``y`` the blocks join within a few 1e-3 of the mean power at the
    default ``pad`` (tested).
    """
    y = np.asarray(y, dtype=np.float64)
    n = y.size
    env = np.empty(n)
    for a in range(0, n, block):
        b = min(n, a + block)
        lo, hi = max(0, a - pad), min(n, b + pad)
        z = signal.hilbert(y[lo:hi])
        env[a:b] = (z.real**2 + z.imag**2)[a - lo : b - lo]
    if smooth_s > 0:
        env = ndimage.gaussian_filter1d(env, smooth_s * fs, mode="nearest")
    return env[:: max(1, int(decimate))].copy()  # not a view that keeps every sample


def split_picks(
    picks: Picks,
    ratio_db: np.ndarray,
    sharp_db: np.ndarray,
    *,
    on_db: float = 7.0,
    sharp_on_db: float = 5.0,
    prominence_db: float = 3.0,
    min_separation: int = 1,
) -> Picks:
    """Split picks whose extent holds two or more maxima of a sharper
    characteristic function.

    The band power of the low sub-bands spreads an event over their long
    wavelets (2.8 ms at 450 Hz for omega0 = 8), so two events a millisecond
    or two apart can make one maximum, or a maximum and a shoulder, of the
    whitened band power ``ratio_db``.  The sub-bands with short wavelets
    alone (``sharp_db``) still show them apart.  Inside each pick's extent,
    the maxima of ``sharp_db`` that reach ``sharp_on_db``, stand out by
    ``prominence_db``, lie where ``ratio_db`` is above ``on_db`` and are at
    least ``min_separation`` samples apart (the larger wins) become the
    picks, split at the lowest ``sharp_db`` between them.  A pick with fewer
    than two such maxima is kept as it is.

    Parameters
    ----------
    picks : Picks
        From :func:`pick_events` on ``ratio_db``.
    ratio_db, sharp_db : ndarray
        The characteristic function the picks were made on and the sharper
        one, both in dB over their backgrounds, on the same samples.

    Returns
    -------
    Picks
        ``ratio_db`` of the new picks is that of ``ratio_db`` at their peaks.
    """
    r = np.asarray(ratio_db, dtype=np.float64)
    q = np.asarray(sharp_db, dtype=np.float64)
    if q.shape != r.shape:
        raise SignalError(f"sharp characteristic function has {q.shape} samples, the picks' {r.shape}")
    if len(picks) == 0:
        return picks
    qp = np.concatenate([[-np.inf], q, [-np.inf]])
    cand, _ = signal.find_peaks(qp, height=sharp_on_db, prominence=prominence_db, distance=max(1, int(min_separation)))
    cand = cand - 1
    cand = cand[r[cand] > on_db]
    # candidates inside each pick's extent (extents do not overlap)
    c0 = np.searchsorted(cand, picks.start, side="left")
    c1 = np.searchsorted(cand, picks.stop, side="left")
    many = np.flatnonzero(c1 - c0 >= 2)
    if many.size == 0:
        return picks
    peak, start, stop = list(picks.peak), list(picks.start), list(picks.stop)
    for k in many[::-1]:  # from the end, so that the indices before stay valid
        inner = cand[c0[k] : c1[k]]
        cuts = [int(i + np.argmin(q[i : j + 1])) for i, j in zip(inner[:-1], inner[1:], strict=True)]
        a, b = start[k], stop[k]
        peak[k : k + 1] = list(inner)
        start[k : k + 1] = [a, *cuts]
        stop[k : k + 1] = [*cuts, b]
    pk = np.asarray(peak, dtype=np.int64)
    return Picks(pk, np.asarray(start, dtype=np.int64), np.asarray(stop, dtype=np.int64), r[pk])


def aic(x: np.ndarray) -> np.ndarray:
    """Akaike information criterion of a two-segment split at every sample.

    ``AIC(k) = k log var(x[:k]) + (n - k - 1) log var(x[k:])`` (Maeda 1985),
    from cumulative sums in O(n); the onset is its minimum.  The ends, where
    a segment holds fewer than two samples, are ``inf``.
    """
    x = np.asarray(x, dtype=np.float64)
    n = x.size
    out = np.full(n, np.inf)
    if n < 5:
        return out
    x = x - np.mean(x)
    c1 = np.cumsum(x)
    c2 = np.cumsum(x * x)
    k = np.arange(2, n - 1)
    s1a, s2a = c1[k - 1], c2[k - 1]
    s1b, s2b = c1[-1] - s1a, c2[-1] - s2a
    va = s2a / k - (s1a / k) ** 2
    vb = s2b / (n - k) - (s1b / (n - k)) ** 2
    tiny = np.finfo(np.float64).tiny * 1e6
    out[k] = k * np.log(np.maximum(va, tiny)) + (n - k - 1) * np.log(np.maximum(vb, tiny))
    return out


def aic_onset(x: np.ndarray, start: int = 0, stop: int | None = None) -> int:
    """Index (into ``x``) of the AIC onset inside ``x[start:stop]``."""
    stop = x.size if stop is None else stop
    seg = np.asarray(x[start:stop])
    if seg.size < 5:
        return int(start)
    return int(start + np.argmin(aic(seg)))


def refine_onsets(y: np.ndarray, lo: np.ndarray, hi: np.ndarray, *, chunk: int = 1024) -> np.ndarray:
    """AIC onsets of many events on one full-resolution waveform.

    Parameters
    ----------
    y : ndarray
        The band-passed waveform at full resolution.
    lo, hi : ndarray of int
        Search window ``[lo, hi)`` of each event, in samples of ``y``:
        noise before the onset and the event's rise.
    chunk : int
        Windows computed at a time (bounds memory).

    Returns
    -------
    ndarray of int
        Onset index of each event in ``y``: :func:`aic_onset` of each window,
        computed for all windows at once.
    """
    y = np.asarray(y, dtype=np.float64)
    lo = np.clip(np.asarray(lo, dtype=np.int64), 0, y.size)
    hi = np.clip(np.asarray(hi, dtype=np.int64), 0, y.size)
    out = lo.copy()
    n = hi - lo
    tiny = np.finfo(np.float64).tiny * 1e6
    # all windows at once, as rows padded to the longest (:func:`aic` row by row)
    for a in range(0, lo.size, chunk):
        sel = np.arange(a, min(lo.size, a + chunk))
        sel = sel[n[sel] >= 5]
        if sel.size == 0:
            continue
        nn = n[sel]
        j = np.arange(int(nn.max()))
        valid = j[None, :] < nn[:, None]
        x = np.where(valid, y[np.minimum(lo[sel][:, None] + j[None, :], y.size - 1)], 0.0)
        x = np.where(valid, x - (np.sum(x, axis=1) / nn)[:, None], 0.0)
        c1 = np.cumsum(x, axis=1)
        c2 = np.cumsum(x * x, axis=1)
        k = j[None, 1:].astype(np.float64)  # split after k samples, k = 1 .. L - 1
        s1a, s2a = c1[:, :-1], c2[:, :-1]
        t1, t2 = c1[np.arange(sel.size), nn - 1][:, None], c2[np.arange(sel.size), nn - 1][:, None]
        m = nn[:, None] - k
        with np.errstate(divide="ignore", invalid="ignore"):
            va = s2a / k - (s1a / k) ** 2
            vb = (t2 - s2a) / m - ((t1 - s1a) / m) ** 2
            val = k * np.log(np.maximum(va, tiny)) + (m - 1) * np.log(np.maximum(vb, tiny))
        ok = (k >= 2) & (k <= nn[:, None] - 2)
        val = np.where(ok, val, np.inf)
        out[sel] = lo[sel] + 1 + np.argmin(val, axis=1)
    return out


def masked_running_mean(x: np.ndarray, mask: np.ndarray, window: int) -> np.ndarray:
    """Running mean of ``x`` over ``window`` samples, ignoring masked samples.

    Where a whole window is masked the nearest valid mean is used; where
    everything is masked, the plain mean.
    """
    x = np.asarray(x, dtype=np.float64)
    keep = ~np.asarray(mask, dtype=bool)
    if not np.any(keep):
        return np.full(x.size, float(np.mean(x)))
    w = max(1, int(window))
    cs = np.concatenate([[0.0], np.cumsum(np.where(keep, x, 0.0))])
    cn = np.concatenate([[0], np.cumsum(keep)])
    i = np.arange(x.size)
    a = np.clip(i - w // 2, 0, x.size)
    b = np.clip(i + w - w // 2, 0, x.size)
    num = cs[b] - cs[a]
    cnt = cn[b] - cn[a]
    out = np.full(x.size, np.nan)
    good = cnt > 0
    out[good] = num[good] / cnt[good]
    if not np.all(good):
        gi = np.flatnonzero(good)
        out[~good] = np.interp(np.flatnonzero(~good), gi, out[gi])
    return out
