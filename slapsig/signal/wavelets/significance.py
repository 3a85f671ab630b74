"""Significance of Morlet wavelet power against an AR(1) background.

Torrence & Compo (1998, TC98) section 4: ``|W|^2 / E|W|^2`` of a Gaussian
background is chi-square with 2 degrees of freedom over 2.  Here the
expected power ``E|W|^2`` is the AR(1) spectrum (TC98 eq 16) integrated
against the squared wavelet filter (exact for any scale spacing, omega0 and
normalisation, where TC98 read the spectrum off at the Fourier frequency),
and the scale-averaged band power (TC98 eq 24) is tested with
Satterthwaite's degrees of freedom computed from the exact covariances
between its scales (the general form of TC98 eqs 25-28).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.stats as sstats

from slapsig.errors import SignalError
from slapsig.signal.wavelets.morlet import (
    band_weights,
    check_omega0,
    gain,
    half_width,
    resolve_frequencies,
    scales_for,
)

if TYPE_CHECKING:
    from slapsig.signal.wavelets.transform import CWTResult

__all__ = ["Significance", "BandSignificance", "fit_ar1", "significance", "band_significance"]


@dataclass(frozen=True)
class Significance:
    """Pointwise significance levels of wavelet power against an AR(1)
    background (TC98 section 4).

    Attributes
    ----------
    level : ndarray, shape (n_freqs,)
        Power ``|W|^2`` exceeded by the background with probability ``1 -
        confidence`` at each scale.
    expected : ndarray, shape (n_freqs,)
        Background power ``E|W|^2`` at each scale.
    confidence : float
        e.g. 0.95.
    ar1 : float
        Lag-1 autocorrelation of the background (0 for white noise).
    variance : float
        Background variance in signal units squared.
    dof : float
        Degrees of freedom of ``|W|^2`` (2: real and imaginary part).
    """

    level: np.ndarray
    expected: np.ndarray
    confidence: float
    ar1: float
    variance: float
    dof: float = 2.0

    def ratio(self, result: CWTResult) -> np.ndarray:
        """``|W|^2 / level``: above 1 is significant."""
        return result.power / self.level[:, None]

    def mask(self, result: CWTResult) -> np.ndarray:
        """True where the power is significant."""
        return result.power > self.level[:, None]


@dataclass(frozen=True)
class BandSignificance:
    """Significance level of the scale-averaged band power (TC98 eqs 24-28).

    Attributes
    ----------
    level : float
        Band power exceeded by the background with probability ``1 - confidence``.
    expected : float
        Background band power.
    dof : float
        Satterthwaite degrees of freedom of the band power.
    confidence, ar1, variance : float
        As in :class:`Significance`.
    """

    level: float
    expected: float
    dof: float
    confidence: float
    ar1: float
    variance: float


def fit_ar1(x: np.ndarray | Sequence[float]) -> tuple[float, float]:
    """Lag-1 autocorrelation and variance of ``x`` (mean removed), the AR(1)
    background of TC98 section 4a."""
    arr = np.asarray(x, dtype=np.float64)
    if arr.size < 3:
        raise SignalError(f"an AR(1) fit needs at least 3 samples, got {arr.size}")
    d = arr - arr.mean()
    var = float(np.dot(d, d) / d.size)
    if var == 0:
        raise SignalError("an AR(1) background cannot be fitted to a constant signal")
    r1 = float(np.dot(d[:-1], d[1:]) / d.size / var)
    return min(max(r1, -0.999), 0.999), var


def _ar1_spectrum(omega: np.ndarray, alpha: float, dt: float) -> np.ndarray:
    # TC98 eq 16 (normalised so that the mean over frequency is 1).
    return (1 - alpha**2) / (1 + alpha**2 - 2 * alpha * np.cos(omega * dt))


def _omega_grid(scales: np.ndarray, omega0: float, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """A log-spaced frequency grid (rad/s) and trapezoid weights covering all
    wavelets' support, fine enough for their Gaussian shapes."""
    half = half_width(1e-16)
    lo = max(omega0 - half, 0.02 * omega0) / float(np.max(scales))
    hi = min((omega0 + half) / float(np.min(scales)), math.pi * fs)
    v = np.linspace(math.log(lo), math.log(hi), int(math.ceil(math.log(hi / lo) * 40 * omega0)) + 2)
    om = np.exp(v)
    w = np.gradient(v) * om
    return om, w


