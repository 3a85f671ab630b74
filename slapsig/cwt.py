"""Morlet continuous wavelet transform (seed 004 eqs 18-19), band power and
significance, computed by FFT block by block.

Definitions
-----------
The analytic Morlet wavelet is evaluated in closed form in the frequency
domain (Torrence & Compo 1998, TC98, Table 1)::

    psi0_hat(u) = pi^(-1/4) H(u) exp(-(u - omega0)^2 / 2)

and the transform at scale ``s`` and sample ``n`` is the inverse DFT
``W_n(s) = sum_k x_hat_k G_s(omega_k) exp(i omega_k n dt)`` with
``x_hat = fft(x) / N`` (TC98 eq 4).  Two normalisations, each with its own
frequency labels (never mixed):

``"torrence-compo"`` (L2, the form of seed 004 eq 18 with ``sqrt(dt/s)``)
    ``G_s = sqrt(2 pi s / dt) psi0_hat(s omega)`` (TC98 eq 6): white noise of
    variance ``sigma^2`` has ``E|W|^2 = sigma^2`` at every scale.  Labels are
    Fourier frequencies ``f = (omega0 + sqrt(2 + omega0^2)) / (4 pi s)``
    (TC98 Table 1): a tone of frequency ``f`` has its power maximum over
    scales exactly at its label.
``"l1"`` (amplitude-preserving)
    ``G_s = 2 exp(-(s omega - omega0)^2 / 2)``: ``|W|`` of ``A cos(2 pi f t)``
    is ``A`` at the scale labelled ``f``.  Labels are peak frequencies
    ``f = omega0 / (2 pi s)``.

``G_s`` is below ``tol`` of its peak outside ``|s omega - omega0| <
sqrt(2 ln(1/tol))``; those bins are not computed (``tol`` = 1e-8 for
complex64 output, 1e-14 for complex128), and the wavelet's time support is
the same number of ``s`` either side.

Exact decimation
----------------
``W`` sampled every ``D``-th sample is ``W_{Dq} = (1/L) sum_k Y_k
exp(2 pi i k q / (L/D))``: the spectrum ``Y`` folded modulo ``L/D`` and one
inverse FFT of length ``L/D``.  This is exact for every ``D``; when the
support is narrower than ``fs/D`` (``D <=`` :func:`max_decimation`) the
folding moves bins without overlapping, and the samples carry all of ``W``.

Blocks (overlap-save)
---------------------
The record is cut into blocks of ``block`` output samples, each computed
from an FFT over the block plus ``K`` samples of context on both sides
(``K`` = the largest wavelet's time support), zeros beyond the record's ends
(zero padding: nothing wraps around).  Results equal the one-shot transform
to ``tol`` and memory is bounded by the output plus a few block-sized
buffers.

Cone of influence and significance
----------------------------------
The cone of influence is where the distance to either end of the record is
less than the e-folding time ``sqrt(2) s`` (TC98 section 3g).  Significance
is tested against an AR(1) (red-noise) background fitted to the signal
(TC98 section 4): ``|W|^2 / E|W|^2`` is chi-square with 2 degrees of freedom
over 2, where the expected power ``E|W|^2`` is the AR(1) spectrum integrated
against ``|G_s|^2`` (exact for any scale spacing and omega0), and the
scale-averaged band power (TC98 eq 24) is tested with the Satterthwaite
degrees of freedom from the exact correlation between its scales (the
general form of TC98 eqs 25-28).  All constants (:class:`MorletConstants`)
are computed numerically for the omega0 given.
"""

from __future__ import annotations

import functools
import math
import os
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
import scipy.fft as sfft
import scipy.integrate as sint
import scipy.optimize as sopt
import scipy.stats as sstats

from slapsig.errors import SignalError
from slapsig.recording import Channel

__all__ = [
    "NORMS",
    "MorletConstants",
    "morlet_constants",
    "frequencies",
    "scales_for",
    "frequencies_for",
    "max_decimation",
    "CWTResult",
    "Scalogram",
    "cwt",
    "cwt_channel",
    "band_power",
    "band_power_channel",
    "scalogram",
    "Significance",
    "BandSignificance",
    "fit_ar1",
    "significance",
    "band_significance",
]

#: Normalisations and their frequency labels (module notes).
NORMS: tuple[str, ...] = ("torrence-compo", "l1")

_TOL = {np.dtype(np.complex64): 1e-8, np.dtype(np.complex128): 1e-14}
_PI_M14 = math.pi ** -0.25


# ---------------------------------------------------------------- constants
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


def _check_omega0(omega0: float) -> float:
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
    w0 = _check_omega0(omega0)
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


# -------------------------------------------------------------- scale grids
def _check_norm(norm: str) -> str:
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
    return c.fourier_factor if _check_norm(norm) == "torrence-compo" else c.peak_factor


def scales_for(freqs: np.ndarray | Sequence[float], omega0: float = 8.0, norm: str = "torrence-compo") -> np.ndarray:
    """Scales in s whose labels (in the convention of ``norm``) are ``freqs``."""
    return 1.0 / (np.asarray(freqs, dtype=np.float64) * _label_factor(omega0, norm))


