"""Prewhitening and blind deconvolution of block vibration: linear
prediction (AR), minimum entropy deconvolution (MED) and the spectral
kurtosis band choice.

Linear prediction
-----------------
An AR model ``x[n] = sum_k a_k x[n-k] + e[n]`` fitted to a record by the
Yule-Walker equations (Levinson recursion, :func:`scipy.linalg.solve_toeplitz`)
predicts what is already ringing: the free decay of the block's modes, tones,
the slow combustion response.  The prediction error ``e`` is what is new:
an impulse arriving.  Sawalhi & Randall (2007) use it to separate bearing
impacts from the gear signal.  A band-limited record has no power near
Nyquist, where the inverse filter's gain would be unbounded; the record is
therefore low-passed and the model fitted at a decimated rate whose Nyquist
lies just above the low-pass (:func:`prewhiten`), and ``load`` adds a white
floor of that fraction of the variance to the lag-0 correlation (a ridge).
The fitted filter ``A(z)`` is applied at the full rate as ``A(z^D)`` to
each of the ``D`` polyphase streams: the residual keeps the full time
resolution.

Minimum entropy deconvolution
-----------------------------
Wiggins (1978): the FIR filter ``f`` of ``length`` taps that maximises the
kurtosis (varimax norm) of ``y = f * x``; the fixed-point iteration
``f <- R^{-1} g``, ``R`` the Toeplitz autocorrelation of ``x``,
``g_k = sum_n y_n^3 x_{n-k}``, normalised.  Endo & Randall (2007) apply it
after AR prewhitening to undo the transmission path of gear-tooth impacts.

Spectral kurtosis
-----------------
Antoni (2006): the kurtosis of the STFT coefficients at each frequency,
``SK(f) = <|X|^4> / <|X|^2>^2 - 2``, zero for stationary Gaussian noise and
large where transients dominate.  :func:`kurtogram_band` scans window
lengths and picks the band (of one STFT bin's width) of largest SK, the
fast kurtogram's answer on a dyadic grid of resolutions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg, signal

from slapsig.errors import SignalError

__all__ = [
    "ar_fit",
    "lpc_residual",
    "Whitened",
    "prewhiten",
    "MedResult",
    "med_filter",
    "spectral_kurtosis",
    "kurtogram_band",
]


def _autocorr(x: np.ndarray, lags: int) -> np.ndarray:
    """Biased autocorrelation ``r[0..lags]`` of ``x`` (mean removed), by FFT."""
    x = np.asarray(x, dtype=np.float64)
    x = x - np.mean(x)
    n = x.size
    nfft = 1 << int(np.ceil(np.log2(2 * n - 1)))
    f = np.fft.rfft(x, nfft)
    r = np.fft.irfft(f.real**2 + f.imag**2, nfft)[: lags + 1]
    return r / n


def ar_fit(x: np.ndarray, order: int, *, load: float = 1e-3) -> np.ndarray:
    """Prediction-error filter ``[1, -a_1, ..., -a_p]`` of an AR(``order``)
    model of ``x`` (Yule-Walker, module notes).

    Parameters
    ----------
    x : ndarray
        The record.
    order : int
        Model order p (at least 1, below the record length).
    load : float
        Ridge: the lag-0 correlation is multiplied by ``1 + load``.

    Raises
    ------
    SignalError
        Order out of range, or a record without variance.
    """
    x = np.asarray(x, dtype=np.float64)
    p = int(order)
    if not 1 <= p < x.size // 2:
        raise SignalError(f"AR order {order!r} must be at least 1 and below half the record length ({x.size} samples)")
    r = _autocorr(x, p)
    if not r[0] > 0:
        raise SignalError("AR fit of a record without variance (all samples equal)")
    col = r[:p].copy()
    col[0] *= 1.0 + float(load)
    a = linalg.solve_toeplitz(col, r[1 : p + 1])
    return np.concatenate([[1.0], -a])


def lpc_residual(x: np.ndarray, a: np.ndarray, decimate: int = 1) -> np.ndarray:
    """Prediction error of ``x`` through the filter ``a`` of a model fitted at
    ``1/decimate`` of the rate: ``A(z^D)`` applied at the full rate (each
    polyphase stream is whitened by ``A``; causal, so nothing precedes an
    onset)."""
    d = max(1, int(decimate))
    a = np.asarray(a, dtype=np.float64)
    if d > 1:
        up = np.zeros((a.size - 1) * d + 1)
        up[::d] = a
        a = up
    return signal.lfilter(a, [1.0], np.asarray(x, dtype=np.float64) - np.mean(x))


@dataclass(frozen=True)
class Whitened:
    """A prewhitened record (:func:`prewhiten`).

    Attributes
    ----------
    residual : ndarray
        Prediction error at the full rate, same length as the input.
    coefficients : ndarray
        Prediction-error filter at the decimated rate.
    decimate : int
        Rate of the model: ``fs / decimate``.
    lowpass_hz : float
        Low-pass applied before the fit (zero phase).
    sigma : float
        Robust standard deviation of the residual (1.4826 MAD).
    """

    residual: np.ndarray
    coefficients: np.ndarray
    decimate: int
    lowpass_hz: float
    sigma: float


def lowpassed(x: np.ndarray, fs: float, band_high: float, highpass_hz: float) -> tuple[np.ndarray, int, float]:
    """The record prepared for the AR fit: zero-phase low-pass at 1.5 times
    ``band_high`` (at most 0.43 fs), a 2nd-order causal high-pass at
    ``highpass_hz`` (removes the combustion swing that would take the
    model's dynamic range); returns it with the decimation and the
    low-pass frequency."""
    d = max(1, int(np.floor(fs / (2.0 * 1.7 * band_high))))
    f_lp = min(1.55 * band_high, 0.43 * fs, 0.85 * fs / (2.0 * d))
    lp = signal.butter(10, f_lp, btype="low", fs=fs, output="sos")
    y = signal.sosfiltfilt(lp, np.asarray(x, dtype=np.float64))
    if highpass_hz > 0:
        hp = signal.butter(2, highpass_hz, btype="high", fs=fs, output="sos")
        y = signal.sosfilt(hp, y)
    return y, d, float(f_lp)


def prewhiten(
    x: np.ndarray,
    fs: float,
    *,
    band_high: float = 3500.0,
    order: int = 32,
    load: float = 1e-3,
    highpass_hz: float = 150.0,
) -> Whitened:
    """AR prewhitening of a vibration record (module notes).

    Parameters
    ----------
    x : ndarray
        The record (SI units).
    fs : float
        Sample rate in Hz.
    band_high : float
        Upper edge of the band of interest; the low-pass sits at 1.55 times
        it and the model's rate keeps its Nyquist above that.
    order : int
        AR order at the decimated rate.
    load : float
        Ridge of the Yule-Walker fit.
    highpass_hz : float
        Causal high-pass before the fit (0: none).
    """
    y, d, f_lp = lowpassed(x, fs, band_high, highpass_hz)
    a = ar_fit(y[::d], order, load=load)
    e = lpc_residual(y, a, d)
    med = np.median(e)
    sigma = float(1.4826 * np.median(np.abs(e - med)))
    return Whitened(e, a, d, f_lp, sigma)


@dataclass(frozen=True)
class MedResult:
    """Minimum entropy deconvolution (:func:`med_filter`).

    Attributes
    ----------
    filter : ndarray
        The FIR inverse filter.
    output : ndarray
        ``filter`` applied to the input (causal, ``scipy.signal.lfilter``).
    kurtosis : list of float
        Kurtosis of the output after each iteration.
    """

    filter: np.ndarray
    output: np.ndarray
    kurtosis: list[float]


def med_filter(x: np.ndarray, length: int = 30, *, iterations: int = 30, tol: float = 1e-4) -> MedResult:
    """Minimum entropy deconvolution (Wiggins 1978; module notes).

    Parameters
    ----------
    x : ndarray
        The (prewhitened) record.
    length : int
        Taps of the inverse filter.
    iterations : int
        Most fixed-point iterations.
    tol : float
        Stop when the kurtosis changes by less than this fraction.
    """
    x = np.asarray(x, dtype=np.float64)
    L = int(length)
    if not 2 <= L < x.size // 4:
        raise SignalError(f"MED filter length {length!r} must be at least 2 and below a quarter of the record")
    r = _autocorr(x, L - 1) * x.size
    f = np.zeros(L)
    f[L // 2] = 1.0  # start from a delayed spike, so that the filter can lead as well as lag
    kurt: list[float] = []
    for _ in range(int(iterations)):
        y = signal.lfilter(f, [1.0], x)
        y3 = y**3
        # g_k = sum_n y_n^3 x_{n-k}: the cross-correlation of y^3 with x at lags 0..L-1
        g = signal.correlate(y3, x, mode="full", method="fft")[x.size - 1 : x.size - 1 + L]
        f_new = linalg.solve_toeplitz(r, g)
        f_new /= np.sqrt(np.sum(f_new**2))
        f = f_new
        yk = signal.lfilter(f, [1.0], x)
        k = float(np.mean(yk**4) / np.mean(yk**2) ** 2)
        if kurt and abs(k - kurt[-1]) <= tol * abs(kurt[-1]):
            kurt.append(k)
            break
        kurt.append(k)
    return MedResult(f, signal.lfilter(f, [1.0], x), kurt)


def spectral_kurtosis(x: np.ndarray, fs: float, nperseg: int) -> tuple[np.ndarray, np.ndarray]:
    """Spectral kurtosis (Antoni 2006) of ``x`` from an STFT of ``nperseg``
    samples (Hann, 75 % overlap): frequencies and ``SK(f)``."""
    f, _, z = signal.stft(np.asarray(x, dtype=np.float64), fs, nperseg=int(nperseg), noverlap=3 * int(nperseg) // 4)
    p = np.abs(z) ** 2
    m2 = np.mean(p, axis=1)
    m4 = np.mean(p**2, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        sk = np.where(m2 > 0, m4 / m2**2 - 2.0, 0.0)
    return f, sk


def kurtogram_band(
    x: np.ndarray, fs: float, band: tuple[float, float], *, windows: tuple[int, ...] = (32, 64, 128, 256, 512)
) -> tuple[float, float, float]:
    """The band of largest spectral kurtosis inside ``band`` over STFT
    windows ``windows`` (samples): ``(low, high, sk)`` in Hz; the band is one
    bin wide (``fs / window``) at the best window."""
    best = (float(band[0]), float(band[1]), -np.inf)
    for w in windows:
        if w >= x.size // 4:
            continue
        f, sk = spectral_kurtosis(x, fs, w)
        bw = fs / w
        inside = (f - bw / 2 >= band[0]) & (f + bw / 2 <= band[1])
        if not np.any(inside):
            continue
        i = np.flatnonzero(inside)[int(np.argmax(sk[inside]))]
        if sk[i] > best[2]:
            best = (float(f[i] - bw / 2), float(f[i] + bw / 2), float(sk[i]))
    return best
