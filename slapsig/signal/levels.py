"""Sound pressure level (and other field levels) over short sliding windows.

Levels are ``10 log10(mean(x^2) / ref^2)`` dB over windows in time or in crank
angle, computed from block-wise cumulative sums of ``x^2`` so that any number of
(overlapping) windows costs O(N).  The "average noise level" of seed 004
(section 8, Figs 13-14: 106.04 dB measured at 3500 rpm) is the energy average
of such a history, :func:`energy_average_db`, which equals the equivalent
continuous level of the whole record when the windows tile it.

References (ISO 1683): sound pressure 20 uPa, acceleration 1 um/s^2,
velocity 1 nm/s, force 1 uN.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from model.acoustics import P_REF_PA
from slapsig.errors import SignalError
from slapsig.progress import StepBar
from slapsig.signal.filters import bandpass

if TYPE_CHECKING:
    from slapsig.crank.timing import CrankAngle
    from slapsig.io.recording import Channel, Recording

__all__ = [
    "level_table",
    "level_channels",
    "P_REF",
    "REFERENCES",
    "reference_for",
    "LevelHistory",
    "level_db",
    "spl_history",
    "AngleWindows",
    "angle_windows",
    "spl_history_angle",
    "energy_average_db",
]

#: Reference sound pressure in Pa (dB re 20 uPa; the model's, one constant).
P_REF = P_REF_PA

#: Reference value of each channel role for levels in dB (ISO 1683).
REFERENCES: dict[str, float] = {
    "sound_pressure": P_REF,
    "acceleration": 1e-6,
    "velocity": 1e-9,
    "force": 1e-6,
}


def reference_for(role: str) -> float:
    """Return the ISO 1683 reference value for levels of a channel role.

    Raises
    ------
    SignalError
        For a role without a level reference (e.g. ``cylinder_pressure``).
    """
    try:
        return REFERENCES[role]
    except KeyError:
        raise SignalError(
            f"no level reference for channel role {role!r}; levels are defined for {', '.join(REFERENCES)}"
        ) from None


@dataclass(frozen=True)
class LevelHistory:
    """A level history: one level per window.

    Attributes
    ----------
    level_db : ndarray
        Level of each window in dB re ``ref``.
    times : ndarray
        Time of each window's centre in s.
    crank_deg : ndarray or None
        Crank angle of each window's centre (unwrapped deg) for windows in
        crank angle, else ``None``.
    n_samples : ndarray
        Samples in each window (weights of the energy average).
    window : float
        Window length, in s (``axis == "time"``) or in deg (``"crank_deg"``).
    axis : str
        ``"time"`` or ``"crank_deg"``.
    ref : float
        Reference value of the levels (SI).
    """

    level_db: np.ndarray
    times: np.ndarray
    crank_deg: np.ndarray | None
    n_samples: np.ndarray
    window: float
    axis: str
    ref: float

    def energy_average_db(self) -> float:
        """Energy average of the history in dB (see :func:`energy_average_db`)."""
        return energy_average_db(self.level_db, weights=self.n_samples)


def _check_signal(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1 or x.size == 0:
        raise SignalError(f"expected a non-empty 1-D signal, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise SignalError("signal holds NaN or inf samples; repair or crop them before computing levels")
    return x


def _check_ref(ref: float) -> float:
    if not (np.isfinite(ref) and ref > 0):
        raise SignalError(f"level reference {ref!r} must be a positive number (e.g. 20e-6 Pa)")
    return float(ref)


def _db(mean_square: np.ndarray, ref: float) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(mean_square / ref**2)


def _window_sums(
    x2: Callable[[int, int], np.ndarray], n: int, i0: np.ndarray, i1: np.ndarray, group: int = 64
) -> np.ndarray:
    """Sums ``x2[i0:i1]`` for many windows in O(N + windows), of ``n`` values
    read ``group`` blocks at a time as ``x2(start, stop)``.

    A single running sum would carry an absolute rounding error of about
    ``eps * sum(x2)`` into every window, so that a quiet window after a loud
    burst (80 dB louder) loses 1e-4 dB.  Instead the running sum restarts
    every ``B`` samples (``B`` at least the longest window): a window spans at
    most two blocks, and its error is ``eps`` times the energy of those two.
    """
    b = max(4096, int(np.max(i1 - i0, initial=1)))
    nb = max(-(-n // b), 1)

    def locate(i: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        blk = np.minimum(i // b, nb - 1)
        return blk, i - blk * b

    b0, j0 = locate(i0)
    b1, j1 = locate(i1)
    out = np.empty(i0.size)
    # windows by the block they start in; b1 - b0 is 0 or 1 (no window is longer than a block)
    order = np.argsort(b0, kind="stable")
    starts = np.searchsorted(b0[order], np.arange(0, nb + group, group))
    for g, k0 in enumerate(range(0, nb, group)):
        w = order[starts[g] : starts[g + 1]]
        if w.size == 0:
            continue
        k1 = min(nb, k0 + group + 1)  # and the block after, where windows end that start in the last
        local = np.zeros((k1 - k0, b + 1))
        part = np.zeros((k1 - k0) * b)
        seg = x2(k0 * b, min(n, k1 * b))
        part[: seg.size] = seg
        np.cumsum(part.reshape(k1 - k0, b), axis=1, out=local[:, 1:])
        r0, r1 = b0[w] - k0, b1[w] - k0
        out[w] = local[r1, j1[w]] - local[r0, j0[w]] + np.where(b1[w] > b0[w], local[r0, b], 0.0)
    return out


def _window_levels(x: np.ndarray, i0: np.ndarray, i1: np.ndarray, ref: float) -> tuple[np.ndarray, np.ndarray]:
    """Levels of windows ``x[i0:i1]`` (see :func:`_window_sums`)."""
    n = (i1 - i0).astype(np.int64)
    with np.errstate(invalid="ignore", divide="ignore"):
        ms = np.maximum(_window_sums(lambda a, b: x[a:b] * x[a:b], x.size, i0, i1), 0.0) / n
    return _db(ms, ref), n


def level_db(x: np.ndarray, ref: float = P_REF) -> float:
    """Equivalent continuous level of a whole signal, ``10 log10(mean(x^2)/ref^2)`` dB."""
    x = _check_signal(x)
    return float(_db(np.mean(x * x), _check_ref(ref)))


def spl_history(
    x: np.ndarray,
    fs: float,
    *,
    window_s: float = 2e-3,
    hop_s: float | None = None,
    ref: float = P_REF,
    t0: float = 0.0,
) -> LevelHistory:
    """Level history over sliding windows in time.

    Parameters
    ----------
    x : ndarray
        Samples in SI units (Pa for a microphone; any field quantity with
        a matching ``ref``).
    fs : float
        Sample rate in Hz.
    window_s : float
        Window length in s (rounded to whole samples, at least 1).
    hop_s : float, optional
        Step between window starts in s; default a quarter window.
    ref : float
        Reference value (20e-6 Pa for SPL; see :data:`REFERENCES`).
    t0 : float
        Time of the first sample in s.

    Returns
    -------
    LevelHistory
        One level per complete window; times are window centres.
    """
    x = _check_signal(x)
    ref = _check_ref(ref)
    if not (fs > 0 and window_s > 0):
        raise SignalError(f"sample rate {fs!r} Hz and window {window_s!r} s must be positive")
    w = max(1, int(round(window_s * fs)))
    hop = max(1, int(round((window_s / 4 if hop_s is None else hop_s) * fs)))
    if w > x.size:
        raise SignalError(
            f"level window of {w} samples ({window_s:g} s) is longer than the signal ({x.size} samples); "
            "use a shorter window"
        )
    i0 = np.arange(0, x.size - w + 1, hop, dtype=np.int64)
    i1 = i0 + w
    lev, n = _window_levels(x, i0, i1, ref)
    times = t0 + (i0 + (w - 1) / 2.0) / fs
    return LevelHistory(lev, times, None, n, w / fs, "time", ref)


@dataclass(frozen=True)
class AngleWindows:
    """Windows in crank angle over the samples of one channel (:func:`angle_windows`).

    Attributes
    ----------
    centres : ndarray
        Window centres in deg (unwrapped).
    i0, i1 : ndarray of int
        Each window holds samples ``[i0, i1)``.
    window_deg : float
        Window length in deg.
    n : int
        Samples of the channel.
    """

    centres: np.ndarray
    i0: np.ndarray
    i1: np.ndarray
    window_deg: float
    n: int


def angle_windows(
    crank_deg: np.ndarray | Callable[[int, int], np.ndarray],
    n: int | None = None,
    *,
    window_deg: float = 10.0,
    hop_deg: float | None = None,
    block: int = 1 << 18,
) -> AngleWindows:
    """Windows of ``window_deg`` centred on multiples of ``hop_deg`` that lie
    wholly inside the record, each holding the samples with
    ``centre - w/2 <= angle < centre + w/2`` (windows without samples dropped).

    Parameters
    ----------
    crank_deg : ndarray or callable
        Unwrapped crank angle of every sample (deg, non-decreasing), e.g.
        ``CrankAngle.angle(channel.times())``; or a function giving the
        angles of samples ``[start, stop)``, e.g.
        ``functools.partial(ca.channel_angle, channel)``, called ``block``
        samples at a time so that no angle array of every sample is held
        (the windows are the same).
    n : int
        Number of samples (for a function; default the array's length).
    window_deg : float
        Window length in crank degrees.
    hop_deg : float, optional
        Step between window centres in deg; default a quarter window.
    block : int
        Samples whose angles are looked at at a time.
    """
    if callable(crank_deg):
        if n is None:
            raise SignalError("give the number of samples n with a crank-angle function")
        angle_of = crank_deg
    else:
        a = np.asarray(crank_deg, dtype=np.float64)
        if a.ndim != 1 or (n is not None and a.size != n):
            raise SignalError(f"crank angle has {a.shape} samples, signal ({n},); give one angle per sample")
        n = a.size

        def angle_of(p: int, q: int) -> np.ndarray:
            return a[p:q]

    if not window_deg > 0:
        raise SignalError(f"level window {window_deg!r} deg must be positive")
    if n < 1:
        raise SignalError("no samples to put into level windows")
    hop = window_deg / 4 if hop_deg is None else float(hop_deg)
    half = window_deg / 2.0
    a_first, a_last = float(angle_of(0, 1)[0]), float(angle_of(n - 1, n)[0])
    first = np.ceil((a_first + half) / hop) * hop
    last = a_last - half
    centres = np.arange(first, last + 1e-9 * hop, hop) if last >= first else np.empty(0)
    # the first sample at or after each window's end (searchsorted on all the angles), block by
    # block: a value after the previous block's last angle and up to this block's is found in this block
    ends = (centres - half, centres + half)
    found = [np.full(centres.size, n, dtype=np.int64) for _ in ends]
    block = max(int(block), 1)
    prev = -np.inf
    for start in range(0, n, block):
        stop = min(n, start + block)
        ab = np.asarray(angle_of(start, stop), dtype=np.float64)
        if ab.shape != (stop - start,):
            raise SignalError(f"crank angle gives {ab.size} angles for samples {start}-{stop}; give one per sample")
        if ab[0] < prev or np.any(np.diff(ab) < 0):
            raise SignalError("crank angle must be non-decreasing (unwrapped); pass CrankAngle.angle(t)")
        for v, out in zip(ends, found, strict=True):
            k0, k1 = np.searchsorted(v, [prev, ab[-1]], side="right")
            out[k0:k1] = start + np.searchsorted(ab, v[k0:k1], side="left")
        prev = ab[-1]
    i0, i1 = found
    if last < first:
        raise SignalError(
            f"level window of {window_deg:g} deg is longer than the record's {a_last - a_first:.1f} deg; "
            "use a shorter window"
        )
    keep = i1 > i0
    return AngleWindows(centres[keep], i0[keep], i1[keep], float(window_deg), int(n))


def spl_history_angle(
    x: np.ndarray,
    crank_deg: np.ndarray | Callable[[int, int], np.ndarray] | AngleWindows,
    *,
    window_deg: float = 10.0,
    hop_deg: float | None = None,
    ref: float = P_REF,
    fs: float | None = None,
    t0: float = 0.0,
) -> LevelHistory:
    """Level history over sliding windows in crank angle.

    Parameters
    ----------
    x : ndarray
        Samples in SI units.
    crank_deg : ndarray, callable or AngleWindows
        Unwrapped crank angle of every sample (deg, non-decreasing), e.g.
        ``CrankAngle.angle(channel.times())``, or a function of ``(start,
        stop)`` giving them (see :func:`angle_windows`); or the windows
        themselves, made once by :func:`angle_windows` for several signals
        on the same samples (``window_deg`` and ``hop_deg`` are then theirs).
    window_deg : float
        Window length in crank degrees; a window holds the samples with
        ``centre - w/2 <= angle < centre + w/2``.
    hop_deg : float, optional
        Step between window centres in deg; default a quarter window.
    ref : float
        Reference value.
    fs, t0 : float, optional
        Sample rate and first-sample time, to give window-centre times.

    Returns
    -------
    LevelHistory
        Windows centred on multiples of ``hop_deg`` that lie wholly inside
        the record; windows without samples are dropped.
    """
    x = _check_signal(x)
    ref = _check_ref(ref)
    if isinstance(crank_deg, AngleWindows):
        win = crank_deg
        if win.n != x.size:
            raise SignalError(f"level windows are over {win.n} samples, the signal has {x.size}")
    else:
        win = angle_windows(crank_deg, x.size, window_deg=window_deg, hop_deg=hop_deg)
    lev, cnt = _window_levels(x, win.i0, win.i1, ref)
    times = t0 + (win.i0 + win.i1 - 1) / 2.0 / fs if fs else np.full(win.centres.shape, np.nan)
    return LevelHistory(lev, times, win.centres, cnt, win.window_deg, "crank_deg", ref)


def energy_average_db(levels_db: np.ndarray, weights: np.ndarray | None = None) -> float:
    """Energy (power) average of levels: ``10 log10(sum(w 10^(L/10)) / sum(w))``.

    This is the "average noise level" of a filtered SPL history (seed 004,
    section 8), not the arithmetic mean of the dB values, which is lower
    for any history that is not constant.
    """
    lv = np.asarray(levels_db, dtype=np.float64)
    if lv.size == 0:
        raise SignalError("no levels to average")
    w = np.ones_like(lv) if weights is None else np.asarray(weights, dtype=np.float64)
    if w.shape != lv.shape or np.any(w < 0) or not np.sum(w) > 0:
        raise SignalError("weights must be non-negative, one per level, and not all zero")
    finite = np.isfinite(lv)
    top = np.max(lv[finite]) if np.any(finite) else -np.inf
    if not np.isfinite(top):
        return float(top)
    # factor out the largest level so that 10^(L/10) cannot overflow
    p = np.where(finite, 10.0 ** ((lv - top) / 10.0), 0.0)
    return float(top + 10.0 * np.log10(np.sum(w * p) / np.sum(w)))


# ---------------------------------------------------------------- a recording's level table
def level_channels(rec: Recording) -> list[Channel]:
    """The channels :func:`level_table` makes histories of: the microphones, else the accelerometers."""
    return [c for c in rec if c.role == "sound_pressure"] or [c for c in rec if c.role == "acceleration"]


def level_table(
    rec: Recording,
    ca: CrankAngle,
    band: tuple[float, float],
    *,
    window_deg: float = 10.0,
    hop_deg: float = 2.0,
    on_step: Callable[[], None] | None = None,
) -> tuple[pd.DataFrame, dict[str, dict[str, Any]]]:
    """Level histories against crank angle of the microphones (dB re 20 uPa),
    or of the accelerometers when there are none (dB re 1 um/s^2), raw and
    band-passed, and their energy averages (seed 004 section 8's "average
    noise level" is that of the band-passed SPL).

    Returns
    -------
    table : DataFrame
        Columns crank_deg, time_s, then ``<channel>_raw_db`` and
        ``<channel>_filtered_db`` per channel (rows: window centres common to
        all channels).
    levels : dict
        Per channel: role, reference, window_deg, raw/filtered equivalent
        level of the whole record and energy average of the history (dB).

    ``on_step()`` is called after each channel (a caller's progress bar);
    without it a bar of its own ("levels") counts the channels.
    """
    chans = level_channels(rec)
    levels: dict[str, dict[str, Any]] = {}
    cols: dict[str, pd.Series] = {}
    bar = StepBar(len(chans), "levels") if on_step is None else None
    for c in chans:
        ref = reference_for(c.role)
        x = c.read()
        y = bandpass(x, c.fs, band[0], band[1])
        # one set of windows for both, from the crank angle evaluated block by block
        win = angle_windows(lambda a, b, c=c: ca.angle(c.times(a, b)), c.n, window_deg=window_deg, hop_deg=hop_deg)
        raw = spl_history_angle(x, win, ref=ref, fs=c.fs, t0=c.t0)
        fil = spl_history_angle(y, win, ref=ref, fs=c.fs, t0=c.t0)
        key = np.round(raw.crank_deg / hop_deg).astype(np.int64)
        cols[f"{c.name}_raw_db"] = pd.Series(raw.level_db, index=key)
        cols[f"{c.name}_filtered_db"] = pd.Series(fil.level_db, index=key)
        cols.setdefault("time_s", pd.Series(raw.times, index=key))
        levels[c.name] = {
            "role": c.role,
            "side": c.side,
            "reference": ref,
            "unit": "dB re 20 uPa" if c.role == "sound_pressure" else "dB re 1 um/s^2",
            "window_deg": window_deg,
            "raw_leq_db": level_db(x, ref),
            "filtered_leq_db": level_db(y, ref),
            "raw_energy_average_db": raw.energy_average_db(),
            "filtered_energy_average_db": fil.energy_average_db(),
            "filtered_max_db": float(np.max(fil.level_db)),
            "band_hz": [float(band[0]), float(band[1])],
        }
        (on_step or bar)()
    if bar is not None:
        bar.close()
    if not cols:
        return pd.DataFrame(columns=["crank_deg", "time_s"]), levels
    keys = [v.index for v in cols.values()]
    if all(k.equals(keys[0]) for k in keys[1:]):  # windows common to all channels: no alignment needed
        tab = pd.DataFrame({k: v.to_numpy() for k, v in cols.items()}, index=keys[0]).dropna()
    else:
        tab = pd.DataFrame(cols).dropna()
    tab.insert(0, "crank_deg", tab.index.to_numpy() * hop_deg)
    time = tab.pop("time_s")
    tab.insert(1, "time_s", time)
    return tab.reset_index(drop=True), levels