def _background_gram(
    scales: np.ndarray, fs: float, omega0: float, norm: str, alpha: float, variance: float
) -> tuple[np.ndarray, np.ndarray]:
    """Expected power E|W_j|^2 and the cross-covariances E[W_i W_j*] of the
    AR(1) background for the DFT-normalised filters."""
    dt = 1.0 / fs
    om, w = _omega_grid(scales, omega0, fs)
    P = _ar1_spectrum(om, alpha, dt)
    G = np.stack([gain(om, float(s), omega0, norm, dt) for s in scales])
    # E[W_i W_j*] = sigma^2 (dt / 2 pi) int P G_i G_j d omega (positive frequencies).
    Gw = G * (P * w)[None, :]
    gram = variance * dt / (2 * math.pi) * (Gw @ G.T)
    return np.diag(gram).copy(), gram


def _background(
    x: np.ndarray | Sequence[float] | None, ar1: float | str | None, variance: float | None
) -> tuple[float, float]:
    if ar1 is None or ar1 == "fit" or variance is None:
        if x is None:
            raise SignalError("significance needs the signal (to fit its AR(1) background) or ar1 and variance")
        a_fit, v_fit = fit_ar1(x)
    a = a_fit if ar1 is None or ar1 == "fit" else float(ar1)  # type: ignore[arg-type]
    v = v_fit if variance is None else float(variance)
    if not (-1 < a < 1):
        raise SignalError(f"AR(1) coefficient {a!r} must lie in (-1, 1)")
    if not v > 0:
        raise SignalError(f"background variance {v!r} must be positive")
    return a, v


def significance(
    result: CWTResult,
    x: np.ndarray | Sequence[float] | None = None,
    *,
    confidence: float = 0.95,
    ar1: float | str | None = "fit",
    variance: float | None = None,
) -> Significance:
    """Significance levels of ``result``'s power against an AR(1) background.

    Parameters
    ----------
    result : CWTResult
        The transform (any normalisation, decimation or block size).
    x : array_like, optional
        The signal the transform was computed from, to fit the background
        (:func:`fit_ar1`); not needed when ``ar1`` and ``variance`` are given.
    confidence : float
        Confidence level (0.95: 5 % of background points exceed ``level``).
    ar1 : float or "fit"
        Lag-1 autocorrelation of the background (0 for white noise).
    variance : float, optional
        Background variance (default: the signal's).

    Returns
    -------
    Significance
    """
    if not 0 < confidence < 1:
        raise SignalError(f"confidence {confidence!r} must lie in (0, 1)")
    a, v = _background(x, ar1, variance)
    expected, _ = _background_gram(result.scales, result.fs, result.omega0, result.norm, a, v)
    level = expected * sstats.chi2.ppf(confidence, 2) / 2.0
    return Significance(level, expected, float(confidence), a, v, 2.0)


def band_significance(
    fs: float,
    fmin: float = 450.0,
    fmax: float = 3500.0,
    x: np.ndarray | Sequence[float] | None = None,
    *,
    omega0: float = 8.0,
    voices_per_octave: float = 8.0,
    freqs: np.ndarray | Sequence[float] | None = None,
    confidence: float = 0.95,
    ar1: float | str | None = "fit",
    variance: float | None = None,
) -> BandSignificance:
    """Significance level of :func:`band_power` (same scale arguments)
    against an AR(1) background: the band power is a weighted sum of
    correlated ``chi^2_2`` variables, matched to a scaled chi-square with
    Satterthwaite's degrees of freedom ``nu = 2 E[B]^2 / Var[B]`` from the
    exact background covariances (TC98 eqs 25-28 generalised)."""
    if not 0 < confidence < 1:
        raise SignalError(f"confidence {confidence!r} must lie in (0, 1)")
    f = resolve_frequencies(fs, freqs, fmin, fmax, None, None if freqs is not None else voices_per_octave)
    check_omega0(omega0)
    a, v = _background(x, ar1, variance)
    scales = scales_for(f, omega0, "torrence-compo")
    c = band_weights(scales, fs, omega0)
    expected, gram = _background_gram(scales, fs, omega0, "torrence-compo", a, v)
    mean = float(c @ expected)
    var = float(c @ (gram**2) @ c)  # Cov(|W_i|^2, |W_j|^2) = |E W_i W_j*|^2 (complex Gaussian)
    nu = 2 * mean**2 / var
    level = mean * float(sstats.chi2.ppf(confidence, nu)) / nu
    return BandSignificance(level, mean, nu, float(confidence), a, v)
