"""Event classes that repeat at a crank angle, found by cycle-synchronous
averaging, and their onset in every cycle.

Piston slap and valve seating come back at nearly the same crank angle
every cycle, with the same waveform (the same block modes excited the same
way) and a varying amplitude.  Three steps use this:

1. **Cycle-synchronous average** (time-synchronous averaging, TSA): each
   channel sampled at the same crank angles in every cycle
   (:func:`cycle_grid`, :func:`cycle_average`).  What repeats adds up,
   noise and what does not repeat (knock every few cycles, other cells'
   sources) falls by the square root of the number of cycles; an event
   present in every cycle is signal here, never background.
2. **Class onsets** (:func:`class_candidates`): in the average of the AR
   prediction error of each channel, band-limited, the squared envelope
   over its median; every maximum above ``z`` is a candidate, its onset the
   AIC minimum (the variance change of the prediction error) over the
   ``look`` before it.  The prediction error of one event can hold several
   maxima (modes beating): later candidates of the same event are merged in
   step 3.
3. **Per-cycle fits** (:func:`fit_classes`): in every cycle, the window of
   each candidate in the band-passed record is aligned to the average
   itself, read at that cycle's own angles of the samples (so the cycle's
   speed is accounted for), by the joint cross-correlation of the
   accelerometers (:func:`slapsig.events.onset.align`), sub-sample; the
   onset is the class onset moved by that lag.  The window runs to the next
   candidate (at least ``min_window_s``): the coherent tails of earlier
   events are in the template too.  Each channel's least-squares amplitude
   over the in-band noise of the fit gives a z-score.  Candidates that are
   the same event (:func:`merge_ghosts`) move together from cycle to cycle:
   their amplitudes (and, where the jitter is measurable, their lags)
   correlate across cycles, those of different events do not; the earliest
   of such a group is kept.

The repeatability table of the final events (:func:`repeatability`) clusters
them by angle in the cycle per side.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from scipy import signal

from slapsig.events.cf import ChannelSignals, envelope_power
from slapsig.events.onset import aic, align, segments

__all__ = [
    "CLUSTER_COLUMNS",
    "CycleGrid",
    "cycle_grid",
    "cycle_average",
    "Candidate",
    "class_candidates",
    "ClassFit",
    "fit_classes",
    "merge_ghosts",
    "repeatability",
]

#: Columns of the repeatability table.
CLUSTER_COLUMNS: tuple[str, ...] = (
    "cluster",
    "side",
    "mean_deg",
    "spread_deg",
    "n_events",
    "n_cycles_present",
    "fraction_of_cycles",
    "label",
)


@dataclass(frozen=True, eq=False)
class CycleGrid:
    """The same crank angles in every cycle, as sample positions.

    Attributes
    ----------
    theta : ndarray
        Angles in the cycle, deg, evenly spaced over [0, 720).
    cycles : ndarray of int
        The cycles with at least one position in the record.
    pos : ndarray, shape (len(cycles), len(theta))
        Fractional sample index of each angle of each cycle; NaN outside
        ``[edge, n - edge)``.
    deg_per_s : float
        Mean speed.
    fs : float
        Sample rate of the channels.
    """

    theta: np.ndarray
    cycles: np.ndarray
    pos: np.ndarray
    deg_per_s: float
    fs: float

    @property
    def step(self) -> float:
        return float(self.theta[1] - self.theta[0])

    def samples(self, seconds: float) -> int:
        """Grid points in ``seconds`` at the mean speed."""
        return max(1, int(round(seconds * self.deg_per_s / self.step)))


def cycle_grid(
    time_of: Callable[[np.ndarray], np.ndarray],
    angle_span: tuple[float, float],
    n: int,
    fs: float,
    t0: float = 0.0,
    *,
    edge: int = 0,
) -> CycleGrid:
    """The :class:`CycleGrid` of a record of ``n`` samples at ``fs`` from
    ``t0``, whose unwrapped crank angle runs over ``angle_span``;
    ``time_of`` maps unwrapped angles (deg) to times (s).  The grid step is
    one sample at the mean speed."""
    a0, a1 = angle_span
    dps = (a1 - a0) / ((n - 1) / fs)
    m = int(2 ** np.ceil(np.log2(720.0 / (dps / fs))))  # a power of two at least one point per sample
    theta = np.arange(m) * (720.0 / m)
    k = np.arange(int(np.floor(a0 / 720.0)), int(np.floor(a1 / 720.0)) + 1)
    ang = 720.0 * k[:, None] + theta[None, :]
    inside = (ang >= a0) & (ang <= a1)
    pos = np.full(ang.shape, np.nan)
    pos[inside] = (np.asarray(time_of(ang[inside]), dtype=np.float64) - t0) * fs
    pos[(pos < edge) | (pos > n - 1 - edge)] = np.nan
    return CycleGrid(theta, k, pos, float(dps), float(fs))


def cycle_average(x: np.ndarray, grid: CycleGrid) -> tuple[np.ndarray, np.ndarray]:
    """Mean over cycles of ``x`` at the grid's angles (linear interpolation
    between samples) and the number of cycles at each angle."""
    x = np.asarray(x, dtype=np.float64)
    ok = np.isfinite(grid.pos)
    i = np.floor(np.where(ok, grid.pos, 0.0)).astype(np.int64)
    i = np.clip(i, 0, x.size - 2)
    fr = np.where(ok, grid.pos - i, 0.0)
    v = np.where(ok, x[i] * (1.0 - fr) + x[i + 1] * fr, 0.0)
    cnt = ok.sum(axis=0)
    return v.sum(axis=0) / np.maximum(cnt, 1), cnt


def _periodic_bandpass(x: np.ndarray, fs: float, band: tuple[float, float]) -> np.ndarray:
    """Zero-phase band-pass of one period of a periodic signal (tiled thrice)."""
    n = x.size
    sos = signal.butter(4, band, btype="band", fs=fs, output="sos")
    return signal.sosfiltfilt(sos, np.tile(x, 3))[n : 2 * n]


@dataclass(frozen=True)
class Candidate:
    """A candidate class: onset angle in the cycle (deg), the channel whose
    average showed it, and how far its envelope stood above the median."""

    theta: float
    channel: str
    z: float


def class_candidates(
    averages: dict[str, np.ndarray],
    grid: CycleGrid,
    band: tuple[float, float],
    *,
    z: float = 6.0,
    look_s: float = 0.6e-3,
    separation_s: float = 0.25e-3,
    burst_off: float = 3.0,
    rise_factor: float = 2.0,
    y_averages: dict[str, np.ndarray] | None = None,
    min_rise: float = 2.0,
    rise_s: float = 0.5e-3,
    back_frac: float = 0.1,
) -> list[Candidate]:
    """Candidate class onsets from the cycle averages of the channels'
    prediction errors (module notes, step 2), sorted by angle; candidates
    of several channels closer than ``separation_s`` are one (the
    strongest: the far side sees an event later and weaker)."""
    fs_g = grid.deg_per_s / grid.step  # grid points per second
    found: list[Candidate] = []
    for ch, avg in averages.items():
        eb = _periodic_bandpass(avg, fs_g, band)
        env = envelope_power(np.tile(eb, 3))[eb.size : 2 * eb.size]
        med = float(np.median(env))
        if not med > 0:
            continue
        zz = env / med
        sep = grid.samples(0.4e-3)
        pk, _ = signal.find_peaks(np.concatenate([zz, zz[: 2 * sep]]), height=z, distance=sep)
        pk = np.unique(pk % zz.size)
        pk = _rising_maxima(zz, pk, off=burst_off, factor=rise_factor)
        look = grid.samples(look_s)
        polish = grid.samples(0.2e-3)
        for p in np.sort(pk):
            # back from the maximum while the envelope stays above back_frac of it (the first
            # arrival of this burst), then the AIC onset of the prediction error around there
            j = p
            while j > p - look and zz[(j - 1) % zz.size] > back_frac * zz[p]:
                j -= 1
            idx = np.arange(j - polish, j + polish) % eb.size
            on = int(idx[int(np.argmin(aic(eb[idx])))])
            found.append(Candidate(float(grid.theta[on]), ch, float(zz[p])))
    if y_averages is not None and min_rise > 0:
        found = [c for c in found if _envelope_rise(y_averages, grid, c.theta, rise_s) >= min_rise]
    found.sort(key=lambda c: -c.z)
    sep_deg = separation_s * grid.deg_per_s
    kept: list[Candidate] = []
    for c in found:
        if all(abs((c.theta - k.theta + 360.0) % 720.0 - 360.0) > sep_deg for k in kept):
            kept.append(c)
    return sorted(kept, key=lambda c: c.theta)


def _envelope_rise(y_averages: dict[str, np.ndarray], grid: CycleGrid, theta: float, window_s: float) -> float:
    """Largest (over channels) ratio of the band-passed average's energy over
    ``window_s`` after ``theta`` to that over ``window_s`` before: an onset
    brings new energy, a later maximum of the same event's prediction error
    (modes beating) mostly does not."""
    j = int(round(theta / grid.step))
    w = grid.samples(window_s)
    n = grid.theta.size
    after = np.arange(j, j + w) % n
    before = np.arange(j - w, j) % n
    best = 0.0
    for y in y_averages.values():
        e2 = y * y
        best = max(best, float(np.mean(e2[after]) / max(np.mean(e2[before]), np.finfo(np.float64).tiny)))
    return best


def _rising_maxima(z: np.ndarray, peaks: np.ndarray, *, off: float, factor: float) -> np.ndarray:
    """The maxima among ``peaks`` that bring new energy: the first of each
    burst (a run of ``z > off``, periodic) and later ones that exceed every
    earlier maximum of their burst by ``factor`` (a later maximum below that
    is the same event's modes beating)."""
    if peaks.size == 0:
        return peaks
    n = z.size
    low = z <= off
    if not np.any(low):
        start = int(np.argmin(z))
    else:
        start = int(np.flatnonzero(low)[0])
    order = np.sort((peaks - start) % n)
    # burst index of each peak: number of low samples before it (from start)
    lows = np.cumsum(np.roll(low, -start))
    keep = []
    run_max, run_id = 0.0, -1
    for q in order:
        b = int(lows[q])
        v = float(z[(q + start) % n])
        if b != run_id:
            run_id, run_max = b, v
            keep.append((q + start) % n)
        elif v >= factor * run_max:
            keep.append((q + start) % n)
            run_max = v
        else:
            run_max = max(run_max, v)
    return np.sort(np.asarray(keep, dtype=np.int64))


@dataclass(frozen=True, eq=False)
class ClassFit:
    """One class fitted in every cycle (module notes, step 3).

    Attributes
    ----------
    theta : float
        Class onset angle in the cycle, deg.
    cycles : ndarray of int
        Cycles fitted.
    onset_s : ndarray
        Onset time in each cycle (s, recording time).
    z : dict of str to ndarray
        Per channel: least-squares amplitude over its noise.
    amplitude : dict of str to ndarray
        Per channel: the fitted event's in-band peak (SI).
    window_s : float
        Length of the fit window.
    arrival_s : dict of str to float
        Per channel: the class onset in that channel's average (s, relative
        to ``theta`` at the mean speed): the arrival order.
    """

    theta: float
    cycles: np.ndarray
    onset_s: np.ndarray
    z: dict[str, np.ndarray]
    amplitude: dict[str, np.ndarray]
    window_s: float
    arrival_s: dict[str, float]
    lag: np.ndarray

    def best_z(self, channels: Sequence[str]) -> np.ndarray:
        return np.max(np.vstack([self.z[c] for c in channels]), axis=0)


def _window_starts(grid: CycleGrid, theta: float, pre: int, total: int, n: int, t0: float):
    """Cycles whose window around ``theta`` fits the record, the fractional
    sample of ``theta`` in each, and the integer window starts."""
    j = int(round(theta / grid.step)) % grid.theta.size
    frac = (theta - grid.theta[j]) / grid.step
    pos = grid.pos[:, j]
    nxt = grid.pos[:, (j + 1) % grid.theta.size]
    p = pos + frac * np.where(np.isfinite(nxt), nxt - pos, 0.0)
    ok = np.isfinite(p)
    start = np.floor(np.where(ok, p, 0.0)).astype(np.int64) - pre
    ok &= (start >= 0) & (start + total <= n)
    return grid.cycles[ok], p[ok], start[ok]


def fit_classes(
    candidates: Sequence[Candidate],
    signals: dict[str, ChannelSignals],
    y_averages: dict[str, np.ndarray],
    e_averages: dict[str, np.ndarray],
    grid: CycleGrid,
    angle_of: Callable[[np.ndarray], np.ndarray],
    *,
    lag_channels: Sequence[str],
    max_lag_s: float = 0.3e-3,
    pre_s: float = 0.2e-3,
    min_window_s: float = 0.5e-3,
    max_window_s: float = 1.5e-3,
    bandwidth_hz: float = 3050.0,
    delays_s: dict[str, float] | None = None,
) -> list[ClassFit]:
    """Fit every candidate in every cycle (module notes, step 3).

    ``lag_channels`` (the accelerometers) set the lag; every channel of
    ``signals`` gets its amplitude and z at that lag, channels in
    ``delays_s`` (microphones) their window moved by their acoustic delay.
    """
    delays_s = delays_s or {}
    fs = grid.fs
    thetas = np.array([c.theta for c in candidates])
    out = []
    for i, cand in enumerate(candidates):
        gap = ((thetas[(i + 1) % thetas.size] - cand.theta) % 720.0) / grid.deg_per_s if thetas.size > 1 else 1.0
        win = float(np.clip(gap, min_window_s, max_window_s))
        pre, m, L = int(round(pre_s * fs)), int(round(max_lag_s * fs)), int(round((pre_s + win) * fs)) + 1
        fit = _fit_one(
            cand, signals, y_averages, e_averages, grid, angle_of, lag_channels, pre, m, L, win, bandwidth_hz, delays_s
        )
        if fit is not None:
            out.append(fit)
    return out


def _fit_one(cand, signals, y_avg, e_avg, grid, angle_of, lag_channels, pre, m, L, win, bandwidth_hz, delays_s):
    fs = grid.fs
    n = next(iter(signals.values())).n
    t0 = next(iter(signals.values())).t0
    cyc, p, start = _window_starts(grid, cand.theta, pre + m, L + 2 * m, n, t0)
    if cyc.size == 0:
        return None
    windows, templates = {}, {}
    for ch, s in signals.items():
        sh = int(round(delays_s.get(ch, 0.0) * fs))
        st = start + sh
        ok = (st >= 0) & (st + L + 2 * m <= n)
        st = np.where(ok, st, 0)
        windows[ch] = np.where(ok[:, None], segments(s.y, st, L + 2 * m), 0.0)
        idx = st[:, None] + m + np.arange(L)[None, :]
        ang = np.mod(angle_of(t0 + idx / fs) - delays_s.get(ch, 0.0) * grid.deg_per_s, 720.0)
        templates[ch] = np.interp(ang, grid.theta, y_avg[ch], period=720.0)
    al = align({c: windows[c] for c in lag_channels}, {c: templates[c] for c in lag_channels}, m)
    lag = next(iter(al.values())).lag
    rest = [c for c in signals if c not in lag_channels]
    if rest:
        # the other channels at the common lag: their own least-squares fit there
        al_rest = align({c: windows[c] for c in rest}, {c: templates[c] for c in rest}, m)
        al.update(al_rest)
    # in-band noise of a fit: sum of L samples of noise band-limited to bandwidth_hz has the
    # variance of fs / (2 B) independent ones per sample
    gain = np.sqrt(fs / (2.0 * bandwidth_hz))
    z, amp = {}, {}
    for ch, a in al.items():
        noise = np.maximum(signals[ch].noise_rms, a.residual_rms)
        z[ch] = a.amplitude * a.template_norm / (noise * gain)
        peak = np.max(np.abs(templates[ch][:, pre:]), axis=1)
        amp[ch] = np.abs(a.amplitude) * peak
    onset = (p + lag) / fs + t0
    arrival = {ch: _arrival(e_avg[ch], grid, cand.theta) for ch in e_avg}
    return ClassFit(cand.theta, cyc, onset, z, amp, win, arrival, lag)


def _arrival(e_avg: np.ndarray, grid: CycleGrid, theta: float) -> float:
    """Onset of the class in one channel's average prediction error (AIC
    within 0.5 ms of ``theta``), in s relative to ``theta``."""
    j = int(round(theta / grid.step))
    w = grid.samples(0.5e-3)
    idx = np.arange(j - w, j + w) % grid.theta.size
    on = int(np.argmin(aic(e_avg[idx])))
    return (on - w) * grid.step / grid.deg_per_s


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    if a.size < 3 or np.std(a) == 0 or np.std(b) == 0:
        return 0.0
    return float(np.corrcoef(a, b)[0, 1])


def merge_ghosts(
    fits: list[ClassFit],
    channels: Sequence[str],
    *,
    z: float,
    max_separation_s: float = 3e-3,
    amplitude_corr: float = 0.8,
    lag_corr: float = 0.5,
    deg_per_s: float,
) -> list[ClassFit]:
    """Drop candidates that are a later part of an earlier candidate's event
    (module notes, step 3): within ``max_separation_s`` after it, their
    amplitudes correlate over the cycles where both stand above ``z`` by
    ``amplitude_corr`` or more and their lags by ``lag_corr`` or more."""
    order = sorted(range(len(fits)), key=lambda i: fits[i].theta)
    dropped: set[int] = set()
    for ii, i in enumerate(order):
        if i in dropped:
            continue
        a = fits[i]
        za = a.best_z(channels)
        for j in order[ii + 1 :] + order[:ii]:
            if j == i or j in dropped:
                continue
            b = fits[j]
            d = ((b.theta - a.theta) % 720.0) / deg_per_s
            if d > max_separation_s:
                continue
            common, ia, ib = np.intersect1d(a.cycles, b.cycles, return_indices=True)
            both = (za[ia] >= z) & (b.best_z(channels)[ib] >= z)
            if both.sum() < 3:
                continue
            amp_a = np.sum([a.amplitude[c][ia] for c in channels], axis=0)[both]
            amp_b = np.sum([b.amplitude[c][ib] for c in channels], axis=0)[both]
            if _corr(amp_a, amp_b) >= amplitude_corr and _corr(a.lag[ia][both], b.lag[ib][both]) >= lag_corr:
                dropped.add(j)
    return [f for k, f in enumerate(fits) if k not in dropped]


def repeatability(
    events: pd.DataFrame,
    complete_cycles: Sequence[int] | np.ndarray,
    *,
    gap_deg: float = 15.0,
) -> tuple[pd.DataFrame, np.ndarray]:
    """Cluster events of each side by crank angle in the cycle.

    Angles ``crank_deg mod 720`` are sorted on the circle and cut where two
    neighbours are more than ``gap_deg`` apart (the cut is placed across
    the largest gap, so a cluster may straddle 0/720).

    Returns
    -------
    clusters : DataFrame
        :data:`CLUSTER_COLUMNS`; mean angle is the circular mean, spread the
        circular standard deviation, both in deg.
    cluster : ndarray of int
        Cluster of each event (-1 where the angle is unknown).
    """
    cl = np.full(len(events), -1, dtype=np.int64)
    complete = {int(c) for c in complete_cycles}
    if events.empty or events["crank_deg"].isna().all():
        return pd.DataFrame(columns=list(CLUSTER_COLUMNS)), cl
    rows: list[dict[str, Any]] = []
    ang = events["crank_deg"].to_numpy(dtype=np.float64)
    sides = events["side"].fillna("").to_numpy()
    for side in sorted(set(sides)):
        sel = np.flatnonzero((sides == side) & np.isfinite(ang))
        if sel.size == 0:
            continue
        for members in _circular_runs(np.mod(ang[sel], 720.0), gap_deg):
            idx = sel[members]
            row = _cluster_row(events, idx, side, complete)
            row["cluster"] = len(rows)
            cl[idx] = row["cluster"]
            rows.append(row)
    out = pd.DataFrame(rows, columns=list(CLUSTER_COLUMNS))
    # number clusters in cycle order, so that tables read from 0 to 720 deg
    out = out.sort_values(["mean_deg", "side"]).reset_index(drop=True)
    remap = np.full(len(out), -1, dtype=np.int64)
    remap[out["cluster"].to_numpy(dtype=np.int64)] = np.arange(len(out))
    out["cluster"] = np.arange(len(out))
    cl = np.where(cl >= 0, remap[np.maximum(cl, 0)], -1)
    return out, cl


def _circular_runs(ph: np.ndarray, gap_deg: float) -> list[np.ndarray]:
    """Indices of ``ph`` (deg in [0, 720)) in runs whose neighbours on the
    circle lie within ``gap_deg``, cut first across the largest gap."""
    order = np.argsort(ph)
    ps = ph[order]
    gaps = np.diff(np.concatenate([ps, [ps[0] + 720.0]]))
    start = (int(np.argmax(gaps)) + 1) % ps.size
    rolled = np.roll(np.arange(ps.size), -start)
    unwrapped = ps[rolled].copy()
    unwrapped[unwrapped < unwrapped[0]] += 720.0
    cuts = np.flatnonzero(np.diff(unwrapped) > gap_deg) + 1
    return [order[rolled[part]] for part in np.split(np.arange(ps.size), cuts)]


def _cluster_row(events: pd.DataFrame, idx: np.ndarray, side: str, complete: set[int]) -> dict[str, Any]:
    rad = np.deg2rad(np.mod(events["crank_deg"].to_numpy(dtype=np.float64)[idx], 720.0) / 2.0)
    zc = np.mean(np.exp(1j * rad))
    mean = float(np.mod(np.rad2deg(np.angle(zc)) * 2.0, 720.0))
    # abs: a single event has -2 log|z| = -0.0, whose root is -0.0
    spread = float(np.rad2deg(np.sqrt(abs(-2.0 * np.log(min(max(abs(zc), 1e-300), 1.0))))) * 2.0)
    cyc = events["cycle"].to_numpy()[idx]
    present = {int(c) for c in cyc if not pd.isna(c) and int(c) in complete}
    labels = events["label"].to_numpy()[idx].astype(str)
    vals, counts = np.unique(labels, return_counts=True)
    return {
        "cluster": -1,
        "side": side,
        "mean_deg": mean,
        "spread_deg": spread,
        "n_events": int(idx.size),
        "n_cycles_present": len(present),
        "fraction_of_cycles": len(present) / len(complete) if complete else np.nan,
        "label": str(vals[np.argmax(counts)]),
    }
