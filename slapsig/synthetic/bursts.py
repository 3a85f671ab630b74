"""Modal bursts: impacts exciting lightly damped modes, synthesised exactly.

An event is a half-sine impact force of duration ``T`` (its rise time) that
starts at the onset ``t0``, of unit area:

    f(tau) = pi / (2 T) sin(pi tau / T),   0 <= tau <= T

and each mode it excites answers with the impulse response
``a e^(-sigma tau) sin(omega_d tau)``, ``sigma = zeta omega_n``,
``omega_d = omega_n sqrt(1 - zeta^2)`` (``omega_n = 2 pi f_n``, natural
frequency; the signed modal amplitude ``a`` holds the mode shapes' product
at source and sensor).  Sampled, the response is the impulse-invariant
one-pole filter ``y[n] = x[n] + p y[n-1]`` with the complex pole
``p = exp(s / fs)``, ``s = -sigma + i omega_d``, driven by the sampled
impact ``x[k] = a kappa f(t_k - t0) / fs`` and read as ``Im y``.  The
complex factor ``kappa`` (within about ``(omega / fs)^2 / 12`` of 1) makes
the sampled convolution equal the continuous one once the impact is over:

    kappa = e^(s delta) I / sum_j f(t_j - t0) p^-j / fs,
    I = int_0^T f(tau) e^(-s tau) dtau = (pi / (2 T)) b (1 + e^(-s T)) / (s^2 + b^2),  b = pi / T

(``delta`` = first sample time minus ``t0``; the integral is the Laplace
transform of the half-sine), so the ringing has exactly the mode's
frequency, damping and amplitude, and during the impact the samples follow
the continuous response to O((omega / fs)^2).  A whole record is one ``lfilter`` per sensor
and mode, however many events overlap; the bursts of single events, for
their peaks and SNRs, are the same sums on short windows
(:func:`event_windows`).

SNR of an event (as ../shared/cases/README.md defines it): the event's own
in-band peak, ``max |bandpass(burst)|`` of its burst alone on its own side,
over the in-band RMS of the broadband noise, ``std(bandpass(noise))``;
``bandpass`` is slapsig's zero-phase Butterworth band-pass
(:func:`slapsig.signal.filters.bandpass`, 450-3500 Hz by default).
Tones, combustion, knock and the ringing of other events do not count.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal as sps

from slapsig.signal.filters import bandpass, design_bandpass

__all__ = [
    "ModalExcitation",
    "pulse_samples",
    "poles",
    "synthesise",
    "event_windows",
    "event_peaks",
    "scaled_noise",
    "WINDOW_PRE_S",
    "WINDOW_POST_S",
]

#: Window of a single event's burst: before the onset (room for the zero-phase
#: filter's precursor) and after it (the peak of a multi-mode burst comes within a
#: beat period of its closest modes, which are at least 6 % apart).
WINDOW_PRE_S = 5e-3
WINDOW_POST_S = 40e-3
#: Events whose peaks are found at a time in :func:`event_peaks` (memory).
_CHUNK = 2048


@dataclass(frozen=True, eq=False)
class ModalExcitation:
    """Impacts on one sensor, one row per (event, mode) pair.

    Attributes
    ----------
    event : ndarray of int
        Row of the event in the plan.
    onset_s : ndarray
        Onset of the impact on this sensor, s (recording time).
    rise_s : ndarray
        Impact duration, s.
    f_hz, zeta : ndarray
        Natural frequency and damping ratio of the mode.
    mode : ndarray of int
        Which mode (pairs with the same mode share one filter).
    coef : ndarray
        Signed modal amplitude of the impulse response, m/s^2.
    """

    event: np.ndarray
    onset_s: np.ndarray
    rise_s: np.ndarray
    f_hz: np.ndarray
    zeta: np.ndarray
    mode: np.ndarray
    coef: np.ndarray

    def __len__(self) -> int:
        return int(self.event.size)

    def scaled(self, factor_per_event: np.ndarray) -> ModalExcitation:
        """A copy with ``coef`` times the factor of each pair's event."""
        return ModalExcitation(
            self.event,
            self.onset_s,
            self.rise_s,
            self.f_hz,
            self.zeta,
            self.mode,
            self.coef * factor_per_event[self.event],
        )

    def delayed(self, delay_s: float, gain: float = 1.0) -> ModalExcitation:
        """A copy arriving ``delay_s`` later with ``gain`` times the amplitudes."""
        return ModalExcitation(
            self.event, self.onset_s + delay_s, self.rise_s, self.f_hz, self.zeta, self.mode, self.coef * gain
        )

    @staticmethod
    def concat(parts: list[ModalExcitation]) -> ModalExcitation:
        """One excitation from several."""
        names = ("event", "onset_s", "rise_s", "f_hz", "zeta", "mode", "coef")
        if not parts:
            empty = [np.zeros(0, dtype=np.int64)] + [np.zeros(0)] * 4 + [np.zeros(0, dtype=np.int64), np.zeros(0)]
            return ModalExcitation(*empty)
        return ModalExcitation(*[np.concatenate([getattr(p, n) for p in parts]) for n in names])


