"""Removal of stationary tones (spectral lines) before event detection.

A stationary tone in the band (a fan, the dynamometer, an electrical
pick-up) does not trigger the detector, whose background follows it, but it
masks what happens under it: the band power of a weak slap next to the tone
is a small change on top of a large constant, and the AIC onset picker sees
the tone as noise of a large variance.  Since a tone is predictable and a
slap is not, the tone can be taken out of the waveform before any of that.

The record is cut into frames shorter than a few engine cycles, each
windowed by a square-root Hann window at 50 % overlap (the squared window
sums to one: analysis and synthesis reconstruct the record exactly when
nothing is changed).  A *line* is a frequency bin whose median power over
all frames stands ``threshold_db`` above the median of its neighbours in
frequency, extended to the neighbouring bins still 3 dB above them (the
window's main lobe).  In every frame, the line bins are set to zero (a
notch that follows the frame: clipping them to the noise level instead,
phase kept, would leave a coherent tone at that level): the tone goes, and
of the noise and of an event only the few line bins are lost (a tone takes
5 bins of 25 Hz; a damped sine of 0.4 ms decay is 800 Hz wide).

Why frames of a few cycles at most: slap events repeat every cycle, so a
frame spanning many cycles resolves their spectrum into a comb of lines at
multiples of the cycle frequency, which would be taken for tones.  A frame
of ``n`` cycles makes the comb's teeth at most ``n`` times (10 log10 n dB)
the mean, well below the threshold for ``n <= 3``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from slapsig.errors import SignalError

__all__ = ["ToneRemoval", "remove_tones"]


@dataclass(frozen=True)
class ToneRemoval:
    """A record with its stationary tones removed.

    Attributes
    ----------
    signal : ndarray
        The record without the tones (same length and units).
    line_freqs : ndarray
        Centre frequency of each line removed, Hz (power-weighted over its
        bins).
    line_db : ndarray
        Each line's peak above its neighbourhood, dB (frame median power).
    frame : int
        Frame length in samples.
    mask : ndarray of bool
        Bins of the frame spectrum that were set to zero.
    """

    signal: np.ndarray
    line_freqs: np.ndarray
    line_db: np.ndarray
    frame: int
    mask: np.ndarray


def remove_tones(
    x: np.ndarray,
    fs: float,
    *,
    band: tuple[float, float] | None = None,
    frame_s: float = 0.04,
    threshold_db: float = 10.0,
    neighbourhood_hz: float = 300.0,
    max_median_frames: int = 2000,
    chunk_frames: int = 128,
) -> ToneRemoval:
    """Remove the stationary tones of a record (module notes).

    Parameters
    ----------
    x : ndarray
        The record (1-D, finite).
    fs : float
        Sample rate in Hz.
    band : (float, float), optional
        Only lines inside this band (Hz) are removed; default all.
    frame_s : float
        Frame length in s, rounded to a power of two of samples (at least
        64); keep it below about three engine cycles (module notes).
    threshold_db : float
        How far a bin's median power must stand above its neighbourhood to
        be a line.
    neighbourhood_hz : float
        Width of the frequency neighbourhood (the noise level of a bin is
        the median over this width of the frames' median powers).
    max_median_frames : int
        The median over frames uses at most this many evenly strided frames
        (long records stay linear in cost).
    chunk_frames : int
        Frames transformed at a time (bounds memory).

    Returns
    -------
    ToneRemoval
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1 or x.size == 0:
        raise SignalError(f"expected a non-empty 1-D signal, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise SignalError("signal holds NaN or inf samples; repair or crop them before removing tones")
    if not (fs > 0 and frame_s > 0 and threshold_db > 0 and neighbourhood_hz > 0):
        raise SignalError(
            f"sample rate {fs!r}, frame {frame_s!r} s, threshold {threshold_db!r} dB and "
            f"neighbourhood {neighbourhood_hz!r} Hz must be positive"
        )
    n = x.size
    frame = int(2 ** max(6, int(round(np.log2(frame_s * fs)))))
    while frame > 64 and frame > n:
        frame //= 2
    hop = frame // 2
    # periodic Hann: its square root, squared, sums to one at 50 % overlap
    win = np.sqrt(0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(frame) / frame))
    # frames start every hop from -hop (zeros outside the record), so that
    # every sample of the record lies in exactly two frames
    starts = np.arange(0, n + hop + 1, hop, dtype=np.int64) - hop
    nbins = frame // 2 + 1
    freqs = np.arange(nbins) * fs / frame
    empty = ToneRemoval(x.copy(), np.empty(0), np.empty(0), frame, np.zeros(nbins, dtype=bool))
    if starts.size < 3:
        return empty

    def frames(s: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Sample indices of frames starting at ``s`` and where they lie in the record (None: all)."""
        idx = s[:, None] + np.arange(frame)[None, :]
        inside = None if idx[0, 0] >= 0 and idx[-1, -1] < n else (idx >= 0) & (idx < n)
        return idx, inside

    def spectra(s: np.ndarray) -> np.ndarray:
        idx, inside = frames(s)
        seg = x[idx] if inside is None else np.where(inside, x[np.clip(idx, 0, n - 1)], 0.0)
        return np.fft.rfft(seg * win, axis=1)

    # median power of every bin over (a stride of) the frames
    pick = starts[:: max(1, starts.size // max_median_frames)]
    power = np.empty((pick.size, nbins))
    for a in range(0, pick.size, chunk_frames):
        power[a : a + chunk_frames] = np.abs(spectra(pick[a : a + chunk_frames])) ** 2
    med = np.median(power, axis=0, overwrite_input=True)
    del power
    k = max(3, int(round(neighbourhood_hz * frame / fs)) | 1)
    level = ndimage.median_filter(med, size=k, mode="nearest")
    level = np.maximum(level, np.finfo(np.float64).tiny)
    core = med > level * 10.0 ** (threshold_db / 10.0)
    core[0] = False  # the mean is not a tone of the band
    if band is not None:
        core &= (freqs >= band[0]) & (freqs <= band[1])
    if not np.any(core):
        return empty
    # the window's main lobe around each line, down to 3 dB above the level
    mask = ndimage.binary_propagation(core, mask=med > 2.0 * level)
    mask[0] = False
    lab, nlines = ndimage.label(mask)
    idx = np.arange(1, nlines + 1)
    w = med * mask
    line_freqs = np.asarray(ndimage.sum(w * freqs, lab, idx) / ndimage.sum(w, lab, idx))
    line_db = 10.0 * np.log10(np.asarray(ndimage.maximum(med / level, lab, idx)))
    cols = np.flatnonzero(mask)
    out = np.zeros(n)
    for a in range(0, starts.size, chunk_frames):
        s = starts[a : a + chunk_frames]
        spec = spectra(s)
        spec[:, cols] = 0.0
        y = np.fft.irfft(spec, n=frame, axis=1) * win
        # overlap-add: frames at a 50 % hop, so odd and even frames do not overlap among themselves
        # (the parts of the first and last frames outside the record are dropped)
        for par in (0, 1):
            ss = s[par::2]
            if ss.size:
                idx, inside = frames(ss)
                if inside is None:
                    out[idx.ravel()] += y[par::2].ravel()
                else:
                    out[idx[inside]] += y[par::2][inside]
    return ToneRemoval(out, line_freqs, line_db, frame, mask)
