"""Shaft-encoder pulse trains: edges, tooth counting, reference mark, speed.

:func:`decode` turns the samples of an encoder channel into tooth edge times
with their tooth positions counted from a reference mark (an index channel
or the gap of a missing-tooth wheel such as 60-2).  :func:`tooth_kinematics`
gives the crank speed and angular acceleration at every tooth position.

How it works (all steps vectorised; a channel is read block by block, so
memory is bounded by a block and the edges whatever the record's length):

1. Levels.  The low and high levels are robust estimates: the 0.1/99.9 %
   percentiles give a first mid level, then the median of the samples below
   and above it are the two levels (insensitive to noise spikes and to the
   duty cycle, so narrow index pulses work too).  They are exact order
   statistics found block-wise (:func:`order_statistics`), equal to numpy's
   ``percentile`` and ``median`` of the whole record.
2. Threshold with hysteresis (a Schmitt trigger): the state turns high when
   a sample exceeds ``mid + h (high - low) / 2`` and low when it falls below
   ``mid - h (high - low) / 2``; noise that chatters around one threshold
   makes no edge.
3. Sub-sample edge times: the linear interpolation of the last crossing of
   the mid level before the high threshold.  This assumes band-limited
   edges (a DAQ anti-alias filter, rise time over >= 2 samples); for a
   square wave sampled without one the edge is only known to +-1/2 sample.
4. Tooth counting from tooth-interval ratios against a local speed estimate
   (running median of the intervals over 15 teeth): an interval of about k
   times the local one spans k tooth positions (a missing pulse, or the gap
   of a missing-tooth wheel, which recurs at one tooth position per
   revolution); an interval below 0.7 of it holds an extra pulse, which is
   removed so that the merged interval is closest to a whole number of teeth.
   A few missing/extra pulses are repaired with a warning; more than
   ``max_repair_fraction`` of the pulses is refused with :class:`EncoderError`
   saying how many and where.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import median_filter
from scipy.signal import savgol_coeffs, savgol_filter

from slapsig.crank.pitch import MIN_REVOLUTIONS, ToothPitch, corrected_positions, learn_pitch
from slapsig.errors import ChannelError, CrankAngleWarning, EncoderError
from slapsig.io.recording import Channel

__all__ = [
    "Edges",
    "Repair",
    "EncoderDecode",
    "ToothKinematics",
    "threshold_edges",
    "order_statistics",
    "BLOCK",
    "decode",
    "tooth_kinematics",
]

#: Intervals shorter than this fraction of the local tooth interval hold an
#: extra pulse.
SHORT_RATIO = 0.7
#: An interval whose ratio to the local one is farther than this from a whole
#: number is irregular (neither a tooth, a gap nor a repairable pulse).
IRREGULAR_TOL = 0.3
#: Teeth in the running median that estimates the local tooth interval.
LOCAL_TEETH = 15


@dataclass(frozen=True)
class Edges:
    """Edges of a pulse train found by :func:`threshold_edges`.

    Attributes
    ----------
    times : ndarray
        Sub-sample edge times in s.
    low, high : float
        The two signal levels.
    thresholds : tuple of float
        (lower, upper) hysteresis thresholds.
    """

    times: np.ndarray
    low: float
    high: float
    thresholds: tuple[float, float]


@dataclass(frozen=True)
class Repair:
    """One repaired anomaly of a pulse train: ``kind`` is ``"missing"`` (``count``
    pulses absent before ``time_s``) or ``"extra"`` (a pulse at ``time_s`` removed)."""

    time_s: float
    kind: str
    count: int = 1


@dataclass(frozen=True, eq=False)
class EncoderDecode:
    """A decoded encoder pulse train.

    Attributes
    ----------
    edge_times : ndarray
        Times in s of the tooth edges kept (extra pulses removed).
    position : ndarray
        Tooth position of each edge counted from the first reference mark
        (float: with an index channel the mark may fall between teeth);
        consecutive edges differ by 1, or by more where pulses are missing or
        at the gap of a missing-tooth wheel.
    pulses_per_rev : int
        Tooth positions per revolution, missing teeth included.
    missing_teeth : int
        Teeth missing from the wheel (0 without a gap).
    reference : str
        ``"index"``, ``"gap"`` or ``"none"`` (angle relative to the first edge).
    reference_times : ndarray
        Times in s of the reference marks seen (index edges or the first edge
        after each gap).
    n_missing, n_extra : int
        Pulses found missing (gaps of the wheel excluded) and extra, repaired.
    repairs : tuple of Repair
        Where they were.
    levels : tuple of float
        (low, high) levels of the pulse train.
    warnings : tuple of str
        What was repaired or assumed.
    pitch : ToothPitch or None
        The wheel's learned tooth pitch (:func:`slapsig.crank.pitch.learn_pitch`;
        None with too few revolutions or when not asked for).
    """

    edge_times: np.ndarray
    position: np.ndarray
    pulses_per_rev: int
    missing_teeth: int
    reference: str
    reference_times: np.ndarray
    n_missing: int = 0
    n_extra: int = 0
    repairs: tuple[Repair, ...] = ()
    levels: tuple[float, float] = (0.0, 1.0)
    warnings: tuple[str, ...] = field(default=())
    pitch: ToothPitch | None = None

    @property
    def corrected_position(self) -> np.ndarray:
        """Position of each edge in nominal tooth pitches with the wheel's
        tooth-pitch correction (:mod:`slapsig.crank.pitch`) where it is
        applied, 0 at the first reference mark; else :attr:`position`."""
        if self.pitch is None or not self.pitch.applied:
            return self.position
        p_ref = -float(self.position[0])  # where the reference lies, counted from the first edge
        base = self.position + p_ref
        th = corrected_positions(np.concatenate((base, [p_ref])), self.pitch.span, self.pitch.nominal)
        return th[:-1] - th[-1]

    @property
    def angle_deg(self) -> np.ndarray:
        """Unwrapped shaft angle of each edge in degrees, 0 at the first reference
        mark (tooth-pitch corrected where the correction is applied)."""
        return self.corrected_position * (360.0 / self.pulses_per_rev)

    @property
    def revolution(self) -> np.ndarray:
        """Revolution number of each edge (0 from the first reference mark on)."""
        return np.floor(self.position / self.pulses_per_rev + 1e-9).astype(np.int64)

    @property
    def tooth(self) -> np.ndarray:
        """Tooth number of each edge within its revolution (0 = first after the reference)."""
        return np.rint(self.position - self.revolution * self.pulses_per_rev).astype(np.int64)

    @property
    def mean_speed_rpm(self) -> float:
        """Mean shaft speed over the edges in rpm."""
        span = self.edge_times[-1] - self.edge_times[0]
        return float((self.position[-1] - self.position[0]) / self.pulses_per_rev / span * 60.0)


@dataclass(frozen=True)
class ToothKinematics:
    """Shaft speed and angular acceleration at every tooth position.

    Attributes
    ----------
    time_s : ndarray
        Time of each tooth position (missing ones interpolated).
    smooth_time_s : ndarray
        The same smoothed over the speed window (a cubic Savitzky-Golay
        filter, which keeps any cubic motion exactly): edge-timing noise,
        such as the +-1/2 sample of sharp TTL edges, averages out.
    angle_deg : ndarray
        Shaft angle of each, 0 at the reference mark.
    speed_rad_s, accel_rad_s2 : ndarray
        Angular speed and acceleration.
    window_deg, accel_window_deg : float
        Widths of the smoothing windows used for speed (and angle) and
        acceleration.
    edge_noise_s : float
        Estimated edge-timing noise (rms).
    """

    time_s: np.ndarray
    smooth_time_s: np.ndarray
    angle_deg: np.ndarray
    speed_rad_s: np.ndarray
    accel_rad_s2: np.ndarray
    window_deg: float
    accel_window_deg: float
    edge_noise_s: float = 0.0


# ---------------------------------------------------------------------------
# edges
# ---------------------------------------------------------------------------
#: Samples read at a time by the crank-angle passes over a channel (encoder,
#: index, pressure): 2 MB per float64 array, the fastest of 2^16-2^20 measured
#: on a 60 s recording (larger blocks only cost memory).
BLOCK = 1 << 18

_Reader = Callable[[int, int], np.ndarray]
#: Bins of the histograms that narrow an order statistic down, and the most
#: samples kept to select it exactly.
_BINS = 4096
_KEEP = 1 << 16


def _signal_reader(x: Channel | np.ndarray, name: str) -> tuple[_Reader, int]:
    """``read(start, stop) -> float64 samples`` and the length of a channel or array."""
    if isinstance(x, Channel):
        return x.read, x.n
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim != 1:
        raise EncoderError(f"channel {name!r}: expected 1-D samples, got shape {arr.shape}")
    return (lambda a, b: arr[a:b]), int(arr.size)


def _blocks(read: _Reader, n: int, block: int) -> Iterator[tuple[int, np.ndarray]]:
    for s in range(0, n, block):
        yield s, read(s, min(n, s + block))


def order_statistics(
    read: _Reader, n: int, ranks: Sequence[int], *, lo: float, hi: float, block: int = BLOCK
) -> dict[int, float]:
    """Exact order statistics ``np.sort(x)[k]`` for ``k`` in ``ranks`` of ``n``
    finite samples within ``[lo, hi]``, read block by block.

    Each rank's value is narrowed down to one histogram bin per pass over
    the samples (4096 bins each time) until its bin holds few samples (at
    most 65536) or few distinct values; those are kept, with their counts,
    and the rank selected among them.  Memory is a block plus the kept
    samples; a few passes suffice (one for smooth data of any length).
    """
    result: dict[int, float] = {}
    # pending ranks by the closed interval that holds them and its expected sample count
    todo: dict[tuple[float, float, int], list[int]] = {(float(lo), float(hi), n): sorted({int(k) for k in ranks})}
    while todo:
        ivs = list(todo)
        # keep the samples of an interval that holds few, or few distinct values
        keep = [c <= _KEEP or b - a <= _BINS * np.spacing(max(abs(a), abs(b))) for a, b, c in ivs]
        below = np.zeros(len(ivs), dtype=np.int64)
        hist = [np.zeros(_BINS, dtype=np.int64) for _ in ivs]
        kept: list[list[tuple[np.ndarray, np.ndarray]]] = [[] for _ in ivs]
        for _, x in _blocks(read, n, block):
            for i, (a, b, _c) in enumerate(ivs):
                below[i] += np.count_nonzero(x < a)
                inside = x[(x >= a) & (x <= b)]
                if keep[i]:
                    kept[i].append(np.unique(inside, return_counts=True))
                else:
                    hist[i] += np.histogram(inside, bins=_BINS, range=(a, b))[0]
        new: dict[tuple[float, float, int], list[int]] = {}
        for i, (a, b, _c) in enumerate(ivs):
            if keep[i]:
                vals, inv = np.unique(np.concatenate([v for v, _ in kept[i]] or [np.empty(0)]), return_inverse=True)
                counts = np.bincount(
                    inv, weights=np.concatenate([c for _, c in kept[i]] or [np.empty(0)]), minlength=vals.size
                )
                cum = np.cumsum(counts)
                for k in todo[ivs[i]]:
                    result[k] = float(vals[np.searchsorted(cum, k - below[i], side="right")])
                continue
            cum = np.cumsum(hist[i])
            edges = np.linspace(a, b, _BINS + 1)
            for k in todo[ivs[i]]:
                j = int(np.searchsorted(cum, k - below[i], side="right"))
                # and one bin either side, so that the value stays inside whatever rounding put it on an edge
                j0, j1 = max(j - 1, 0), min(j + 1, _BINS - 1)
                new.setdefault((float(edges[j0]), float(edges[j1 + 1]), int(hist[i][j0 : j1 + 1].sum())), []).append(k)
        todo = new
    return result


def _levels(read: _Reader, n: int, lo: float, hi: float, block: int, name: str) -> tuple[float, float]:
    """The (low, high) levels of a pulse train (module notes, step 1): exactly the
    medians of the samples below and above the mid level of ``np.percentile(x, [0.1, 99.9])``."""
    q = np.true_divide(np.array([0.1, 99.9]), 100)
    v = (n - 1) * q  # numpy's "linear" percentile between neighbouring order statistics
    prev = np.floor(v).astype(np.int64)
    nxt = np.minimum(prev + 1, n - 1)
    st = order_statistics(read, n, [*prev, *nxt], lo=lo, hi=hi, block=block)
    pct = []
    for k0, k1, g in zip(prev, nxt, v - prev, strict=True):
        a, b = st[int(k0)], st[int(k1)]
        d = b - a
        pct.append(b - d * (1 - g) if g >= 0.5 else a + d * g)  # numpy's lerp
    mid0 = 0.5 * (pct[0] + pct[1])
    m = sum(int(np.count_nonzero(x < mid0)) for _, x in _blocks(read, n, block)) if pct[1] > pct[0] else 0
    if m == 0 or m == n:
        raise EncoderError(f"channel {name!r}: the samples are flat (no pulses); check the channel map source")
    # the samples below mid0 are ranks 0 .. m-1, those above m .. n-1
    ranks = {(m - 1) // 2, m // 2, m + (n - m - 1) // 2, m + (n - m) // 2}
    st = order_statistics(read, n, sorted(ranks), lo=lo, hi=hi, block=block)

    def median(first: int, count: int) -> float:
        h = first + count // 2
        return st[h] if count % 2 else (st[h - 1] + st[h]) / 2.0

    return median(0, m), median(m, n - m)


def threshold_edges(
    x: Channel | np.ndarray,
    fs: float | None = None,
    *,
    t0: float | None = None,
    hysteresis: float = 0.2,
    edge: str = "rising",
    name: str | None = None,
    block: int = BLOCK,
) -> Edges:
    """Find the edges of a two-level pulse train with a hysteresis threshold.

    A channel is read block by block (``block`` samples at a time, memory
    bounded whatever its length); the result does not depend on ``block``.

    Parameters
    ----------
    x : Channel or ndarray
        Samples (any unit); a channel brings its rate, start time and name.
    fs : float
        Sample rate in Hz (arrays only).
    t0 : float
        Time of the first sample in s.
    hysteresis : float
        Distance between the two thresholds as a fraction of the level
        difference (0 < h < 1); they lie symmetric about the mid level.
    edge : {"rising", "falling"}
        Which edges to report.
    name : str
        Channel name for messages.
    block : int
        Samples read at a time.

    Returns
    -------
    Edges

    Raises
    ------
    EncoderError
        If the samples show no two distinct levels.
    """
    if isinstance(x, Channel):
        fs = x.fs if fs is None else fs
        t0 = x.t0 if t0 is None else t0
        name = name or x.name
    name = name or "encoder"
    t0 = 0.0 if t0 is None else float(t0)
    if edge not in ("rising", "falling"):
        raise EncoderError(f"channel {name!r}: edge {edge!r} unknown; expected 'rising' or 'falling'")
    if not 0.0 < hysteresis < 1.0:
        raise EncoderError(f"channel {name!r}: hysteresis {hysteresis!r} must lie between 0 and 1")
    if fs is None or not fs > 0:
        raise ChannelError(f"channel {name!r}: sample rate {fs!r} Hz; give a positive fs")
    block = max(int(block), 2)
    src, n = _signal_reader(x, name)
    read: _Reader = (lambda a, b: -src(a, b)) if edge == "falling" else src
    vmin, vmax, finite = np.inf, -np.inf, True
    for _, blk in _blocks(read, n, block):
        finite = finite and bool(np.isfinite(blk).all())
        if finite and blk.size:
            vmin, vmax = min(vmin, float(blk.min())), max(vmax, float(blk.max()))
    if n < 3 or not finite:
        raise EncoderError(f"channel {name!r}: {n} samples, or non-finite ones; cannot find pulses")
    low, high = _levels(read, n, vmin, vmax, block, name)
    mid = 0.5 * (low + high)
    half = 0.5 * hysteresis * (high - low)
    th_lo, th_hi = mid - half, mid + half
    out = _schmitt_edges(read, n, block, (th_lo, th_hi), mid, t0, float(fs))
    sign = -1.0 if edge == "falling" else 1.0
    lo_hi = sorted((sign * low, sign * high))
    ths = sorted((sign * th_lo, sign * th_hi))
    return Edges(out, lo_hi[0], lo_hi[1], (ths[0], ths[1]))


def _schmitt_edges(
    read: _Reader, n: int, block: int, thresholds: tuple[float, float], mid: float, t0: float, fs: float
) -> np.ndarray:
    """Sub-sample times of the rising edges (module notes, steps 2-3), block by block."""
    th_lo, th_hi = thresholds
    times = []
    state = -1  # Schmitt-trigger state after the last event (1 high, 0 low)
    cross_j = np.empty(0, dtype=np.int64)  # last upward crossing of the mid level so far: its sample ...
    cross_pos = np.empty(0)  # ... and its sub-sample position
    prev = np.empty(0)
    for s, blk in _blocks(read, n, block):
        xx = np.concatenate((prev, blk))  # one sample of overlap: transitions at the block start count
        base = s - prev.size
        above = xx > th_hi
        below = xx < th_lo
        if state < 0:
            # the state at sample 0 is a pseudo event; between the thresholds it is
            # unknown and taken as high, so that the first edge follows a real low
            state = 0 if below[0] else 1
        up = np.flatnonzero(~above[:-1] & above[1:]) + 1 + base
        dn = np.flatnonzero(~below[:-1] & below[1:]) + 1 + base
        idx = np.concatenate((up, dn))
        kind = np.concatenate((np.ones(up.size, np.int8), np.zeros(dn.size, np.int8)))
        order = np.argsort(idx, kind="stable")
        idx, kind = idx[order], kind[order]
        keep = kind != np.concatenate(([state], kind[:-1]))  # Schmitt trigger: first of each run
        idx, kind = idx[keep], kind[keep]
        if kind.size:
            state = int(kind[-1])
        rising = idx[kind == 1]
        # last upward crossing of the mid level before each edge (it exists: the
        # state was low, below th_lo < mid, before it)
        cm = np.flatnonzero((xx[:-1] <= mid) & (xx[1:] > mid))
        frac = (mid - xx[cm]) / (xx[cm + 1] - xx[cm])
        cross_j = np.concatenate((cross_j, cm + base))
        cross_pos = np.concatenate((cross_pos, (cm + base) + frac))
        if rising.size:
            times.append(t0 + cross_pos[np.searchsorted(cross_j, rising - 1, side="right") - 1] / fs)
        cross_j, cross_pos = cross_j[-1:], cross_pos[-1:]
        prev = blk[-1:]
    return np.concatenate(times) if times else np.empty(0)


# ---------------------------------------------------------------------------
# tooth counting
# ---------------------------------------------------------------------------
def _local_interval(dt: np.ndarray) -> np.ndarray:
    size = min(LOCAL_TEETH, dt.size if dt.size % 2 else dt.size - 1)
    return median_filter(dt, size=max(size, 1), mode="nearest")


class _LocalInterval:
    """The local tooth interval as a function of time: the running median of
    the raw intervals, fixed once so that removing edges cannot make it drift."""

    def __init__(self, e: np.ndarray) -> None:
        dt = np.diff(e)
        self._t = 0.5 * (e[1:] + e[:-1])
        self._ref = _local_interval(dt)

    def ratio(self, e: np.ndarray) -> np.ndarray:
        return np.diff(e) / np.interp(0.5 * (e[1:] + e[:-1]), self._t, self._ref)


def _remove_extras(e: np.ndarray, local: _LocalInterval) -> tuple[np.ndarray, np.ndarray]:
    """Remove edges that split a tooth interval; return (edges, removed times)."""
    removed: list[np.ndarray] = []
    for _ in range(50):
        if e.size < 4:
            break
        r = local.ratio(e)
        short = r < SHORT_RATIO
        if not short.any():
            break
        rl = np.concatenate(([np.inf], r[:-1]))
        rr = np.concatenate((r[1:], [np.inf]))
        k = np.flatnonzero(short & (r <= rl) & (r <= rr))  # local minima first
        left = rl[k] + r[k]
        right = r[k] + rr[k]

        def cost(s: np.ndarray) -> np.ndarray:
            return np.abs(s - np.maximum(1.0, np.rint(s)))

        drop = np.where(cost(left) <= cost(right), k, k + 1)  # edge k merges left, k+1 right
        drop = np.unique(drop[(drop > 0) & (drop < e.size - 1)])
        if drop.size == 0:  # a short interval at an end: drop the outer edge
            drop = np.array([0 if short[0] else e.size - 1])
        removed.append(e[drop])
        e = np.delete(e, drop)
    return e, (np.concatenate(removed) if removed else np.empty(0))


def _where(times: np.ndarray, n: int = 5) -> str:
    shown = ", ".join(f"{t:.6g}" for t in times[:n])
    more = f" and {times.size - n} more" if times.size > n else ""
    return f"t = {shown}{more} s"


def decode(
    encoder: Channel | np.ndarray,
    fs: float | None = None,
    pulses_per_rev: int | None = None,
    *,
    missing_teeth: int | None = None,
    index: Channel | np.ndarray | None = None,
    t0: float | None = None,
    index_fs: float | None = None,
    index_t0: float | None = None,
    hysteresis: float = 0.2,
    edge: str = "rising",
    max_repair_fraction: float = 0.01,
    name: str | None = None,
    block: int = BLOCK,
    pitch_correction: bool | str = "auto",
) -> EncoderDecode:
    """Decode an encoder pulse train into tooth edges counted from a reference.

    Parameters
    ----------
    encoder : Channel or ndarray
        The pulse train.  A :class:`~slapsig.io.recording.Channel` brings its
        sample rate, start time and (``info.encoder``) the wheel.
    fs : float, optional
        Sample rate in Hz (arrays only).
    pulses_per_rev : int, optional
        Tooth positions per revolution, missing teeth included (from
        ``info.encoder`` for a channel unless given).
    missing_teeth : int, optional
        Teeth missing from the wheel (e.g. 2 for 60-2); its gap is the
        reference mark: the first edge after the gap is position 0.
    index : Channel or ndarray, optional
        Once-per-revolution index pulse train; its (rising) edge is position 0.
    t0, index_fs, index_t0 : float, optional
        Start times in s and the index sample rate (arrays only; the index
        defaults to the encoder's rate and start).
    hysteresis : float
        See :func:`threshold_edges`.
    edge : {"rising", "falling"}
        Which edge of each tooth to use.
    max_repair_fraction : float
        Largest fraction of missing + extra + irregular pulses that is
        repaired (with a warning); more is refused.
    name : str, optional
        Name for messages.
    block : int
        Samples of a channel read at a time (:func:`threshold_edges`; memory
        stays bounded, the result does not depend on it).
    pitch_correction : {"auto", True, False}
        Learn the wheel's tooth pitch over its revolutions
        (:mod:`slapsig.crank.pitch`) and correct the angles with it: where
        the errors stand out of the edge-timing noise (``"auto"``), always
        (with enough revolutions), or never.

    Returns
    -------
    EncoderDecode

    Raises
    ------
    EncoderError
        Too few pulses, no reference gap where the wheel has one, index
        pulses that disagree with ``pulses_per_rev``, or too many anomalies.
    ChannelError
        If the wheel (``pulses_per_rev``) is unknown.
    """
    if pitch_correction not in ("auto", True, False):
        raise EncoderError(f"pitch_correction {pitch_correction!r}: expected 'auto', True or False")
    x, fs, t0, name, ppr, missing_teeth = _wheel(encoder, fs, t0, pulses_per_rev, missing_teeth, name)
    found = threshold_edges(x, fs, t0=t0, hysteresis=hysteresis, edge=edge, name=name, block=block)
    raw = found.times
    if raw.size < 8:
        raise EncoderError(
            f"channel {name!r}: only {raw.size} pulses found; an encoder needs many (check the channel and its levels)"
        )
    warn: list[str] = []
    samples_per_tooth = float(np.median(np.diff(raw))) * fs
    if samples_per_tooth < 4.0:
        warn.append(
            f"encoder {name!r}: pulses only {samples_per_tooth:.2g} samples apart; edges are unreliable "
            "(record the encoder faster, or use fewer pulses per revolution)"
        )
    c = _count_teeth(raw, name, ppr, missing_teeth, max_repair_fraction)
    if missing_teeth > 0:
        ref = _gap_reference(c, name, ppr, missing_teeth)
    elif index is not None:
        ref = _index_reference(c, index, fs, t0, index_fs, index_t0, hysteresis, ppr, block, warn)
    else:
        ref = _Reference(0.0, np.empty(0), "none", 0, None)
        warn.append(
            f"encoder {name!r} has no reference mark (no index channel, no missing teeth): the angle counts "
            "from its first pulse"
        )
    n_missing, repairs = _missing_pulses(c, ref, missing_teeth)
    _refuse_if_too_many(name, n_missing, c.extra.size, c.irregular, c.edges, repairs, max_repair_fraction)
    n_irregular = int(c.irregular.sum())
    if n_missing or c.extra.size or n_irregular:
        where = np.sort(np.array([rp.time_s for rp in repairs] + list(c.edges[1:][c.irregular])))
        warn.append(
            f"encoder {name!r}: repaired {n_missing} missing and {c.extra.size} extra pulses"
            + (f", {n_irregular} irregular intervals" if n_irregular else "")
            + f" at {_where(where)}"
        )
    pitch = learn_pitch(c.edges, c.pos, ppr, fs) if pitch_correction is not False else None
    if pitch is not None and pitch_correction is True:
        pitch = dataclasses.replace(pitch, applied=pitch.n_revolutions >= MIN_REVOLUTIONS)
    if pitch is not None and pitch.applied:
        warn.append(
            f"encoder {name!r}: tooth-pitch correction learned over {pitch.n_revolutions} revolutions applied "
            f"(the largest slot {100 * pitch.max_error:.2g} % off its nominal pitch)"
        )
    for w in warn:
        warnings.warn(w, CrankAngleWarning, stacklevel=2)
    return EncoderDecode(
        edge_times=c.edges,
        position=c.pos - ref.position,
        pulses_per_rev=ppr,
        missing_teeth=missing_teeth,
        reference=ref.kind,
        reference_times=ref.times,
        n_missing=n_missing,
        n_extra=int(c.extra.size),
        repairs=tuple(sorted(repairs, key=lambda rp: rp.time_s)),
        levels=(found.low, found.high),
        warnings=tuple(warn),
        pitch=pitch,
    )


def _wheel(
    encoder: Channel | np.ndarray,
    fs: float | None,
    t0: float | None,
    pulses_per_rev: int | None,
    missing_teeth: int | None,
    name: str | None,
) -> tuple[Channel | np.ndarray, float, float, str, int, int]:
    """The samples, rate, start, name and wheel of an encoder (a channel brings its own), checked."""
    if isinstance(encoder, Channel):
        info = encoder.info
        name = name or encoder.name
        fs = encoder.fs if fs is None else fs
        t0 = encoder.t0 if t0 is None else t0
        if info.encoder is not None:
            pulses_per_rev = info.encoder.pulses_per_rev if pulses_per_rev is None else pulses_per_rev
            missing_teeth = info.encoder.missing_teeth if missing_teeth is None else missing_teeth
        x: Channel | np.ndarray = encoder  # read block by block
    else:
        x = np.asarray(encoder, dtype=np.float64)
    name = name or "encoder"
    t0 = 0.0 if t0 is None else float(t0)
    missing_teeth = int(missing_teeth or 0)
    if fs is None or not fs > 0:
        raise ChannelError(f"channel {name!r}: sample rate {fs!r} Hz; give a positive fs")
    if pulses_per_rev is None:
        raise ChannelError(
            f"channel {name!r}: pulses per revolution unknown; set pulses_per_rev in its [channels.{name}] "
            "table of the channel map"
        )
    ppr = int(pulses_per_rev)
    if ppr < 1 or not 0 <= missing_teeth < ppr // 2:
        raise ChannelError(
            f"channel {name!r}: pulses_per_rev {ppr} / missing_teeth {missing_teeth} impossible; expected "
            "pulses_per_rev >= 1 and 0 <= missing_teeth < pulses_per_rev/2"
        )
    return x, float(fs), t0, name, ppr, missing_teeth


@dataclass(frozen=True)
class _Teeth:
    """Edges counted into tooth positions (decode, module notes step 4)."""

    edges: np.ndarray  # kept edge times
    extra: np.ndarray  # times of the extra pulses removed
    n: np.ndarray  # tooth positions each interval spans
    irregular: np.ndarray  # intervals far from a whole number of teeth
    pos: np.ndarray  # integer position of each edge from the first
    repairs: list[Repair]  # the extra pulses


@dataclass(frozen=True)
class _Reference:
    """Where the reference mark lies: ``position`` from the first edge, the
    marks' ``times``, its ``kind``, the missing positions the wheel's gaps
    account for, and the interval of each gap (gap wheels)."""

    position: float
    times: np.ndarray
    kind: str
    gap_missing: int
    gap_intervals: np.ndarray | None


def _count_teeth(raw: np.ndarray, name: str, ppr: int, missing_teeth: int, max_repair_fraction: float) -> _Teeth:
    """Remove extra pulses, count the tooth positions of each interval, and
    refuse early when there are too many anomalies for a reference search
    (the gaps of a missing-tooth wheel counted as expected)."""
    local = _LocalInterval(raw)
    e, extra_t = _remove_extras(raw, local)
    r = local.ratio(e)
    n = np.maximum(1, np.rint(r)).astype(np.int64)
    irregular = np.abs(r - n) > IRREGULAR_TOL
    pos = np.concatenate(([0], np.cumsum(n)))  # integer positions from the first edge
    repairs: list[Repair] = [Repair(float(t), "extra") for t in extra_t]
    approx_gaps = missing_teeth * int(round(pos[-1] / ppr)) if missing_teeth else 0
    early = [Repair(float(e[i + 1]), "missing", int(n[i] - 1)) for i in np.flatnonzero(n > 1 + missing_teeth)[:10]]
    _refuse_if_too_many(
        name,
        max(int((n - 1).sum()) - approx_gaps, 0),
        int(extra_t.size),
        irregular,
        e,
        repairs + early,
        max_repair_fraction,
    )
    return _Teeth(e, extra_t, n, irregular, pos, repairs)


def _gap_reference(c: _Teeth, name: str, ppr: int, m: int) -> _Reference:
    """The reference of a missing-tooth wheel: the first edge after its gap."""
    e, n, pos = c.edges, c.n, c.pos
    cand = np.flatnonzero(n >= m + 1)
    if cand.size == 0:
        raise EncoderError(
            f"channel {name!r}: no gap of the {ppr}-{m} wheel found in {e.size} pulses; check missing_teeth "
            "and pulses_per_rev in the channel map"
        )
    phase = np.bincount(pos[cand] % ppr, minlength=ppr)
    # a pulse missing right before the gap moves its start one tooth back:
    # vote over the gap start and the tooth before it
    s0 = int(np.argmax(phase + 0.5 * np.roll(phase, 1)))
    gaps = s0 + ppr * np.arange(-1, pos[-1] // ppr + 2)
    gaps = gaps[(gaps >= pos[0]) & (gaps + m + 1 <= pos[-1])]
    # the interval that starts at or before each gap must end after it
    k = np.searchsorted(pos, gaps, side="right") - 1
    covered = pos[k + 1] >= gaps + m + 1
    if not covered.all():
        bad = e[k[~covered]]
        raise EncoderError(
            f"channel {name!r}: {int((~covered).sum())} of {gaps.size} gaps of the {ppr}-{m} wheel hold pulses "
            f"({_where(bad)}): the tooth count is inconsistent (extra pulses or wrong pulses_per_rev)"
        )
    refs = s0 + m + 1 + ppr * np.arange(-1, pos[-1] // ppr + 2)
    p_ref = float(refs[refs >= pos[0]][0])
    return _Reference(p_ref, e[np.isin(pos, refs)], "gap", m * gaps.size, k)


def _index_reference(
    c: _Teeth,
    index: Channel | np.ndarray,
    fs: float,
    t0: float,
    index_fs: float | None,
    index_t0: float | None,
    hysteresis: float,
    ppr: int,
    block: int,
    warn: list[str],
) -> _Reference:
    """The reference given by an index channel's rising edges (between teeth, interpolated)."""
    e, pos = c.edges, c.pos
    if isinstance(index, Channel):
        ix, ifs, it0, iname = index, index.fs, index.t0, index.name
    else:
        ix, ifs = np.asarray(index, dtype=np.float64), fs if index_fs is None else index_fs
        it0, iname = (t0 if index_t0 is None else index_t0), "index"
    ti = threshold_edges(ix, ifs, t0=it0, hysteresis=hysteresis, edge="rising", name=iname, block=block).times
    ti = ti[(ti >= e[0]) & (ti <= e[-1])]
    if ti.size == 0:
        raise EncoderError(
            f"channel {iname!r}: no index pulse within the encoder pulses ({e[0]:.6g}-{e[-1]:.6g} s); "
            "check the index channel"
        )
    pi = np.interp(ti, e, pos.astype(np.float64))
    if ti.size > 1:
        dp = np.diff(pi)
        revs = np.rint(dp / ppr)
        off = np.abs(dp - revs * ppr)
        wrong = (revs < 1) | (off > 0.5)
        if wrong.any():
            gaps = dp[wrong]
            shown = ", ".join(f"{g:.4g}" for g in gaps[:5]) + (f" and {gaps.size - 5} more" if gaps.size > 5 else "")
            raise EncoderError(
                f"channel {iname!r}: index pulses {shown} encoder teeth apart (typically {np.median(dp):.4g}) "
                f"ending at {_where(ti[1:][wrong])}, not a multiple of pulses_per_rev = {ppr}; check "
                "pulses_per_rev in the channel map, and the index and encoder signals there"
            )
        if (revs > 1).any():
            warn.append(f"index channel {iname!r}: {int((revs - 1).sum())} index pulses missing")
    j = np.rint((pi - pi[0]) / ppr)
    return _Reference(float(np.mean(pi - j * ppr)), ti, "index", 0, None)


def _missing_pulses(c: _Teeth, ref: _Reference, missing_teeth: int) -> tuple[int, list[Repair]]:
    """Pulses found missing (the wheel's gaps excluded) and every repair."""
    n, e = c.n, c.edges
    miss_at = np.flatnonzero(n > 1)
    n_missing = int((n - 1).sum()) - ref.gap_missing
    if missing_teeth > 0 and ref.gap_intervals is not None:
        is_gap = np.zeros(n.size, bool)
        is_gap[ref.gap_intervals] = True
        # intervals at a gap carry m positions of the wheel itself
        extra_gap = n - 1 - np.where(is_gap, missing_teeth, 0)
        miss_at = np.flatnonzero(extra_gap > 0)
        counts = extra_gap[miss_at]
    else:
        counts = n[miss_at] - 1
    repairs = c.repairs + [Repair(float(e[i + 1]), "missing", int(k)) for i, k in zip(miss_at, counts, strict=True)]
    return n_missing, repairs


def _refuse_if_too_many(
    name: str,
    n_missing: int,
    n_extra: int,
    irregular: np.ndarray,
    e: np.ndarray,
    repairs: list[Repair],
    max_repair_fraction: float,
) -> None:
    n_irregular = int(irregular.sum())
    total = e.size + n_missing
    bad = n_missing + n_extra + n_irregular
    if bad > max_repair_fraction * total:
        where = np.sort(np.concatenate((e[1:][irregular], [rp.time_s for rp in repairs])))
        raise EncoderError(
            f"channel {name!r}: {n_missing} missing, {n_extra} extra and {n_irregular} irregular pulses in {total} "
            f"({100 * bad / total:.3g} %, more than the {100 * max_repair_fraction:g} % that are repaired) at "
            f"{_where(where)}; check the signal, its threshold and pulses_per_rev"
        )


# ---------------------------------------------------------------------------
# speed and acceleration
# ---------------------------------------------------------------------------
def _savgol_window(window_deg: float, step_deg: float, polyorder: int, n: int) -> int:
    w = int(round(window_deg / step_deg)) | 1
    w = max(w, polyorder + 2 if polyorder % 2 else polyorder + 1)
    if w > n:
        w = n if n % 2 else n - 1
    if w <= polyorder:
        raise EncoderError(f"only {n} tooth positions; too few to estimate speed")
    return w


def _widen(w: int, limit: int, polyorder: int, deriv: int, bound: float) -> int:
    """Smallest odd window >= w (<= limit) whose Savitzky-Golay derivative noise gain is <= bound."""
    while w + 2 <= limit and np.linalg.norm(savgol_coeffs(w, polyorder, deriv=deriv)) > bound:
        w += 2
    return w


def tooth_kinematics(
    dec: EncoderDecode,
    *,
    window_deg: float = 36.0,
    accel_window_deg: float = 90.0,
    speed_noise: float = 0.003,
    accel_noise: float = 0.003,
    max_window_deg: float = 180.0,
    polyorder: int = 3,
    accel_polyorder: int = 4,
) -> ToothKinematics:
    """Speed and angular acceleration at every tooth position.

    The time of every tooth position (missing ones from a cubic spline of
    time against angle) is smoothed and differentiated with Savitzky-Golay
    filters along the (uniform) angle: ``w = 1/t'`` and
    ``alpha = -t'' / t'^3`` with ``t' = dt/dtheta``.

    The windows adapt to the edge-timing noise, estimated from the second
    differences of the tooth times (``sigma_t``, relative to the tooth
    interval ``eps``): each is widened from its minimum until the filter's
    noise gain makes the speed noise at most ``speed_noise`` (relative) and
    the acceleration noise at most ``accel_noise * omega^2``, up to
    ``max_window_deg`` (twice that for the acceleration).  Clean,
    band-limited edges keep the minimum windows (a cubic over 36 deg passes
    speed orders up to ~10 per revolution); sharp TTL edges known only to
    +-1/2 sample get wider ones, trading bandwidth for noise.

    Parameters
    ----------
    dec : EncoderDecode
    window_deg, accel_window_deg : float
        Minimum smoothing windows in degrees for speed (and angle) and for
        acceleration (at least ``polyorder + 2`` teeth).
    speed_noise, accel_noise : float
        Noise targets (see above).
    max_window_deg : float
        Widest speed window.
    polyorder, accel_polyorder : int
        Polynomial orders of the two filters.

    Returns
    -------
    ToothKinematics
    """
    step = 360.0 / dec.pulses_per_rev
    pos = dec.corrected_position
    if pos is not dec.position:  # tooth-pitch corrected: the edges lie off the uniform grid
        full = np.arange(np.floor(pos[-1] - pos[0] + 1e-9) + 1)
        t = CubicSpline(pos - pos[0], dec.edge_times)(full)
    else:
        base = np.rint(dec.position - dec.position[0]).astype(np.int64)
        full = np.arange(base[-1] + 1)
        if full.size == base.size:
            t = dec.edge_times.copy()
        else:
            t = CubicSpline(base.astype(np.float64), dec.edge_times)(full.astype(np.float64))
            t[base] = dec.edge_times
    dth = np.radians(step)
    d2 = np.diff(t, 2)
    sigma_t = 1.4826 * float(np.median(np.abs(d2 - np.median(d2)))) / np.sqrt(6.0) if d2.size else 0.0
    eps = sigma_t / float(np.median(np.diff(t)))
    w1 = _savgol_window(window_deg, step, polyorder, t.size)
    w2 = _savgol_window(accel_window_deg, step, accel_polyorder, t.size)
    if eps > 0:
        lim1 = _savgol_window(max_window_deg, step, polyorder, t.size)
        lim2 = _savgol_window(2.0 * max_window_deg, step, accel_polyorder, t.size)
        w1 = _widen(w1, lim1, polyorder, 1, speed_noise / eps)
        # sigma_alpha = gain * eps * omega^2 / dtheta
        w2 = _widen(max(w2, w1), lim2, accel_polyorder, 2, accel_noise * dth / eps)
    speed = 1.0 / savgol_filter(t, w1, polyorder, deriv=1, delta=dth)
    t1 = savgol_filter(t, w2, accel_polyorder, deriv=1, delta=dth)
    t2 = savgol_filter(t, w2, accel_polyorder, deriv=2, delta=dth)
    return ToothKinematics(
        time_s=t,
        smooth_time_s=savgol_filter(t, w1, polyorder, deriv=0),
        angle_deg=(full + pos[0]) * step,
        speed_rad_s=speed,
        accel_rad_s2=-t2 / t1**3,
        window_deg=w1 * step,
        accel_window_deg=w2 * step,
        edge_noise_s=sigma_t,
    )