def pulse_samples(onset_s: np.ndarray, rise_s: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """First sample index and samples ``f(t_k - t0) / fs`` of each impact.

    Returns ``k0`` (n,) and ``x`` (n, K): sample ``k0 + j`` carries ``x[:, j]``
    (zero past the impact's end), ``K`` = the longest impact plus two samples.
    """
    onset_s = np.asarray(onset_s, dtype=np.float64)
    rise_s = np.asarray(rise_s, dtype=np.float64)
    k0 = np.ceil(onset_s * fs - 1e-9).astype(np.int64)
    big_k = int(np.ceil(float(rise_s.max(initial=0.0)) * fs)) + 2
    tau = (k0[:, None] + np.arange(big_k)[None, :]) / fs - onset_s[:, None]
    tr = rise_s[:, None]
    inside = (tau >= 0.0) & (tau <= tr)
    x = np.where(inside, np.pi / (2.0 * tr) * np.sin(np.pi * np.clip(tau, 0.0, None) / tr), 0.0) / fs
    return k0, x


def poles(f_hz: np.ndarray, zeta: np.ndarray, fs: float) -> np.ndarray:
    """Complex poles per sample, ``exp((-zeta omega_n + i omega_d) / fs)``."""
    wn = 2.0 * np.pi * np.asarray(f_hz, dtype=np.float64)
    z = np.asarray(zeta, dtype=np.float64)
    return np.exp((-z * wn + 1j * wn * np.sqrt(1.0 - z**2)) / fs)


def _drive(exc: ModalExcitation, fs: float, t_start: float = 0.0):
    """Pulse samples and complex weights ``coef kappa`` of each pair (module docstring)."""
    k0, x = pulse_samples(exc.onset_s - t_start, exc.rise_s, fs)
    pole = poles(exc.f_hz, exc.zeta, fs)
    s = np.log(pole) * fs  # -sigma + i omega_d, 1/s
    pw = pole[:, None] ** np.arange(x.shape[1])[None, :]
    t_rise = exc.rise_s
    b = np.pi / t_rise
    exact = (np.pi / (2.0 * t_rise)) * b * (1.0 + np.exp(-s * t_rise)) / (s * s + b * b)
    delta = k0 / fs - (exc.onset_s - t_start)
    kappa = np.exp(s * delta) * exact / (x / pw).sum(axis=1)
    return k0, x, pw, exc.coef * kappa


def synthesise(exc: ModalExcitation, n: int, fs: float, t_start: float = 0.0) -> np.ndarray:
    """The sum of all bursts of ``exc`` on ``n`` samples from time ``t_start``."""
    out = np.zeros(n)
    if len(exc) == 0:
        return out
    k0, x, _, weight = _drive(exc, fs, t_start)
    idx = k0[:, None] + np.arange(x.shape[1])[None, :]
    w = x * weight[:, None]
    for m in np.unique(exc.mode):
        sel = exc.mode == m
        ii, ww = idx[sel].ravel(), w[sel].ravel()
        keep = (ii >= 0) & (ii < n)
        if not keep.any():
            continue
        drive = np.bincount(ii[keep], weights=ww[keep].real, minlength=n) + 1j * np.bincount(
            ii[keep], weights=ww[keep].imag, minlength=n
        )
        first = int(ii[keep].min())
        p = poles(exc.f_hz[sel][:1], exc.zeta[sel][:1], fs)[0]
        # impacts before the record's start ring into it: their pulses were cut, so those
        # events must start inside [t_start, ...) (the caller's pre-roll)
        out[first:] += sps.lfilter([1.0], [1.0, -p], drive[first:]).imag
    return out


def _decompose(exc: ModalExcitation, n_events: int, fs: float):
    """Each event's burst as ``Im(A @ P) + D``: per-mode powers ``P`` and corrections ``D`` of the pulse.

    For pair ``i`` (mode ``mu``, pole ``p``) with partial sums
    ``S[j] = sum_{l <= j} x[l] p^-l`` of its ``K`` pulse samples and weight
    ``c = coef kappa``, the response ``m`` samples after the pulse's first
    sample is ``Im(c p^m S[min(m, K-1)])``: ``Im(a P_mu[m])`` with
    ``a = c S[K-1]`` and ``P_mu[m] = p^m``, plus a correction
    ``Im(c p^m (S[m] - S[K-1]))`` during the pulse (``m < K-1``).
    Returns ``A`` (n_events, n_modes) complex, ``D`` (n_events, K), the
    modes' poles (n_modes,) and each event's first pulse sample.
    """
    k0, x, pw, weight = _drive(exc, fs)
    big_k = x.shape[1]
    uniq, mu = np.unique(exc.mode, return_inverse=True)
    first = np.zeros(uniq.size, dtype=np.int64)
    first[mu[::-1]] = np.arange(len(exc))[::-1]
    pole = poles(exc.f_hz[first], exc.zeta[first], fs)
    partial = np.cumsum(x / pw, axis=1)
    a_pair = weight * partial[:, -1]
    corr = (weight[:, None] * pw * (partial - partial[:, -1:])).imag
    a_mat = np.zeros((n_events, uniq.size), dtype=np.complex128)
    np.add.at(a_mat, (exc.event, mu), a_pair)
    d_mat = np.zeros((n_events, big_k))
    np.add.at(d_mat, exc.event, corr)
    start = np.zeros(n_events, dtype=np.int64)
    start[exc.event] = k0
    return a_mat, d_mat, pole, start


def _window_len(fs: float) -> tuple[int, int]:
    return int(round(WINDOW_PRE_S * fs)), int(round(WINDOW_POST_S * fs))


def event_windows(exc: ModalExcitation, n_events: int, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """Each event's own burst on a window around its onset.

    Returns ``start`` (n_events,), the recording sample of each window's
    first sample (may be negative), and ``w`` (n_events, L), the bursts; an
    event without pairs has zeros.  The window holds :data:`WINDOW_PRE_S`
    before the first impact sample and :data:`WINDOW_POST_S` after it; every
    pair of one event must have the same onset and impact (one sensor).
    The same samples as :func:`synthesise` of that event alone.
    """
    pre, post = _window_len(fs)
    w = np.zeros((n_events, pre + post))
    start = np.zeros(n_events, dtype=np.int64)
    if len(exc) == 0:
        return start, w
    a_mat, d_mat, pole, k0 = _decompose(exc, n_events, fs)
    powers = pole[:, None] ** np.arange(post)[None, :]
    w[:, pre:] = (a_mat @ powers).imag
    w[:, pre : pre + d_mat.shape[1]] += d_mat
    return k0 - pre, w


def event_peaks(
    exc: ModalExcitation, n_events: int, fs: float, band: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Raw peak ``max |w|`` and in-band peak ``max |bandpass(w)|`` of each event's
    window (:func:`event_windows`), without filtering each window.

    The band-pass is linear and time-invariant, so the filtered window is
    ``Im(A @ bandpass(P)) + D @ bandpass(impulses)`` (:func:`_decompose`): one
    filter per mode and per pulse sample instead of one per event.  The last
    15 % of the window is tapered (half cosine) before filtering and left out
    of both peaks, so that cutting a long ringing does not count.
    """
    pre, post = _window_len(fs)
    size = pre + post
    raw, inband = np.zeros(n_events), np.zeros(n_events)
    if len(exc) == 0:
        return raw, inband
    a_mat, d_mat, pole, _ = _decompose(exc, n_events, fs)
    keep = int(0.85 * size)
    taper = np.ones(size)
    taper[keep:] = 0.5 * (1.0 + np.cos(np.pi * np.arange(size - keep) / (size - keep)))
    powers = np.zeros((pole.size, size), dtype=np.complex128)
    powers[:, pre:] = pole[:, None] ** np.arange(post)[None, :]
    impulses = np.zeros((d_mat.shape[1], size))
    impulses[np.arange(d_mat.shape[1]), pre + np.arange(d_mat.shape[1])] = 1.0
    sos = design_bandpass(fs, band[0], band[1]).sos
    bp_pow = sps.sosfiltfilt(sos, (powers * taper).real, axis=1) + 1j * sps.sosfiltfilt(
        sos, (powers * taper).imag, axis=1
    )
    bp_imp = sps.sosfiltfilt(sos, impulses * taper, axis=1)
    # Im(A P) = Re(A) Im(P) + Im(A) Re(P), and the correction: one real product per output
    ar = np.hstack([a_mat.real, a_mat.imag, d_mat])
    basis = np.vstack([powers.imag, powers.real, impulses])[:, :keep]
    basis_bp = np.vstack([bp_pow.imag, bp_pow.real, bp_imp])[:, :keep]
    for a in range(0, n_events, _CHUNK):
        b = min(a + _CHUNK, n_events)
        raw[a:b] = np.abs(ar[a:b] @ basis).max(axis=1)
        inband[a:b] = np.abs(ar[a:b] @ basis_bp).max(axis=1)
    return raw, inband


def scaled_noise(
    rng: np.random.Generator, n: int, fs: float, band: tuple[float, float], inband_rms: float, span: slice
) -> np.ndarray:
    """White Gaussian noise whose in-band RMS over ``span`` is exactly ``inband_rms``."""
    x = rng.standard_normal(n)
    have = float(np.std(bandpass(x, fs, band[0], band[1])[span]))
    return x * (inband_rms / have)
