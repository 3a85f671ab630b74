"""Features of detected events: the peak frequency from the CWT power
(seed 004 eqs 18-19) and the duration of the burst."""

from __future__ import annotations

import math

import numpy as np

from slapsig.events.cf import envelope_power
from slapsig.signal import wavelets as _cwt

__all__ = ["peak_frequencies", "durations"]


def _decimation(fs: float, freqs: np.ndarray, omega0: float) -> int:
    """The largest exact decimation of a CWT at ``freqs``
    (:func:`slapsig.signal.wavelets.max_decimation`), at most 16."""
    return max(1, min(_cwt.max_decimation(fs, freqs, omega0=omega0), 16))


def peak_frequencies(
    x: np.ndarray,
    fs: float,
    centres: np.ndarray,
    *,
    band: tuple[float, float] = (450.0, 3500.0),
    omega0: float = 8.0,
    voices_per_octave: float = 12.0,
    chunk: int = 128,
) -> np.ndarray:
    """Frequency of the largest CWT power of the events at sample indices
    ``centres``, above each scale's background.

    The Torrence-Compo power (whose labels are Fourier frequencies, so a
    tone's power peaks at its own frequency) is computed on segments of
    ``+-3`` largest scales around each centre (the wavelet's weight beyond is
    below 1 %), laid end to end in one transform.  At each centre the power
    above the segment's median power of the same scale is the event's own (a
    stationary tone, constant in time, drops out); its maximum over frequency
    is refined by a parabola in log-frequency.
    """
    centres = np.asarray(centres, dtype=np.int64)
    if centres.size == 0:
        return np.empty(0)
    x = np.asarray(x, dtype=np.float64)
    f = _cwt.frequencies(band[0], band[1], voices_per_octave=voices_per_octave)
    D = _decimation(fs, f, omega0)
    half = int(math.ceil(3.0 * float(np.max(_cwt.scales_for(f, omega0))) * fs / D)) * D
    seg = 2 * half + D
    offs = np.arange(-half, half + D)
    out = np.empty(centres.size)
    lf = np.log(f)
    step = (lf[-1] - lf[0]) / (f.size - 1) if f.size > 1 else 0.0
    for a in range(0, centres.size, chunk):
        c = centres[a : a + chunk]
        idx = c[:, None] + offs[None, :]
        valid = (idx >= 0) & (idx < x.size)
        segs = np.where(valid, x[np.clip(idx, 0, x.size - 1)], 0.0).ravel()
        res = _cwt.cwt(segs, fs, f, omega0=omega0, decimate=D, output="power")
        pw = res.power[:, : c.size * (seg // D)].reshape(f.size, c.size, seg // D)
        # the median over the segment, sorted in the transform's float32
        srt = np.sort(pw, axis=2)
        k = pw.shape[2] // 2
        med = srt[:, :, k].astype(np.float64)
        if pw.shape[2] % 2 == 0:
            med = (srt[:, :, k - 1].astype(np.float64) + med) / 2.0
        p = np.maximum(pw[:, :, half // D].astype(np.float64) - med, 1e-300)
        j = np.argmax(p, axis=0)
        lp = np.log(p)
        jm, jp = np.clip(j - 1, 0, f.size - 1), np.clip(j + 1, 0, f.size - 1)
        cols = np.arange(c.size)
        y0, y1, y2 = lp[jm, cols], lp[j, cols], lp[jp, cols]
        den = y0 - 2 * y1 + y2
        inner = (j > 0) & (j < f.size - 1) & (den < 0)
        shift = np.where(inner, 0.5 * (y0 - y2) / np.where(inner, den, 1.0), 0.0)
        out[a : a + chunk] = np.exp(lf[j] + shift * step)
    return out


def durations(
    y: np.ndarray, fs: float, onsets: np.ndarray, *, drop_db: float = 20.0, max_s: float = 0.02
) -> np.ndarray:
    """Time in ms from each onset until the squared envelope of ``y`` has
    fallen ``drop_db`` below its maximum after the onset (within ``max_s``;
    an event that rings into the next one is cut there by the next rise)."""
    onsets = np.asarray(onsets, dtype=np.int64)
    out = np.full(onsets.size, np.nan)
    L = int(round(max_s * fs))
    for i, o in enumerate(onsets):
        a, b = max(0, o), min(y.size, o + L)
        if b - a < 8:
            continue
        env = envelope_power(np.asarray(y[max(0, a - 256) : min(y.size, b + 256)], dtype=np.float64))[
            a - max(0, a - 256) :
        ][: b - a]
        k = int(np.argmax(env))
        below = np.flatnonzero(env[k:] < env[k] * 10 ** (-drop_db / 10.0))
        out[i] = ((k + (below[0] if below.size else env.size - k)) / fs) * 1e3
    return out
