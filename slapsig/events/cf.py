"""Characteristic functions of the detector: what each channel is turned
into before anything is picked.

Per channel (:func:`channel_signals`):

- stationary tones removed (:func:`slapsig.signal.tones.remove_tones`): a
  tone masks weak events near its frequency and biases onsets;
- ``y``, the zero-phase band-pass of the band (450-3500 Hz by default,
  seed 004 section 7): the waveform the per-cycle class templates are fitted
  to and the event amplitudes are read from;
- ``e``, the AR prediction error (:func:`slapsig.signal.prewhiten.prewhiten`,
  Sawalhi & Randall 2007): the ringing already under way is predicted and
  removed, so an event's energy appears where it arrives (module notes of
  :mod:`slapsig.events.detection` for what this is used for and why);
- the in-band noise RMS of ``y`` (:func:`band_noise_rms`) for each event's
  SNR.

Energy functions on these: the squared analytic envelope, block-wise
(:func:`envelope_power`), and the ratio of the energy arriving over a short
window ahead of each sample to the energy over a longer window behind it
(:func:`lead_trail_ratio`): new energy arriving, not the energy level, so
the tail of a strong event does not trigger while a later event on top of it
still does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage, signal

from slapsig.errors import SignalError
from slapsig.signal.filters import bandpass
from slapsig.signal.prewhiten import prewhiten
from slapsig.signal.tones import remove_tones

__all__ = [
    "ChannelSignals",
    "channel_signals",
    "envelope_power",
    "lead_trail_ratio",
    "band_noise_rms",
    "robust_sigma",
]


@dataclass(frozen=True, eq=False)
class ChannelSignals:
    """The characteristic functions of one channel (module notes).

    Attributes
    ----------
    name, role, side : str
        The channel's (side ``""`` without one).
    fs, t0 : float
        Sample rate (Hz) and time of the first sample (s).
    y : ndarray (float32)
        Band-passed, tones removed (SI units).
    e : ndarray (float32)
        AR prediction error of the same record, divided by its robust
        standard deviation (unit-variance noise).
    e_scale : float
        That standard deviation (SI units).
    noise_rms : float
        In-band RMS of the broadband noise of ``y`` (SI).
    n_tones : int
        Stationary tones removed.
    """

    name: str
    role: str
    side: str
    fs: float
    t0: float
    y: np.ndarray
    e: np.ndarray
    e_scale: float
    noise_rms: float
    n_tones: int

    @property
    def n(self) -> int:
        return int(self.y.size)


def robust_sigma(x: np.ndarray) -> float:
    """1.4826 times the median absolute deviation: the standard deviation of
    Gaussian noise, unmoved by the events on top of it."""
    x = np.asarray(x)
    med = np.median(x)
    return float(1.4826 * np.median(np.abs(x - med)))


def envelope_power(y: np.ndarray, *, block: int = 1 << 16, pad: int = 4096) -> np.ndarray:
    """Squared Hilbert envelope ``|y + j H(y)|^2`` of a band-passed record,
    by FFT in blocks of ``block`` samples overlapping by ``pad`` on each side
    (memory bounded; the blocks join within a few 1e-3 of the mean power)."""
    y = np.asarray(y, dtype=np.float64)
    n = y.size
    env = np.empty(n)
    for a in range(0, n, block):
        b = min(n, a + block)
        lo, hi = max(0, a - pad), min(n, b + pad)
        z = signal.hilbert(y[lo:hi])
        env[a:b] = (z.real**2 + z.imag**2)[a - lo : b - lo]
    return env


def lead_trail_ratio(
    energy: np.ndarray, lead: int, trail: int, *, floor: float = 0.0, wrap: bool = False
) -> np.ndarray:
    """``mean(energy[i : i + lead]) / mean(energy[i - trail : i])`` at every
    sample: new energy arriving (module notes).

    ``floor`` is added to both means (a noise level, so that the ratio of
    two noise-only windows is near one and silence does not blow it up);
    ``wrap`` treats the record as periodic (a cycle average), else windows
    are cut at the ends.
    """
    E = np.asarray(energy, dtype=np.float64)
    n = E.size
    lead, trail = max(1, int(lead)), max(1, int(trail))
    if wrap:
        if lead >= n or trail >= n:
            raise SignalError(f"windows of {lead} and {trail} samples do not fit a period of {n}")
        c = np.concatenate([[0.0], np.cumsum(np.concatenate([E[n - trail :], E, E[:lead]]))])
        i = np.arange(n) + trail
        ahead = (c[i + lead] - c[i]) / lead
        behind = (c[i] - c[i - trail]) / trail
    else:
        c = np.concatenate([[0.0], np.cumsum(E)])
        i = np.arange(n)
        j = np.minimum(i + lead, n)
        k = np.maximum(i - trail, 0)
        ahead = (c[j] - c[i]) / np.maximum(j - i, 1)
        behind = np.where(i > k, (c[i] - c[k]) / np.maximum(i - k, 1), ahead)
    return (ahead + floor) / (behind + floor + np.finfo(np.float64).tiny)


def band_noise_rms(y: np.ndarray, fs: float, *, quantile: float = 0.1, smooth_s: float = 2e-3) -> float:
    """In-band RMS of the noise under a band-passed record.

    The squared envelope of Gaussian noise of RMS ``s`` is exponential with
    mean ``2 s^2``; smoothed over ``smooth_s`` (much longer than its
    correlation time) it stays near that mean where only noise is present,
    and its ``quantile`` over the record (the quietest stretches, between
    events and tones' removal) estimates ``2 s^2``.  In a busy record every
    stretch holds some ringing, so this is an upper bound of the noise.
    """
    env = envelope_power(y)
    w = max(1.0, smooth_s * fs)
    sm = ndimage.uniform_filter1d(env, int(w), mode="nearest")
    q = float(np.quantile(sm[:: max(1, int(w) // 4)], quantile))
    return float(np.sqrt(max(q, 0.0) / 2.0))


def channel_signals(
    x: np.ndarray,
    fs: float,
    *,
    name: str = "signal",
    role: str = "acceleration",
    side: str = "",
    t0: float = 0.0,
    band: tuple[float, float] = (450.0, 3500.0),
    tones: bool = True,
    tone_threshold_db: float = 10.0,
    tone_frame_s: float = 0.04,
    ar_order: int = 32,
    ar_load: float = 1e-3,
) -> ChannelSignals:
    """The characteristic functions of one record (module notes).

    Raises
    ------
    SignalError
        A record that is not 1-D and finite, or too short for the filters.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1 or not np.all(np.isfinite(x)):
        raise SignalError(f"{name}: expected a 1-D finite record, got shape {x.shape} with non-finite samples")
    lo, hi = band
    n_tones = 0
    if tones:
        tr = remove_tones(
            x, fs, band=(0.5 * lo, min(2.0 * hi, 0.5 * fs)), frame_s=tone_frame_s, threshold_db=tone_threshold_db
        )
        x = tr.signal
        n_tones = int(tr.line_freqs.size)
    y = bandpass(x, fs, lo, hi)
    w = prewhiten(x, fs, band_high=hi, order=ar_order, load=ar_load, highpass_hz=lo / 3.0)
    del x
    scale = w.sigma if w.sigma > 0 else float(np.std(w.residual)) or 1.0
    e = (w.residual / scale).astype(np.float32)
    return ChannelSignals(
        name, role, side, float(fs), float(t0), y.astype(np.float32), e, scale, band_noise_rms(y, fs), n_tones
    )
