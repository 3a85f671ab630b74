"""Frequency response functions: the FRF container and the H1, H2, Hv estimators.

An :class:`FRF` holds complex values on a :class:`~slapsig.mobility.frequency.Frequency`
grid with its kind (receptance, mobility, accelerance), the estimator, the
coherence and number of averages (from which the random error follows), the
decay rate of an exponential window (the estimate is the FRF at
s = sigma_w + j omega) and, for hit-averaged estimates, the per-hit spectra
that the bootstrap resamples.

Estimators from the averaged auto and cross spectra (F force, X response,
S_fx = E[conj(F) X]): H1 = S_fx / S_ff (unbiased by response noise),
H2 = S_xx / S_xf (unbiased by force noise), Hv the total-least-squares
estimate between them.  Random errors follow Bendat & Piersol, Random Data
(4th ed., 2010), sec. 9.2-9.3.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from scipy import signal as sps

from slapsig.errors import SignalError
from slapsig.mobility.conversions import KINDS, UNITS, convert
from slapsig.mobility.frequency import Frequency

__all__ = [
    "ESTIMATORS",
    "FRF",
    "AverageSpectra",
    "estimate",
    "coherence_from_spectra",
    "random_error_magnitude",
    "random_error_coherence",
    "welch_frf",
]

ESTIMATORS = ("H1", "H2", "Hv")


def random_error_magnitude(coherence: np.ndarray, n_averages: int) -> np.ndarray:
    """Normalised random error of |H| (also the phase std in rad).

    eps = sqrt(1 - gamma^2) / (|gamma| sqrt(2 n_d))  (Bendat & Piersol 2010, sec. 9.3).
    NaN for fewer than two averages, where the coherence is 1 by construction.
    """
    g2 = np.clip(np.asarray(coherence, dtype=np.float64), 1e-12, 1.0)
    if n_averages < 2:
        return np.full_like(g2, np.nan)
    return np.sqrt(1.0 - g2) / (np.sqrt(g2) * np.sqrt(2.0 * n_averages))


def random_error_coherence(coherence: np.ndarray, n_averages: int) -> np.ndarray:
    """Normalised random error of the coherence estimate.

    eps = sqrt(2) (1 - gamma^2) / (|gamma| sqrt(n_d))  (Bendat & Piersol 2010, sec. 9.3).
    """
    g2 = np.clip(np.asarray(coherence, dtype=np.float64), 1e-12, 1.0)
    if n_averages < 2:
        return np.full_like(g2, np.nan)
    return np.sqrt(2.0) * (1.0 - g2) / (np.sqrt(g2) * np.sqrt(n_averages))


def _from_sums(
    sff: np.ndarray, sxx: np.ndarray, sfx: np.ndarray, estimator: str, noise_ratio: float | np.ndarray | None
) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        if estimator == "H1":
            return sfx / sff
        if estimator == "H2":
            return sxx / np.conj(sfx)
        if estimator == "Hv":
            # Total least squares with response/force noise-variance ratio kappa;
            # kappa -> inf gives H1, kappa -> 0 gives H2.  Default kappa = S_xx/S_ff
            # makes the estimate independent of the units of the two channels.
            kappa = sxx / sff if noise_ratio is None else np.asarray(noise_ratio, dtype=np.float64)
            d = sxx - kappa * sff
            return (d + np.sqrt(d * d + 4.0 * kappa * np.abs(sfx) ** 2)) / (2.0 * np.conj(sfx))
    raise SignalError(f"unknown FRF estimator {estimator!r}; expected one of {', '.join(ESTIMATORS)}")


def coherence_from_spectra(sff: np.ndarray, sxx: np.ndarray, sfx: np.ndarray) -> np.ndarray:
    """Ordinary coherence |S_fx|^2 / (S_ff S_xx), NaN where a spectrum is 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.abs(sfx) ** 2 / (sff * sxx)
    return np.where(np.isfinite(g), np.clip(g, 0.0, 1.0), np.nan)