def frequencies_for(scales: np.ndarray | Sequence[float], omega0: float = 8.0, norm: str = "torrence-compo") -> np.ndarray:
    """Frequency labels in Hz (in the convention of ``norm``) of ``scales`` in s."""
    return 1.0 / (np.asarray(scales, dtype=np.float64) * _label_factor(omega0, norm))


def _half_width(tol: float) -> float:
    """``|s omega - omega0|`` (and ``|t| / s``) beyond which the Morlet is below ``tol``."""
    return math.sqrt(2.0 * math.log(1.0 / tol))


def max_decimation(
    fs: float, freqs: np.ndarray | Sequence[float], *, omega0: float = 8.0, norm: str = "torrence-compo",
    dtype: type | np.dtype = np.complex64,
) -> int:
    """Largest decimation whose samples carry the whole transform.

    Every decimation is exact (module notes); up to this one the folded
    spectra do not overlap, so no information is lost: ``fs / D`` is at
    least the widest wavelet's bandwidth (below ``tol``).
    """
    s_min = float(np.min(scales_for(freqs, omega0, norm)))
    width = 2 * _half_width(_TOL[np.dtype(dtype)]) / (2 * math.pi * s_min)
    return max(1, int(fs // width))


# ------------------------------------------------------------------ results
@dataclass(frozen=True, eq=False)
class CWTResult:
    """A continuous wavelet transform.

    Attributes
    ----------
    coefs : ndarray or None, shape (n_freqs, n_times)
        Complex coefficients (``None`` when only the power was kept).
    freqs : ndarray
        Frequency labels in Hz, in the convention of ``norm``.
    scales : ndarray
        Scales in s.
    fs : float
        Sample rate of the input in Hz.
    n_samples : int
        Length of the input.
    t0 : float
        Time of the input's first sample in s.
    omega0 : float
        Morlet omega0.
    norm : str
        ``"torrence-compo"`` or ``"l1"``.
    decimate : int
        Output sample ``q`` is input sample ``decimate * q``.
    power_values : ndarray or None
        ``|W|^2`` when computed with ``output="power"``.
    """

    coefs: np.ndarray | None
    freqs: np.ndarray
    scales: np.ndarray
    fs: float
    n_samples: int
    t0: float
    omega0: float
    norm: str
    decimate: int
    power_values: np.ndarray | None = None

    @property
    def power(self) -> np.ndarray:
        """Wavelet power ``|W|^2`` (signal unit squared for both normalisations)."""
        if self.power_values is not None:
            return self.power_values
        assert self.coefs is not None
        return _abs2(self.coefs)

    @property
    def amplitude(self) -> np.ndarray:
        """``|W|`` (for ``"l1"``: the local amplitude of each component)."""
        return np.sqrt(self.power) if self.coefs is None else np.abs(self.coefs)

    @property
    def times(self) -> np.ndarray:
        """Times in s of the output samples."""
        return self.t0 + np.arange(self.power_shape[1]) * (self.decimate / self.fs)

    @property
    def power_shape(self) -> tuple[int, int]:
        a = self.coefs if self.coefs is not None else self.power_values
        assert a is not None
        return a.shape  # type: ignore[return-value]

    @property
    def coi_time(self) -> np.ndarray:
        """e-folding time ``sqrt(2) s`` of each scale in s (TC98 section 3g)."""
        return morlet_constants(self.omega0).coi_factor * self.scales

    @property
    def coi(self) -> np.ndarray:
        """Cone-of-influence mask (n_freqs, n_times): True where edge effects
        matter, i.e. where the distance to either end of the record is less
        than the e-folding time.  Computed on access."""
        return self.coi_time[:, None] > self._edge_distance()[None, :]

    def coi_frequency(self) -> np.ndarray:
        """Per output time, the frequency label below which the point lies in
        the cone of influence (inf at the ends)."""
        d = self._edge_distance()
        with np.errstate(divide="ignore"):
            s = d / morlet_constants(self.omega0).coi_factor
            return np.where(s > 0, frequencies_for(np.maximum(s, 1e-300), self.omega0, self.norm), np.inf)

    def _edge_distance(self) -> np.ndarray:
        n = np.arange(self.power_shape[1]) * self.decimate
        return np.minimum(n, self.n_samples - 1 - n) / self.fs

    def pooled(self, width: int, reduce: str = "max") -> Scalogram:
        """Pool the power to ``width`` time pixels (max or mean) for plotting."""
        sc = _Pooler(self.n_samples, self.decimate, width, reduce, len(self.freqs), self.power.dtype)
        sc.add(0, self.power, 0)
        return sc.result(self)


@dataclass(frozen=True, eq=False)
class Scalogram:
    """Wavelet power pooled to a pixel grid in time, for plotting.

    Attributes
    ----------
    power : ndarray, shape (n_freqs, width)
        Max- or mean-pooled ``|W|^2`` per time pixel.
    freqs, scales : ndarray
        As in :class:`CWTResult`.
    t_edges : ndarray, shape (width + 1,)
        Pixel edges in s.
    reduce : str
        ``"max"`` or ``"mean"``.
    norm : str
        Normalisation of the transform.
    omega0 : float
        Morlet omega0.
    coi_frequency : ndarray, shape (width,)
        Cone-of-influence frequency at the pixel centres.
    """

    power: np.ndarray
    freqs: np.ndarray
    scales: np.ndarray
    t_edges: np.ndarray
    reduce: str
    norm: str
    omega0: float
    coi_frequency: np.ndarray

    @property
    def times(self) -> np.ndarray:
        """Pixel centres in s."""
        return 0.5 * (self.t_edges[1:] + self.t_edges[:-1])


def _abs2(z: np.ndarray) -> np.ndarray:
    return z.real * z.real + z.imag * z.imag


# ------------------------------------------------------------------- engine
@dataclass
class _Plan:
    """FFT geometry and wavelet spectra for one block length."""

    fs: float
    scales: np.ndarray
    omega0: float
    norm: str
    cdtype: np.dtype
    D: int  # decimation of the output
    L: int  # FFT length of a block (multiple of D)
    K: int  # context samples each side (multiple of D)
    H: int  # output samples per block (multiple of D)
    k0: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    gains: list[np.ndarray] = field(default_factory=list)
    pieces: list[list[tuple[int, int, int]]] = field(default_factory=list)

    @property
    def M(self) -> int:
        return self.L // self.D

    @property
    def rdtype(self) -> np.dtype:
        return np.dtype(np.float32) if self.cdtype == np.complex64 else np.dtype(np.float64)


def _gain(omega: np.ndarray, s: float, omega0: float, norm: str, dt: float) -> np.ndarray:
    """DFT-normalised wavelet filter ``G_s(omega)`` (module notes)."""
    g = np.exp(-0.5 * (s * omega - omega0) ** 2) * (omega > 0)
    if norm == "torrence-compo":
        return g * (math.sqrt(2 * math.pi * s / dt) * _PI_M14)  # TC98 eq 6, seed 004 eq 18
    return 2.0 * g


def _context(scales: np.ndarray, fs: float, tol: float) -> int:
    return int(math.ceil(_half_width(tol) * float(np.max(scales)) * fs)) + 2


def _fast_len(m: int) -> int:
    """Smallest 2^a 3^b >= m (pocketfft's fastest lengths)."""
    best = 1 << max(0, (m - 1).bit_length())
    p3 = 1
    while p3 < best:
        p2 = p3 << max(0, (-(-m // p3) - 1).bit_length())
        best = min(best, p2)
        p3 *= 3
    return best


def _make_plan(
    n: int, fs: float, scales: np.ndarray, omega0: float, norm: str, cdtype: np.dtype, D: int,
    block: int | None,
) -> _Plan:
    tol = _TOL[cdtype]
    K = -(-_context(scales, fs, tol) // D) * D
    n_d = -(-n // D) * D
    if block is None:
        # Inverse FFTs of 8-16 k points stay in cache (measured fastest with
        # pocketfft here); the context stays below ~1/8 of a block; blocks
        # split n evenly.
        m_goal = 1 << max(13, (8 * (-(-2 * K // D)) - 1).bit_length())
        H = D * m_goal - 2 * K
        nblocks = -(-n_d // H)
        H = -(-n_d // nblocks)
    else:
        H = int(block)
    H = min(-(-H // D) * D, n_d)
    M = _fast_len(-(-(H + 2 * K) // D))
    L = M * D
    H = (L - 2 * K) // D * D  # use the whole FFT length
    plan = _Plan(fs, scales, omega0, norm, cdtype, D, L, K, H)
    half = _half_width(tol)
    dt = 1.0 / fs
    nyq = L // 2
    k0s = []
    for s in scales:
        # Bins k (frequency k fs / L) with |s omega_k - omega0| < half.
        k_lo = max(1, int(math.floor((omega0 - half) / s * L / (2 * math.pi * fs))))
        k_hi = min(nyq + 1, int(math.ceil((omega0 + half) / s * L / (2 * math.pi * fs))) + 1)
        k_hi = max(k_hi, k_lo)
        omega = 2 * math.pi * fs / L * np.arange(k_lo, k_hi)
        # 1/D turns the length-L/D inverse FFT's 1/(L/D) into 1/L.
        plan.gains.append((_gain(omega, float(s), omega0, norm, dt) / D).astype(plan.rdtype))
        k0s.append(k_lo)
        pieces = []
        k = k_lo
        while k < k_hi:
            d0 = k % M
            k_end = min(k_hi, k + (M - d0))
            pieces.append((k - k_lo, k_end - k_lo, d0))
            k = k_end
        plan.pieces.append(pieces)
    plan.k0 = np.array(k0s, dtype=np.int64)
    return plan


def _workers(workers: int | None) -> int:
    return max(1, os.cpu_count() or 1) if workers is None else int(workers)


Reader = Callable[[int, int], np.ndarray]
Sink = Callable[[int, int, int, np.ndarray], None]


def _run(
    plan: _Plan,
    read: Reader,
    n: int,
    sink: Sink | None,
    workers: int,
    *,
    store: np.ndarray | None = None,
    whole: bool = False,
    flush: Callable[[int], None] | None = None,
    batch: int = 8,
    desc: str = "CWT",
) -> None:
    """Compute the transform block by block.

    A block of ``H`` output samples starting at input sample ``a`` is laid
    out circularly in its FFT buffer: ``x[a - K : a + H + K]`` with sample
    ``a`` at index 0 and the left context at the end, so that its results
    occupy the first ``H / D`` samples of each inverse FFT.

    Each batch of scales goes to ``sink(j0, j1, q0, W)``: ``W`` holds the
    decimated coefficients of scales ``j0:j1`` for output samples ``q0:q0 +
    W.shape[1]`` (a view, valid during the call only), or, with ``whole``,
    the block's entire circular transform with ``q0 = a``.  With ``store``
    (complex, ``(J, >= (blocks - 1) H / D + L / D)``) the inverse FFTs run in
    place in ``store`` instead: each block's garbage tail is overwritten by
    the next block.  ``flush(a)`` runs after each block.  Scale batches are
    shared among ``workers`` threads (numpy and pocketfft release the GIL),
    so sinks must only write rows ``j0:j1`` or lock.
    """
    from slapsig.progress import progress

    D, L, K, H, M = plan.D, plan.L, plan.K, plan.H, plan.M
    J = len(plan.scales)
    batches = [(j0, min(J, j0 + batch)) for j0 in range(0, J, batch)]
    T = max(1, min(workers, len(batches)))
    bufs = [np.zeros((batch, M), dtype=plan.cdtype) for _ in range(T)] if store is None else []
    seg = np.zeros(L, dtype=plan.rdtype)
    starts = range(0, n, H)
    pool = ThreadPoolExecutor(T) if T > 1 else None
    try:
        for a in progress(starts, total=len(starts), desc=desc):
            seg[:] = 0
            hi = min(a + H + K, n)
            seg[: hi - a] = read(a, hi)
            if a > 0:
                lo = max(a - K, 0)
                seg[L - (a - lo) :] = read(lo, a)
            X = sfft.rfft(seg, workers=workers)
            q0 = a // D
            nq = -(-min(H, n - a) // D)

            def work(t: int, X: np.ndarray = X, a: int = a, q0: int = q0, nq: int = nq) -> None:
                for j0, j1 in batches[t::T]:
                    buf = bufs[t][: j1 - j0] if store is None else store[j0:j1, q0 : q0 + M]
                    for r, j in enumerate(range(j0, j1)):
                        _fill(buf[r], X, int(plan.k0[j]), plan.gains[j], plan.pieces[j])
                    w = sfft.ifft(buf, axis=-1, overwrite_x=True, workers=1)
                    if store is not None:
                        if not np.shares_memory(w, store):  # pragma: no cover - scipy always works in place here
                            store[j0:j1, q0 : q0 + M] = w
                    elif whole:
                        sink(j0, j1, a, w)  # type: ignore[misc]
                    else:
                        sink(j0, j1, q0, w[:, :nq])  # type: ignore[misc]

            if pool is None:
                work(0)
            else:
                for fut in [pool.submit(work, t) for t in range(T)]:
                    fut.result()
            if flush is not None:
                flush(a)
    finally:
        if pool is not None:
            pool.shutdown()


def _store_width(plan: _Plan, n: int) -> int:
    """Columns an in-place store needs: the last block's whole buffer."""
    last = (max(n - 1, 0) // plan.H) * plan.H
    return last // plan.D + plan.M


def _fill(row: np.ndarray, X: np.ndarray, k0: int, gain: np.ndarray, pieces: list[tuple[int, int, int]]) -> None:
    """Write the folded product ``X[k] G[k]`` into ``row`` (zeros elsewhere)."""
    if len(pieces) == 1:
        i0, i1, d0 = pieces[0]
        d1 = d0 + (i1 - i0)
        row[:d0] = 0
        np.multiply(X[k0 + i0 : k0 + i1], gain[i0:i1], out=row[d0:d1])
        row[d1:] = 0
        return
    row[:] = 0
    for i0, i1, d0 in pieces:
        row[d0 : d0 + (i1 - i0)] += X[k0 + i0 : k0 + i1] * gain[i0:i1]


# ---------------------------------------------------------------- front end
def _as_signal(x: np.ndarray | Sequence[float], fs: float) -> np.ndarray:
    arr = np.asarray(x)
    if arr.ndim != 1:
        raise SignalError(f"CWT input must be 1-D samples, got shape {arr.shape}")
    if not np.issubdtype(arr.dtype, np.number) or np.iscomplexobj(arr):
        raise SignalError(f"CWT input must be real numbers, got dtype {arr.dtype}")
    if arr.size == 0:
        raise SignalError("CWT input is empty")
    if not (np.isfinite(fs) and fs > 0):
        raise SignalError(f"sample rate {fs!r} Hz is not a positive number")
    if not np.all(np.isfinite(arr)):
        raise SignalError("CWT input holds NaN or infinite samples; interpolate short gaps or crop them out")
    return arr


def _resolve_freqs(
    fs: float, freqs: np.ndarray | Sequence[float] | None, fmin: float, fmax: float, n_freqs: int | None,
    voices_per_octave: float | None,
) -> np.ndarray:
    if freqs is None:
        f = frequencies(fmin, fmax, n=n_freqs, voices_per_octave=voices_per_octave)
    else:
        f = np.atleast_1d(np.asarray(freqs, dtype=np.float64))
        if f.ndim != 1 or f.size == 0:
            raise SignalError(f"freqs must be a non-empty 1-D sequence, got shape {f.shape}")
    if not np.all(np.isfinite(f)) or np.any(f <= 0) or np.any(f >= fs / 2):
        bad = f[~(np.isfinite(f) & (f > 0) & (f < fs / 2))][0]
        raise SignalError(
            f"CWT frequency {bad!r} Hz is outside (0, {fs / 2:g}) Hz (Nyquist at fs = {fs:g} Hz); "
            f"a band up to {np.max(f):g} Hz needs fs > {2 * np.max(f):g} Hz"
        )
    return f


def _check_options(dtype: type | np.dtype, decimate: int, block: int | None) -> np.dtype:
    cd = np.dtype(dtype)
    if cd not in _TOL:
        raise SignalError(f"CWT dtype {cd} is not supported; use numpy.complex64 or numpy.complex128")
    if int(decimate) != decimate or decimate < 1:
        raise SignalError(f"decimate = {decimate!r} is not a positive integer")
    if block is not None and (int(block) != block or block < 1):
        raise SignalError(f"block = {block!r} is not a positive integer")
    return cd


def _array_reader(arr: np.ndarray, rdtype: np.dtype) -> Reader:
    return lambda a, b: arr[a:b].astype(rdtype, copy=False)


def cwt(
    x: np.ndarray | Sequence[float],
    fs: float,
    freqs: np.ndarray | Sequence[float] | None = None,
    *,
    omega0: float = 8.0,
    norm: str = "torrence-compo",
    fmin: float = 450.0,
    fmax: float = 3500.0,
    n_freqs: int | None = None,
    voices_per_octave: float | None = None,
    decimate: int = 1,
    dtype: type | np.dtype = np.complex64,
    output: str = "coefs",
    block: int | None = None,
    workers: int | None = None,
    t0: float = 0.0,
) -> CWTResult:
    """Morlet continuous wavelet transform of ``x`` (module notes).

    Parameters
    ----------
    x : array_like, 1-D
        Real samples.
    fs : float
        Sample rate in Hz.
    freqs : array_like, optional
        Frequency labels in Hz, in the convention of ``norm``.  Default:
        :func:`frequencies` from ``fmin`` to ``fmax`` (``n_freqs`` of them,
        64 by default, or ``voices_per_octave``).
    omega0 : float
        Morlet omega0 (the paper's wavenumber m; 8 as in its AutoSignal runs).
    norm : {"torrence-compo", "l1"}
        Normalisation, which also fixes how ``freqs`` map to scales.
    decimate : int
        Keep every ``decimate``-th sample of the transform (exact).
    dtype : {numpy.complex64, numpy.complex128}
        Working and output precision (float32/float64 power).
    output : {"coefs", "power"}
        Keep the complex coefficients or only ``|W|^2`` (half the memory).
    block : int, optional
        Output samples per block (memory and cache); default chosen for speed.
    workers : int, optional
        Threads for scipy.fft (default: all CPUs).
    t0 : float
        Time of the first sample in s.

    Returns
    -------
    CWTResult

    Raises
    ------
    SignalError
        For non-finite or empty input, frequencies outside ``(0, fs/2)``,
        an unknown normalisation, dtype or output, or omega0 < 5.
    """
    arr = _as_signal(x, fs)
    cd = _check_options(dtype, decimate, block)
    _check_norm(norm)
    if output not in ("coefs", "power"):
        raise SignalError(f"output {output!r} is unknown; expected 'coefs' or 'power'")
    f = _resolve_freqs(fs, freqs, fmin, fmax, n_freqs, voices_per_octave)
    return _cwt_core(_array_reader(arr, np.dtype(np.float32) if cd == np.complex64 else np.dtype(np.float64)),
                     arr.size, fs, f, omega0, norm, int(decimate), cd, output, block, workers, t0)


def _cwt_core(
    read: Reader, n: int, fs: float, f: np.ndarray, omega0: float, norm: str, D: int, cd: np.dtype, output: str,
    block: int | None, workers: int | None, t0: float,
) -> CWTResult:
    _check_omega0(omega0)
    scales = scales_for(f, omega0, norm)
    plan = _make_plan(n, fs, scales, omega0, norm, cd, D, block)
    nq = -(-n // D)
    J = len(scales)
    w_ = _workers(workers)
    if output == "coefs":
        # Inverse FFTs in place in the output (plus one block of slack).
        base = np.empty((J, _store_width(plan, n)), dtype=cd)
        _run(plan, read, n, None, w_, store=base, desc="CWT")
        store = base[:, :nq]
    else:
        store = np.empty((J, nq), dtype=plan.rdtype)

        def sink(j0: int, j1: int, q0: int, w: np.ndarray) -> None:
            dst = store[j0:j1, q0 : q0 + w.shape[1]]
            np.multiply(w.real, w.real, out=dst)
            dst += w.imag * w.imag

        _run(plan, read, n, sink, w_, desc="CWT")
    coefs, pw = (store, None) if output == "coefs" else (None, store)
    return CWTResult(coefs, f, scales, float(fs), n, float(t0), float(omega0), norm, D, pw)


def cwt_channel(channel: Channel, freqs: np.ndarray | Sequence[float] | None = None, **kwargs: object) -> CWTResult:
    """:func:`cwt` of a channel, reading it block by block (``t0`` from the
    channel; keyword arguments as for :func:`cwt`)."""
    cd = _check_options(kwargs.get("dtype", np.complex64), kwargs.get("decimate", 1), kwargs.get("block"))  # type: ignore[arg-type]
    norm = _check_norm(str(kwargs.get("norm", "torrence-compo")))
    output = str(kwargs.get("output", "coefs"))
    if output not in ("coefs", "power"):
        raise SignalError(f"output {output!r} is unknown; expected 'coefs' or 'power'")
    f = _resolve_freqs(channel.fs, freqs, kwargs.get("fmin", 450.0), kwargs.get("fmax", 3500.0),  # type: ignore[arg-type]
                       kwargs.get("n_freqs"), kwargs.get("voices_per_octave"))  # type: ignore[arg-type]
    rd = np.dtype(np.float32) if cd == np.complex64 else np.dtype(np.float64)
    return _cwt_core(_channel_reader(channel, rd), channel.n, channel.fs, f, float(kwargs.get("omega0", 8.0)),  # type: ignore[arg-type]
                     norm, int(kwargs.get("decimate", 1)), cd, output, kwargs.get("block"),  # type: ignore[arg-type]
                     kwargs.get("workers"), channel.t0)  # type: ignore[arg-type]


def _channel_reader(channel: Channel, rdtype: np.dtype) -> Reader:
    def read(a: int, b: int) -> np.ndarray:
        seg = channel.read(a, b)
        if not np.all(np.isfinite(seg)):
            raise SignalError(
                f"channel {channel.name!r}: NaN or infinite samples in [{a}, {b}); "
                "read with nonfinite='interpolate' (short gaps) or crop them out"
            )
        return seg.astype(rdtype, copy=False)

    return read


# --------------------------------------------------------------- band power
def _dj(scales: np.ndarray) -> np.ndarray:
    """Scale spacing in octaves per scale (TC98's delta j), for any grid."""
    if scales.size == 1:
        return np.ones(1)
    ls = np.log2(scales)
    order = np.argsort(ls)
    dj = np.empty_like(ls)
    dj[order] = np.abs(np.gradient(ls[order]))
    return dj


def _band_weights(scales: np.ndarray, fs: float, omega0: float) -> np.ndarray:
    """Weights ``c_j`` with band power ``sum_j c_j |W_j|^2`` for T&C ``W``
    (TC98 eq 24 with the energy constant)."""
    return _dj(scales) / (fs * morlet_constants(omega0).c_energy * scales)


def band_power(
    x: np.ndarray | Sequence[float],
    fs: float,
    fmin: float = 450.0,
    fmax: float = 3500.0,
    *,
    omega0: float = 8.0,
    voices_per_octave: float = 8.0,
    freqs: np.ndarray | Sequence[float] | None = None,
    decimate: int = 1,
    dtype: type | np.dtype = np.float32,
    block: int | None = None,
    workers: int | None = None,
) -> np.ndarray:
    """Scale-averaged wavelet power of the band ``fmin``-``fmax`` (TC98 eq 24).

    ``B_n = (dj dt / C) sum_j |W_n(s_j)|^2 / s_j`` over Torrence-Compo scales
    labelled ``fmin``..``fmax`` (Fourier frequencies), with ``C`` the energy
    constant (:class:`MorletConstants`), so that ``B`` is the local variance
    of the band in signal units squared (a tone ``A cos`` inside the band
    gives ``A^2 / 2``; its time integral is the band's energy).

    The result is at full time resolution (``decimate=1``), or every
    ``decimate``-th sample.  At full resolution it is computed at the coarsest
    rate that carries ``|W|^2`` exactly and interpolated exactly by FFT
    (``|W|^2`` is band-limited to the wavelet bandwidth), which costs a
    fraction of full-resolution inverse FFTs.

    Parameters
    ----------
    voices_per_octave : float
        Scale spacing (8 per octave sums the smooth Morlet integrand to
        ~1e-9); ignored when ``freqs`` gives the labels directly.
    dtype : {numpy.float32, numpy.float64}
        Output precision (complex64 / complex128 transform).

    Returns
    -------
    ndarray, shape (ceil(n / decimate),)
    """
    arr = _as_signal(x, fs)
    rd = np.dtype(dtype)
    if rd not in (np.float32, np.float64):
        raise SignalError(f"band_power dtype {rd} is not supported; use numpy.float32 or numpy.float64")
    cd = _check_options(np.complex64 if rd == np.float32 else np.complex128, decimate, block)
    f = _resolve_freqs(fs, freqs, fmin, fmax, None, None if freqs is not None else voices_per_octave)
    return _band_power_core(_array_reader(arr, rd), arr.size, fs, f, omega0, int(decimate), cd, block, workers)


def _band_power_core(
    read: Reader, n: int, fs: float, f: np.ndarray, omega0: float, D: int, cd: np.dtype, block: int | None,
    workers: int | None,
) -> np.ndarray:
    _check_omega0(omega0)
    scales = scales_for(f, omega0, "torrence-compo")
    weights = _band_weights(scales, fs, omega0)
    out = np.zeros(-(-n // D), dtype=np.float32 if cd == np.complex64 else np.float64)
    w_ = _workers(workers)
    lock = threading.Lock()
    # At full resolution |W|^2 is computed at the coarsest rate fs / Dp that
    # carries it (|W_j|^2 is band-limited to the width of the wavelet's
    # support, so fs / Dp must exceed twice the widest) and each block is
    # interpolated by zero-padding its spectrum: exact, because the block's
    # circular |W|^2 is a trigonometric polynomial of that band.
    Dp = D
    if D == 1:
        width_hz = 2 * _half_width(_TOL[cd]) / (2 * math.pi * float(np.min(scales)))
        Dp = max(1, int(fs // (2 * width_hz * (1 + 1e-9))))
    plan = _make_plan(n, fs, scales, omega0, "torrence-compo", cd, Dp, block)
    wts = weights.astype(plan.rdtype)
    if Dp == D:

        def sink(j0: int, j1: int, q0: int, w: np.ndarray) -> None:
            part = wts[j0:j1] @ _abs2(w)
            with lock:
                out[q0 : q0 + w.shape[1]] += part

        _run(plan, read, n, sink, w_, desc="band power")
        return out

    L, H = plan.L, plan.H
    acc = np.zeros(plan.M, dtype=plan.rdtype)

    def sink_whole(j0: int, j1: int, a: int, w: np.ndarray) -> None:
        part = wts[j0:j1] @ _abs2(w)
        with lock:
            acc[:] += part

    def flush(a: int) -> None:
        full = sfft.irfft(sfft.rfft(acc, workers=w_), n=L, workers=w_)
        m = min(H, n - a)
        np.multiply(full[:m], Dp, out=out[a : a + m])
        acc[:] = 0

    _run(plan, read, n, sink_whole, w_, whole=True, flush=flush, desc="band power")
    return out


def band_power_channel(channel: Channel, fmin: float = 450.0, fmax: float = 3500.0, **kwargs: object) -> Channel:
    """:func:`band_power` of a channel, read block by block, as a new channel
    named ``<name>_band_power`` (role ``other``, unit squared, rate
    ``fs / decimate``)."""
    rd = np.dtype(kwargs.get("dtype", np.float32))  # type: ignore[arg-type]
    if rd not in (np.float32, np.float64):
        raise SignalError(f"band_power dtype {rd} is not supported; use numpy.float32 or numpy.float64")
    D = int(kwargs.get("decimate", 1))  # type: ignore[arg-type]
    cd = _check_options(np.complex64 if rd == np.float32 else np.complex128, D, kwargs.get("block"))  # type: ignore[arg-type]
    freqs = kwargs.get("freqs")
    f = _resolve_freqs(channel.fs, freqs, fmin, fmax, None,  # type: ignore[arg-type]
                       None if freqs is not None else float(kwargs.get("voices_per_octave", 8.0)))  # type: ignore[arg-type]
    bp = _band_power_core(_channel_reader(channel, rd), channel.n, channel.fs, f, float(kwargs.get("omega0", 8.0)),  # type: ignore[arg-type]
                          D, cd, kwargs.get("block"), kwargs.get("workers"))  # type: ignore[arg-type]
    unit = f"({channel.unit})^2" if channel.unit else ""
    return Channel.from_array(bp, channel.fs / D, f"{channel.name}_band_power", role="other", side=channel.side,
                              unit=unit, t0=channel.t0)


# -------------------------------------------------------------- scalograms
class _Pooler:
    """Max/mean pooling of power along time into pixels, block by block."""

    def __init__(self, n: int, D: int, width: int, reduce: str, J: int, dtype: np.dtype) -> None:
        if reduce not in ("max", "mean"):
            raise SignalError(f"pooling {reduce!r} is unknown; expected 'max' or 'mean'")
        if int(width) != width or width < 1:
            raise SignalError(f"scalogram width {width!r} is not a positive integer")
        width = max(1, min(int(width), n // D))
        self.n, self.D, self.reduce, self.width = n, D, reduce, width
        # Pixel p spans input samples [in_edges[p], in_edges[p+1]) whatever
        # the decimation, i.e. output samples [edges[p], edges[p+1]).
        self.in_edges = np.round(np.linspace(0, n, width + 1)).astype(np.int64)
        self.edges = -(-self.in_edges // D)
        self.acc = np.zeros((J, width), dtype=np.float64)
        if reduce == "max":
            self.acc[:] = -np.inf
        self.count = np.diff(self.edges)

    def add(self, j0: int, p: np.ndarray, q0: int) -> None:
        q1 = q0 + p.shape[1]
        p_lo = int(np.searchsorted(self.edges, q0, side="right")) - 1
        p_hi = int(np.searchsorted(self.edges, q1, side="left"))
        cuts = np.clip(self.edges[p_lo : p_hi + 1], q0, q1) - q0
        idx = cuts[:-1]
        keep = np.diff(cuts) > 0
        if not np.any(keep):
            return
        idx_k = idx[keep]
        pix = np.arange(p_lo, p_hi)[keep]
        rows = slice(j0, j0 + p.shape[0])
        if self.reduce == "max":
            red = np.maximum.reduceat(p, idx_k, axis=1)
            self.acc[rows, pix] = np.maximum(self.acc[rows, pix], red)
        else:
            self.acc[rows, pix] += np.add.reduceat(p, idx_k, axis=1, dtype=np.float64)

    def result(self, like: CWTResult | None = None, **meta: object) -> Scalogram:
        if self.reduce == "mean":
            pw = self.acc / self.count[None, :]
        else:
            pw = self.acc
        src = like
        freqs = src.freqs if src is not None else meta["freqs"]
        scales = src.scales if src is not None else meta["scales"]
        fs = src.fs if src is not None else meta["fs"]
        t0 = src.t0 if src is not None else meta["t0"]
        norm = src.norm if src is not None else meta["norm"]
        omega0 = src.omega0 if src is not None else meta["omega0"]
        t_edges = float(t0) + self.in_edges / float(fs)  # type: ignore[arg-type]
        centres = 0.5 * (self.in_edges[1:] + self.in_edges[:-1])
        d = np.minimum(centres, self.n - 1 - centres) / float(fs)  # type: ignore[arg-type]
        s = d / math.sqrt(2.0)
        with np.errstate(divide="ignore"):
            coi_f = np.where(s > 0, frequencies_for(np.maximum(s, 1e-300), float(omega0), str(norm)), np.inf)  # type: ignore[arg-type]
        return Scalogram(pw.astype(np.float32), np.asarray(freqs), np.asarray(scales), t_edges, self.reduce,
                         str(norm), float(omega0), coi_f)  # type: ignore[arg-type]


def scalogram(
    x: np.ndarray | Sequence[float],
    fs: float,
    freqs: np.ndarray | Sequence[float] | None = None,
    *,
    width: int = 2000,
    reduce: str = "max",
    omega0: float = 8.0,
    norm: str = "torrence-compo",
    fmin: float = 450.0,
    fmax: float = 3500.0,
    n_freqs: int | None = None,
    voices_per_octave: float | None = None,
    decimate: int | None = None,
    block: int | None = None,
    workers: int | None = None,
    t0: float = 0.0,
) -> Scalogram:
    """Wavelet power pooled to ``width`` time pixels (max or mean), computed
    block by block so that only the pixels are held (for plotting long
    records).  ``decimate`` defaults to :func:`max_decimation` (samples that
    carry the whole transform); other arguments as for :func:`cwt`.
    """
    arr = _as_signal(x, fs)
    _check_norm(norm)
    f = _resolve_freqs(fs, freqs, fmin, fmax, n_freqs, voices_per_octave)
    D = max_decimation(fs, f, omega0=omega0, norm=norm) if decimate is None else decimate
    cd = _check_options(np.complex64, D, block)
    _check_omega0(omega0)
    scales = scales_for(f, omega0, norm)
    plan = _make_plan(arr.size, fs, scales, omega0, norm, cd, int(D), block)
    pool = _Pooler(arr.size, int(D), width, reduce, len(f), np.dtype(np.float32))

    def sink(j0: int, j1: int, q0: int, w: np.ndarray) -> None:
        pool.add(j0, _abs2(w), q0)

    _run(plan, _array_reader(arr, np.dtype(np.float32)), arr.size, sink, _workers(workers), desc="scalogram")
    return pool.result(None, freqs=f, scales=scales, fs=fs, t0=t0, norm=norm, omega0=omega0)


# ------------------------------------------------------------- significance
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
    half = _half_width(1e-16)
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
    G = np.stack([_gain(om, float(s), omega0, norm, dt) for s in scales])
    # E[W_i W_j*] = sigma^2 (dt / 2 pi) int P G_i G_j d omega (positive frequencies).
    Gw = G * (P * w)[None, :]
    gram = variance * dt / (2 * math.pi) * (Gw @ G.T)
    return np.diag(gram).copy(), gram


def _background(x: np.ndarray | Sequence[float] | None, ar1: float | str | None, variance: float | None) -> tuple[float, float]:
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
    f = _resolve_freqs(fs, freqs, fmin, fmax, None, None if freqs is not None else voices_per_octave)
    _check_omega0(omega0)
    a, v = _background(x, ar1, variance)
    scales = scales_for(f, omega0, "torrence-compo")
    c = _band_weights(scales, fs, omega0)
    expected, gram = _background_gram(scales, fs, omega0, "torrence-compo", a, v)
    mean = float(c @ expected)
    var = float(c @ (gram**2) @ c)  # Cov(|W_i|^2, |W_j|^2) = |E W_i W_j*|^2 (complex Gaussian)
    nu = 2 * mean**2 / var
    level = mean * float(sstats.chi2.ppf(confidence, nu)) / nu
    return BandSignificance(level, mean, nu, float(confidence), a, v)
