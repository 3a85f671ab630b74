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

from dataclasses import dataclass

import numpy as np

from model.acoustics import P_REF_PA
from slapsig.errors import SignalError

__all__ = [
    "P_REF",
    "REFERENCES",
    "reference_for",
    "LevelHistory",
    "level_db",
    "spl_history",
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


def _window_sums(x2: np.ndarray, i0: np.ndarray, i1: np.ndarray) -> np.ndarray:
    """Sums ``x2[i0:i1]`` for many windows in O(N + windows).

    A single running sum would carry an absolute rounding error of about
    ``eps * sum(x2)`` into every window, so that a quiet window after a loud
    burst (80 dB louder) loses 1e-4 dB.  Instead the running sum restarts
    every ``B`` samples (``B`` at least the longest window): a window spans at
    most two blocks, and its error is ``eps`` times the energy of those two.
    """
    n = x2.size
    b = max(4096, int(np.max(i1 - i0, initial=1)))
    nb = -(-n // b)
    local = np.zeros((nb, b + 1))
    padded = np.zeros(nb * b)
    padded[:n] = x2
    np.cumsum(padded.reshape(nb, b), axis=1, out=local[:, 1:])

    def locate(i: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        blk = np.minimum(i // b, nb - 1)
        return blk, i - blk * b

    b0, j0 = locate(i0)
    b1, j1 = locate(i1)
    total = local[:, b]
    # b1 - b0 is 0 or 1 because windows are no longer than a block
    return local[b1, j1] - local[b0, j0] + np.where(b1 > b0, total[b0], 0.0)


def _window_levels(x: np.ndarray, i0: np.ndarray, i1: np.ndarray, ref: float) -> tuple[np.ndarray, np.ndarray]:
    """Levels of windows ``x[i0:i1]`` (see :func:`_window_sums`)."""
    n = (i1 - i0).astype(np.int64)
    with np.errstate(invalid="ignore", divide="ignore"):
        ms = np.maximum(_window_sums(x * x, i0, i1), 0.0) / n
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


def spl_history_angle(
    x: np.ndarray,
    crank_deg: np.ndarray,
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
    crank_deg : ndarray
        Unwrapped crank angle of every sample (deg, non-decreasing), e.g.
        ``CrankAngle.angle(channel.times())``.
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
    a = np.asarray(crank_deg, dtype=np.float64)
    if a.shape != x.shape:
        raise SignalError(f"crank angle has {a.shape} samples, signal {x.shape}; give one angle per sample")
    if not window_deg > 0:
        raise SignalError(f"level window {window_deg!r} deg must be positive")
    if np.any(np.diff(a) < 0):
        raise SignalError("crank angle must be non-decreasing (unwrapped); pass CrankAngle.angle(t)")
    hop = window_deg / 4 if hop_deg is None else float(hop_deg)
    half = window_deg / 2.0
    first = np.ceil((a[0] + half) / hop) * hop
    last = a[-1] - half
    if last < first:
        raise SignalError(
            f"level window of {window_deg:g} deg is longer than the record's {a[-1] - a[0]:.1f} deg; "
            "use a shorter window"
        )
    centres = np.arange(first, last + 1e-9 * hop, hop)
    i0 = np.searchsorted(a, centres - half, side="left")
    i1 = np.searchsorted(a, centres + half, side="left")
    keep = i1 > i0
    centres, i0, i1 = centres[keep], i0[keep], i1[keep]
    lev, n = _window_levels(x, i0, i1, ref)
    times = t0 + (i0 + i1 - 1) / 2.0 / fs if fs else np.full(centres.shape, np.nan)
    return LevelHistory(lev, times, centres, n, float(window_deg), "crank_deg", ref)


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