def estimate(
    F: np.ndarray, X: np.ndarray, *, estimator: str = "H1", noise_ratio: float | np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """FRF and coherence from per-average force and response spectra.

    Parameters
    ----------
    F, X : complex ndarray, shape (n_averages, n_freq)
        Spectra of force and response of each average (hit or segment).
    estimator : {"H1", "H2", "Hv"}
    noise_ratio : float or ndarray, optional
        Response/force noise-variance ratio for Hv (default S_xx / S_ff).

    Returns
    -------
    (H, coherence) : complex ndarray, float ndarray
    """
    F = np.atleast_2d(F)
    X = np.atleast_2d(X)
    if F.shape != X.shape:
        raise SignalError(f"force spectra {F.shape} and response spectra {X.shape} differ in shape")
    sff = np.mean(np.abs(F) ** 2, axis=0)
    sxx = np.mean(np.abs(X) ** 2, axis=0)
    sfx = np.mean(np.conj(F) * X, axis=0)
    return _from_sums(sff, sxx, sfx, estimator, noise_ratio), coherence_from_spectra(sff, sxx, sfx)


@dataclass(frozen=True, eq=False)
class AverageSpectra:
    """Force and response spectra of each average (hit), shape (n, n_freq).

    Kept with hit-averaged FRFs so that a bootstrap over hits can recompute
    the estimate from resampled hits.
    """

    F: np.ndarray
    X: np.ndarray

    @property
    def n(self) -> int:
        return int(self.F.shape[0])

    def estimate(self, estimator: str = "H1", index: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(H, coherence) from all averages or from ``index`` (rows, repeats allowed)."""
        if index is None:
            return estimate(self.F, self.X, estimator=estimator)
        return estimate(self.F[index], self.X[index], estimator=estimator)


@dataclass(frozen=True, eq=False)
class FRF:
    """A frequency response function on a frequency grid.

    Attributes
    ----------
    freq : Frequency
        Frequency of each value.
    values : complex ndarray
        FRF values of ``kind`` in SI units (:data:`~slapsig.mobility.conversions.UNITS`).
    kind : str
        ``"receptance"``, ``"mobility"`` or ``"accelerance"``.
    estimator : str
        ``"H1"``, ``"H2"``, ``"Hv"``, ``"file"``, ``"model"``, ``"synthetic"``, ...
    coherence : ndarray or None
        Ordinary coherence per frequency.
    n_averages : int
        Number of averages (hits or segments) behind the estimate.
    window_decay : float
        Decay rate sigma_w in 1/s of an exponential window applied to force
        and response; the values are the FRF at s = sigma_w + j omega.
    spectra : AverageSpectra or None
        Per-hit spectra for the bootstrap over hits.
    label : str
        What the FRF is (e.g. ``"operational mobility, engine orders only"``).
    """

    freq: Frequency
    values: np.ndarray
    kind: str
    estimator: str = "given"
    coherence: np.ndarray | None = None
    n_averages: int = 1
    window_decay: float = 0.0
    spectra: AverageSpectra | None = field(default=None, repr=False)
    label: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.freq, Frequency):
            raise SignalError("FRF.freq must be a Frequency (Frequency.from_hz(...)), not a bare array")
        if self.kind not in KINDS:
            raise SignalError(f"unknown FRF kind {self.kind!r}; expected one of {', '.join(KINDS)}")
        vals = np.array(self.values, dtype=np.complex128, ndmin=1)
        if vals.shape != (len(self.freq),):
            raise SignalError(f"FRF has {vals.shape} values for {len(self.freq)} frequencies")
        vals.setflags(write=False)
        object.__setattr__(self, "values", vals)
        if self.coherence is not None:
            coh = np.array(self.coherence, dtype=np.float64)
            if coh.shape != vals.shape:
                raise SignalError(f"coherence has shape {coh.shape}, FRF values {vals.shape}")
            coh.setflags(write=False)
            object.__setattr__(self, "coherence", coh)
        if not (np.isfinite(self.window_decay) and self.window_decay >= 0):
            raise SignalError(f"window decay {self.window_decay!r} 1/s must be >= 0")

    # -- derived quantities ---------------------------------------------
    @property
    def unit(self) -> str:
        return UNITS[self.kind]

    @property
    def s(self) -> np.ndarray:
        """Laplace variable of each value, sigma_w + j omega (rad/s)."""
        return self.window_decay + 1j * self.freq.rad_s

    @property
    def random_error(self) -> np.ndarray | None:
        """Normalised random error of |H| per frequency (Bendat & Piersol), or None."""
        if self.coherence is None or self.n_averages < 2:
            return None
        return random_error_magnitude(self.coherence, self.n_averages)

    def to(self, kind: str) -> FRF:
        """The same FRF as another kind (multiplying/dividing by s, see conversions)."""
        vals = convert(self.values, s=self.s, from_kind=self.kind, to_kind=kind)
        return dataclasses.replace(self, values=vals, kind=kind)

    def band(self, lo_hz: float | None = None, hi_hz: float | None = None) -> FRF:
        """The part with lo_hz <= f <= hi_hz (the per-hit spectra follow)."""
        f = self.freq.hz
        keep = np.ones(f.shape, dtype=bool)
        if lo_hz is not None:
            keep &= f >= lo_hz
        if hi_hz is not None:
            keep &= f <= hi_hz
        spectra = None if self.spectra is None else AverageSpectra(self.spectra.F[:, keep], self.spectra.X[:, keep])
        coh = None if self.coherence is None else self.coherence[keep]
        return dataclasses.replace(self, freq=self.freq[keep], values=self.values[keep], coherence=coh, spectra=spectra)

    def __repr__(self) -> str:
        return (
            f"<FRF {self.kind} ({self.estimator}, {self.n_averages} averages) "
            f"{len(self.freq)} points {self.freq.hz[0]:g}..{self.freq.hz[-1]:g} Hz>"
        )


def _as_records(x, name: str) -> list[np.ndarray]:
    if isinstance(x, np.ndarray) and x.ndim == 1:
        return [np.asarray(x, dtype=np.float64)]
    if isinstance(x, np.ndarray):
        raise SignalError(f"{name}: expected a 1-D array or a list of 1-D arrays (records), got shape {x.shape}")
    recs = [np.asarray(r, dtype=np.float64) for r in x]
    if not recs or any(r.ndim != 1 for r in recs):
        raise SignalError(f"{name}: expected a 1-D array or a non-empty list of 1-D arrays (records)")
    return recs


def welch_frf(
    force,
    response,
    fs: float,
    *,
    kind: str,
    nperseg: int = 4096,
    noverlap: int | None = None,
    window: str = "hann",
    estimator: str = "H1",
    block_segments: int = 256,
) -> FRF:
    """FRF by Welch averaging over overlapping segments (shaker, random or
    operational excitation).

    Segments are transformed in blocks of ``block_segments`` so that memory
    stays bounded for long recordings.  The number of averages used for the
    random error is the number of segments (optimistic by about 10 % for
    50 % overlapped Hann segments, which are not independent).

    Parameters
    ----------
    force, response : ndarray or list of ndarray
        Samples in SI units, same length (or records of equal pairs; segments
        never cross from one record to the next).
    fs : float
        Sample rate in Hz.
    kind : str
        FRF kind of ``response / force`` (from the response's role).
    """
    frecs = _as_records(force, "force")
    xrecs = _as_records(response, "response")
    if len(frecs) != len(xrecs) or any(a.shape != b.shape for a, b in zip(frecs, xrecs, strict=True)):
        raise SignalError("force and response records must pair up with equal lengths")
    if estimator not in ESTIMATORS:
        raise SignalError(f"unknown FRF estimator {estimator!r}; expected one of {', '.join(ESTIMATORS)}")
    shortest = min(r.size for r in frecs)
    if nperseg < 16 or nperseg > shortest:
        raise SignalError(f"segment length {nperseg} must be between 16 and the record length {shortest}")
    noverlap = nperseg // 2 if noverlap is None else int(noverlap)
    step = nperseg - noverlap
    if step <= 0:
        raise SignalError(f"overlap {noverlap} must be shorter than the segment length {nperseg}")
    win = sps.get_window(window, nperseg)
    nf = nperseg // 2 + 1
    sff = np.zeros(nf)
    sxx = np.zeros(nf)
    sfx = np.zeros(nf, dtype=np.complex128)
    idx = np.arange(nperseg)
    n_seg = 0
    for frc, rsp in zip(frecs, xrecs, strict=True):
        starts = np.arange(0, frc.size - nperseg + 1, step)
        n_seg += starts.size
        for b in range(0, starts.size, block_segments):
            rows = starts[b : b + block_segments, None] + idx
            fseg = frc[rows]
            xseg = rsp[rows]
            fseg = (fseg - fseg.mean(axis=1, keepdims=True)) * win
            xseg = (xseg - xseg.mean(axis=1, keepdims=True)) * win
            F = np.fft.rfft(fseg, axis=1)
            X = np.fft.rfft(xseg, axis=1)
            sff += np.sum(np.abs(F) ** 2, axis=0)
            sxx += np.sum(np.abs(X) ** 2, axis=0)
            sfx += np.sum(np.conj(F) * X, axis=0)
    h = _from_sums(sff, sxx, sfx, estimator, None)
    coh = coherence_from_spectra(sff, sxx, sfx)
    freq = Frequency.from_hz(np.fft.rfftfreq(nperseg, 1.0 / fs))
    return FRF(freq, h, kind, estimator=estimator, coherence=coh, n_averages=int(n_seg))
