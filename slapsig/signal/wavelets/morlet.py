"""The analytic Morlet wavelet of seed 004 eq 19 and its constants.

``psi0_hat(u) = pi^(-1/4) H(u) exp(-(u - omega0)^2 / 2)`` in the frequency
domain (Torrence & Compo 1998, TC98, Table 1), its DFT-normalised filters
for the two normalisations of :mod:`slapsig.signal.wavelets`, the frequency labels that
belong to each, and the constants (Fourier factor, reconstruction and
energy constants, decorrelation factors) computed numerically for any
omega0.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.integrate as sint
import scipy.optimize as sopt

from slapsig.errors import SignalError

__all__ = [
    "NORMS",
    "band_weights",
    "MorletConstants",
    "morlet_constants",
    "frequencies",
    "scales_for",
    "frequencies_for",
    "max_decimation",
    "gain",
    "half_width",
    "TOL",
    "resolve_frequencies",
    "check_norm",
    "check_omega0",
]

#: Normalisations and their frequency labels (:mod:`slapsig.signal.wavelets`).
NORMS: tuple[str, ...] = ("torrence-compo", "l1")

#: Relative level below which the wavelet is not computed, per output dtype.
TOL = {np.dtype(np.complex64): 1e-8, np.dtype(np.complex128): 1e-14}
_PI_M14 = math.pi**-0.25


@dataclass(frozen=True)
class MorletConstants:
    """Constants of the Morlet wavelet for one omega0, computed numerically.

    Attributes
    ----------
    omega0 : float
        Non-dimensional frequency (the paper's wavenumber m).
    fourier_factor : float
        Fourier period over scale, ``lambda / s``, where ``s |psi0_hat(s
        omega)|^2`` peaks (TC98 Table 1: ``4 pi / (omega0 + sqrt(2 +
        omega0^2))``, 1.033 at omega0 = 6).
    peak_factor : float
        Period over scale at the peak of ``psi0_hat`` itself, ``2 pi /
        omega0`` (labels of the L1 normalisation).
    coi_factor : float
        e-folding time over scale, ``sqrt(2)`` (TC98 Table 1).
    c_delta : float
        Reconstruction constant of TC98 eq 13 for a delta function,
        ``sqrt(2 pi) / (2 ln 2 psi0(0)) int psi0_hat(u) / u du`` (0.778 at
        omega0 = 6; TC98 give 0.776 from a discrete sum).
    c_energy : float
        The constant that makes the energy sum of TC98 eq 14 (and the band
        power of eq 24) exact: ``(pi / ln 2) int |psi0_hat(u)|^2 / u du``
        (0.766 at omega0 = 6).  TC98 use ``c_delta`` in both places; for the
        Morlet the two differ by 1.6 % at omega0 = 6 and 0.9 % at 8.
    psi0_0 : float
        ``psi0(0) = pi^(-1/4)``.
    gamma : float
        Time decorrelation factor (TC98 eq 23): ``nu -> 2 n_a dt / (gamma
        s)`` for long averages, from the exact autocorrelation of ``|W|^2``
        for white noise (``sqrt(2 pi)`` = 2.51; TC98 fitted 2.32 to
        Monte-Carlo runs).
    dj0 : float
        Scale decorrelation factor (TC98 eq 28): the integral over log2
        scale of the squared correlation between scales (0.60 at omega0 =
        6, as TC98 Table 2).
    """

    omega0: float
    fourier_factor: float
    peak_factor: float
    coi_factor: float
    c_delta: float
    c_energy: float
    psi0_0: float
    gamma: float
    dj0: float


def _psi0_hat(u: np.ndarray | float, omega0: float) -> np.ndarray | float:
    return _PI_M14 * np.exp(-0.5 * (np.asarray(u) - omega0) ** 2) * (np.asarray(u) > 0)


def check_omega0(omega0: float) -> float:
    if not (np.isfinite(omega0) and omega0 >= 5.0):
        raise SignalError(
            f"omega0 = {omega0!r}: the Morlet wavelet (seed 004 eq 19) is admissible only for "
            "omega0 >= 5 (its mean is exp(-omega0^2/2) of its peak); use e.g. 6 or 8"
        )
    return float(omega0)


@functools.lru_cache(maxsize=32)
def morlet_constants(omega0: float = 8.0) -> MorletConstants:
    """Return the :class:`MorletConstants` of the Morlet wavelet with ``omega0``
    (computed by quadrature; cached).

    Raises
    ------
    SignalError
        If ``omega0 < 5`` (not admissible).
    """
    w0 = check_omega0(omega0)
    lo, hi = max(w0 - 12.0, 1e-6 * w0), w0 + 12.0

    def quad(f: Callable[[float], float], a: float = lo, b: float = hi) -> float:
        return float(sint.quad(f, a, b, points=[w0], limit=200, epsabs=0, epsrel=1e-12)[0])

    # Fourier factor: the scale at which s |psi0_hat(s omega)|^2 peaks (omega = 1).
    # d/ds [ln s - (s - omega0)^2] = 0
    s_peak = sopt.brentq(lambda s: 1.0 / s - 2.0 * (s - w0), 0.5 * w0, w0 + 1.0, xtol=1e-15, rtol=1e-15)
    fourier = 2 * math.pi / float(s_peak)
    i1 = quad(lambda u: float(_psi0_hat(u, w0)) / u)
    i2 = quad(lambda u: float(_psi0_hat(u, w0)) ** 2 / u)
    c_delta = math.sqrt(2 * math.pi) * i1 / (2 * math.log(2) * _PI_M14)
    c_energy = math.pi * i2 / math.log(2)
    e2 = quad(lambda u: float(_psi0_hat(u, w0)) ** 2)
    e4 = quad(lambda u: float(_psi0_hat(u, w0)) ** 4)
    gamma = 2 * math.pi * e4 / e2**2

    def rho(dj: float) -> float:
        r = 2.0**dj
        return math.sqrt(r) * quad(lambda u: float(_psi0_hat(u, w0) * _psi0_hat(r * u, w0))) / e2

    dj0 = float(sint.quad(lambda d: rho(d) ** 2, -3, 3, points=[0.0], limit=200, epsrel=1e-10)[0])
    return MorletConstants(w0, fourier, 2 * math.pi / w0, math.sqrt(2.0), c_delta, c_energy, _PI_M14, gamma, dj0)


def check_norm(norm: str) -> str:
    if norm not in NORMS:
        raise SignalError(f"CWT normalisation {norm!r} is unknown; expected one of {', '.join(NORMS)}")
    return norm


def frequencies(
    fmin: float = 450.0, fmax: float = 3500.0, *, n: int | None = None, voices_per_octave: float | None = None
) -> np.ndarray:
    """Log-spaced frequencies from ``fmin`` to ``fmax`` inclusive, in Hz.

    Give either the count ``n`` (default 64) or ``voices_per_octave`` (the
    count is then the smallest that reaches it, so the spacing is at most
    ``1 / voices_per_octave`` octave).
    """
    if not (np.isfinite(fmin) and np.isfinite(fmax) and 0 < fmin <= fmax):
        raise SignalError(f"frequency range {fmin!r}-{fmax!r} Hz: expected 0 < fmin <= fmax")
    if n is not None and voices_per_octave is not None:
        raise SignalError("give either n or voices_per_octave, not both")
    if voices_per_octave is not None:
        if not voices_per_octave > 0:
            raise SignalError(f"voices_per_octave = {voices_per_octave!r} must be positive")
        n = int(math.ceil(math.log2(fmax / fmin) * voices_per_octave - 1e-9)) + 1
    n = 64 if n is None else n
    if int(n) != n or n < 1:
        raise SignalError(f"number of frequencies {n!r} is not a positive integer")
    if n == 1:
        return np.array([float(fmin)])
    return np.geomspace(fmin, fmax, int(n))


def _label_factor(omega0: float, norm: str) -> float:
    c = morlet_constants(omega0)
    return c.fourier_factor if check_norm(norm) == "torrence-compo" else c.peak_factor


def scales_for(freqs: np.ndarray | Sequence[float], omega0: float = 8.0, norm: str = "torrence-compo") -> np.ndarray:
    """Scales in s whose labels (in the convention of ``norm``) are ``freqs``."""
    return 1.0 / (np.asarray(freqs, dtype=np.float64) * _label_factor(omega0, norm))


def frequencies_for(
    scales: np.ndarray | Sequence[float], omega0: float = 8.0, norm: str = "torrence-compo"
) -> np.ndarray:
    """Frequency labels in Hz (in the convention of ``norm``) of ``scales`` in s."""
    return 1.0 / (np.asarray(scales, dtype=np.float64) * _label_factor(omega0, norm))


def half_width(tol: float) -> float:
    """``|s omega - omega0|`` (and ``|t| / s``) beyond which the Morlet is below ``tol``."""
    return math.sqrt(2.0 * math.log(1.0 / tol))


def max_decimation(
    fs: float,
    freqs: np.ndarray | Sequence[float],
    *,
    omega0: float = 8.0,
    norm: str = "torrence-compo",
    dtype: type | np.dtype = np.complex64,
) -> int:
    """Largest decimation whose samples carry the whole transform.

    Every decimation is exact (module notes); up to this one the folded
    spectra do not overlap, so no information is lost: ``fs / D`` is at
    least the widest wavelet's bandwidth (below ``tol``).
    """
    s_min = float(np.min(scales_for(freqs, omega0, norm)))
    width = 2 * half_width(TOL[np.dtype(dtype)]) / (2 * math.pi * s_min)
    return max(1, int(fs // width))


def gain(omega: np.ndarray, s: float, omega0: float, norm: str, dt: float) -> np.ndarray:
    """DFT-normalised wavelet filter ``G_s(omega)`` at angular frequencies
    ``omega`` (rad/s) for scale ``s`` (s) and sample interval ``dt``: the
    transform is ``W_n = sum_k x_hat_k G_s(omega_k) exp(i omega_k n dt)``."""
    g = np.exp(-0.5 * (s * omega - omega0) ** 2) * (omega > 0)
    if norm == "torrence-compo":
        return g * (math.sqrt(2 * math.pi * s / dt) * _PI_M14)  # TC98 eq 6, seed 004 eq 18
    return 2.0 * g  # |W| of A cos = A at the peak


def resolve_frequencies(
    fs: float,
    freqs: np.ndarray | Sequence[float] | None = None,
    fmin: float = 450.0,
    fmax: float = 3500.0,
    n: int | None = None,
    voices_per_octave: float | None = None,
) -> np.ndarray:
    """``freqs`` as an array, or :func:`frequencies` from ``fmin`` to ``fmax``;
    refuses frequencies outside ``(0, fs / 2)`` with a :class:`SignalError`
    naming the rate the band needs."""
    if not (np.isfinite(fs) and fs > 0):
        raise SignalError(f"sample rate {fs!r} Hz is not a positive number")
    if freqs is None:
        f = frequencies(fmin, fmax, n=n, voices_per_octave=voices_per_octave)
    else:
        f = np.atleast_1d(np.asarray(freqs, dtype=np.float64))
        if f.ndim != 1 or f.size == 0:
            raise SignalError(f"freqs must be a non-empty 1-D sequence, got shape {f.shape}")
    ok = np.isfinite(f) & (f > 0) & (f < fs / 2)
    if not np.all(ok):
        raise SignalError(
            f"CWT frequency {f[~ok][0]!r} Hz is outside (0, {fs / 2:g}) Hz (Nyquist at fs = {fs:g} Hz); "
            f"a band up to {np.nanmax(np.abs(f)):g} Hz needs fs > {2 * np.nanmax(np.abs(f)):g} Hz"
        )
    return f


def band_weights(scales: np.ndarray, fs: float, omega0: float) -> np.ndarray:
    """Weights ``c_j`` with band power ``sum_j c_j |W_j|^2`` for
    Torrence-Compo ``W``: ``dj dt / (C s_j)`` (TC98 eq 24) with the energy
    constant ``C`` and ``dj`` the local log2 spacing of the scales."""
    if scales.size == 1:
        dj = np.ones(1)
    else:
        ls = np.log2(scales)
        order = np.argsort(ls)
        dj = np.empty_like(ls)
        dj[order] = np.abs(np.gradient(ls[order]))
    return dj / (fs * morlet_constants(omega0).c_energy * scales)
