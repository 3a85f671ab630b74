"""Morlet continuous wavelet transform (seed 004 eqs 18-19), band power,
scalograms and significance, computed by FFT block by block.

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
    ``f = omega0 / (2 pi s)`` (0.78 % below the Fourier frequencies at omega0
    = 8).

``G_s`` is below ``tol`` of its peak outside ``|s omega - omega0| <
sqrt(2 ln(1/tol))``; those bins are not computed (``tol`` = 1e-8 for
complex64 output, 1e-14 for complex128), and the wavelet's time support is
the same number of ``s`` either side.  Frequencies must lie below Nyquist;
a wavelet whose support reaches Nyquist is cut there.  The analytic
wavelet's own step at zero frequency, ``exp(-omega0^2 / 2)`` of its peak
(1.5e-8 at omega0 = 6, 1.3e-14 at 8), has a slowly decaying time tail: for
omega0 < 8 results agree with an infinitely padded transform to about that
level (3e-9 of the largest coefficient at omega0 = 6), not to 1e-14.

Speed and memory
----------------
The record is transformed in blocks (overlap-save with zero padding at the
record's ends, :mod:`slapsig.signal.wavelets.engine`): memory is the output plus a
few block-sized buffers, and block-wise results equal the one-shot
transform to ``tol``.  ``decimate=D`` returns every ``D``-th sample exactly,
at ``1/D`` of the cost (the spectrum is folded modulo ``L/D`` before a
short inverse FFT); up to :func:`max_decimation` (9 for 450-3500 Hz at
51.2 kHz) those samples carry all of the transform.  :func:`band_power` gives
the scale-averaged power (TC98 eq 24) at full time resolution for detection,
:func:`scalogram` power pooled to a pixel grid for plots; both hold only
their output.

Cone of influence and significance
----------------------------------
The cone of influence is where the distance to either end of the record is
less than the e-folding time ``sqrt(2) s`` (TC98 section 3g).
:func:`significance` and :func:`band_significance` test power against an
AR(1) background (:mod:`slapsig.signal.wavelets.significance`).  All constants
(:class:`MorletConstants`) are computed numerically for the omega0 given.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.fft as sfft

from slapsig.errors import SignalError
from slapsig.io.recording import Channel
from slapsig.signal.filters import checked_reader
from slapsig.signal.wavelets.engine import Reader, make_plan, run, store_width, workers_or_default
from slapsig.signal.wavelets.morlet import (
    TOL,
    band_weights,
    check_norm,
    check_omega0,
    frequencies_for,
    half_width,
    max_decimation,
    morlet_constants,
    resolve_frequencies,
    scales_for,
)

__all__ = [
    "CWTResult",
    "Scalogram",
    "cwt",
    "cwt_channel",
    "band_power",
    "band_power_channel",
    "scalogram",
    "scalogram_channel",
]


# ------------------------------------------------------------------ results
def _coi_frequency(distance: np.ndarray, omega0: float, norm: str) -> np.ndarray:
    """Label of the scale whose e-folding time equals ``distance`` (s) to the
    nearest end; inf at the ends."""
    s = distance / morlet_constants(omega0).coi_factor
    out = np.full(s.shape, np.inf)
    pos = s > 0
    out[pos] = frequencies_for(s[pos], omega0, norm)
    return out


@dataclass(frozen=True, eq=False)
class CWTResult:
    """A continuous wavelet transform.

    Attributes
    ----------
    coefs : ndarray or None, shape (n_freqs, n_times)
        Complex coefficients (``None`` when only the power was kept).  A
        view into a buffer up to one FFT block longer (the inverse FFTs ran
        in place there; 5112 samples for 2^16 samples, 450-3500 Hz at 51.2
        kHz).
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
    def n_times(self) -> int:
        return -(-self.n_samples // self.decimate)

    @property
    def times(self) -> np.ndarray:
        """Times in s of the output samples."""
        return self.t0 + np.arange(self.n_times) * (self.decimate / self.fs)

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
        return _coi_frequency(self._edge_distance(), self.omega0, self.norm)

    def _edge_distance(self) -> np.ndarray:
        n = np.arange(self.n_times) * self.decimate
        return np.minimum(n, self.n_samples - 1 - n) / self.fs

    def pooled(self, width: int, reduce: str = "max") -> Scalogram:
        """Pool the power to ``width`` time pixels (max or mean) for plotting."""
        pool = _Pooler(
            self.n_samples,
            self.decimate,
            width,
            reduce,
            self.freqs,
            self.scales,
            self.fs,
            self.t0,
            self.norm,
            self.omega0,
        )
        pool.add(0, self.power, 0)
        return pool.result()


@dataclass(frozen=True, eq=False)
class Scalogram:
    """Wavelet power pooled to a pixel grid in time, for plotting.

    Attributes
    ----------
    power : ndarray, shape (n_freqs, width)
        Max- or mean-pooled ``|W|^2`` per time pixel (float32).
    freqs, scales : ndarray
        As in :class:`CWTResult`.
    t_edges : ndarray, shape (width + 1,)
        Pixel edges in s (the same whatever the decimation).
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


class _Pooler:
    """Max/mean pooling of power along time into pixels, block by block."""

    def __init__(
        self,
        n: int,
        D: int,
        width: int,
        reduce: str,
        freqs: np.ndarray,
        scales: np.ndarray,
        fs: float,
        t0: float,
        norm: str,
        omega0: float,
    ) -> None:
        if reduce not in ("max", "mean"):
            raise SignalError(f"pooling {reduce!r} is unknown; expected 'max' or 'mean'")
        if int(width) != width or width < 1:
            raise SignalError(f"scalogram width {width!r} is not a positive integer")
        width = max(1, min(int(width), n // D))
        self.n, self.D, self.reduce = n, D, reduce
        self.meta = (np.asarray(freqs), np.asarray(scales), float(fs), float(t0), norm, float(omega0))
        # Pixel p spans input samples [in_edges[p], in_edges[p+1]) whatever
        # the decimation, i.e. output samples [edges[p], edges[p+1]).
        self.in_edges = np.round(np.linspace(0, n, width + 1)).astype(np.int64)
        self.edges = -(-self.in_edges // D)
        self.acc = np.full((len(freqs), width), -np.inf if reduce == "max" else 0.0)

    def add(self, j0: int, p: np.ndarray, q0: int) -> None:
        """Pool power ``p`` of scales ``j0:`` at output samples ``q0:``."""
        q1 = q0 + p.shape[1]
        p_lo = int(np.searchsorted(self.edges, q0, side="right")) - 1
        p_hi = int(np.searchsorted(self.edges, q1, side="left"))
        cuts = np.clip(self.edges[p_lo : p_hi + 1], q0, q1) - q0
        keep = np.diff(cuts) > 0
        if not np.any(keep):
            return
        starts = cuts[:-1][keep]
        pix = np.arange(p_lo, p_hi)[keep]
        rows = slice(j0, j0 + p.shape[0])
        if self.reduce == "max":
            self.acc[rows, pix] = np.maximum(self.acc[rows, pix], np.maximum.reduceat(p, starts, axis=1))
        else:
            self.acc[rows, pix] += np.add.reduceat(p, starts, axis=1, dtype=np.float64)

    def result(self) -> Scalogram:
        freqs, scales, fs, t0, norm, omega0 = self.meta
        pw = self.acc / np.diff(self.edges)[None, :] if self.reduce == "mean" else self.acc
        centres = 0.5 * (self.in_edges[1:] + self.in_edges[:-1])
        coi_f = _coi_frequency(np.minimum(centres, self.n - 1 - centres) / fs, omega0, norm)
        return Scalogram(
            pw.astype(np.float32), freqs, scales, t0 + self.in_edges / fs, self.reduce, norm, omega0, coi_f
        )


# ------------------------------------------------------------------ sources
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


def _channel_reader(channel: Channel) -> Reader:
    """Blocks of calibrated samples, each checked for NaN/inf as it is read."""
    if channel.n == 0:
        raise SignalError(f"channel {channel.name!r} has no samples")
    return checked_reader(channel)


def _check_options(dtype: Any, decimate: int, block: int | None) -> np.dtype:
    cd = np.dtype(dtype)
    if cd not in TOL:
        raise SignalError(f"CWT dtype {cd} is not supported; use numpy.complex64 or numpy.complex128")
    if int(decimate) != decimate or decimate < 1:
        raise SignalError(f"decimate = {decimate!r} is not a positive integer")
    if block is not None and (int(block) != block or block < 1):
        raise SignalError(f"block = {block!r} is not a positive integer")
    return cd


# ---------------------------------------------------------------------- CWT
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
    dtype: Any = np.complex64,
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
        Threads (default: all CPUs).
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
    return _cwt(
        lambda a, b: arr[a:b],
        arr.size,
        fs,
        t0,
        freqs,
        omega0=omega0,
        norm=norm,
        fmin=fmin,
        fmax=fmax,
        n_freqs=n_freqs,
        voices_per_octave=voices_per_octave,
        decimate=decimate,
        dtype=dtype,
        output=output,
        block=block,
        workers=workers,
    )


def cwt_channel(channel: Channel, freqs: np.ndarray | Sequence[float] | None = None, **kwargs: Any) -> CWTResult:
    """:func:`cwt` of a channel, read block by block (times from the
    channel's start; other keyword arguments as for :func:`cwt`)."""
    return _cwt(_channel_reader(channel), channel.n, channel.fs, channel.t0, freqs, **kwargs)


def _cwt(
    read: Reader,
    n: int,
    fs: float,
    t0: float,
    freqs: np.ndarray | Sequence[float] | None,
    *,
    omega0: float = 8.0,
    norm: str = "torrence-compo",
    fmin: float = 450.0,
    fmax: float = 3500.0,
    n_freqs: int | None = None,
    voices_per_octave: float | None = None,
    decimate: int = 1,
    dtype: Any = np.complex64,
    output: str = "coefs",
    block: int | None = None,
    workers: int | None = None,
) -> CWTResult:
    cd = _check_options(dtype, decimate, block)
    check_norm(norm)
    check_omega0(omega0)
    if output not in ("coefs", "power"):
        raise SignalError(f"output {output!r} is unknown; expected 'coefs' or 'power'")
    f = resolve_frequencies(fs, freqs, fmin, fmax, n_freqs, voices_per_octave)
    D = int(decimate)
    scales = scales_for(f, omega0, norm)
    plan = make_plan(n, fs, scales, omega0, norm, cd, D, block)
    nq = -(-n // D)
    w_ = workers_or_default(workers)
    coefs = pw = None
    if output == "coefs":
        # The inverse FFTs run in place in the output (plus one block of slack).
        base = np.zeros((len(scales), store_width(plan, n)), dtype=cd)  # pages stay unmapped until used
        run(plan, read, n, None, w_, store=base, desc="CWT")
        coefs = base[:, :nq]
    else:
        pw = np.empty((len(scales), nq), dtype=plan.rdtype)

        def sink(j0: int, j1: int, q0: int, w: np.ndarray) -> None:
            dst = pw[j0:j1, q0 : q0 + w.shape[1]]
            np.multiply(w.real, w.real, out=dst)
            dst += w.imag * w.imag

        run(plan, read, n, sink, w_, desc="CWT")
    return CWTResult(coefs, f, scales, float(fs), n, float(t0), float(omega0), norm, D, pw)


# --------------------------------------------------------------- band power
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
    dtype: Any = np.float32,
    block: int | None = None,
    workers: int | None = None,
) -> np.ndarray:
    """Scale-averaged wavelet power of the band ``fmin``-``fmax`` (TC98 eq 24).

    ``B_n = (dj dt / C) sum_j |W_n(s_j)|^2 / s_j`` over Torrence-Compo scales
    labelled ``fmin``..``fmax`` (Fourier frequencies), with ``C`` the energy
    constant (:class:`MorletConstants`), so that ``B`` is the local variance
    of the band in signal units squared: a tone ``A cos`` well inside the
    band gives ``A^2 / 2`` and the time integral of ``B`` is the band's
    energy (tones near an edge count in part).

    The result is at full time resolution (``decimate=1``) or every
    ``decimate``-th sample, computed block by block.  At full resolution
    ``|W|^2`` is computed at the coarsest rate that carries it exactly
    (``|W_j|^2`` is band-limited to the width of the wavelet's support) and
    each block is interpolated by zero-padding its spectrum, which is exact
    because the block's circular ``|W|^2`` is a trigonometric polynomial of
    that band; this costs a fraction of full-resolution inverse FFTs.

    Parameters
    ----------
    voices_per_octave : float
        Scale spacing (8 per octave sums the smooth Morlet integrand to
        ~1e-9); ignored when ``freqs`` gives the labels directly.
    freqs : array_like, optional
        The scales' labels in Hz, always Fourier frequencies (the
        Torrence-Compo convention; ``fmin``/``fmax`` are then ignored).
    dtype : {numpy.float32, numpy.float64}
        Output precision (complex64 / complex128 transform).
    block, workers
        As for :func:`cwt`.

    Returns
    -------
    ndarray, shape (ceil(n / decimate),)
    """
    arr = _as_signal(x, fs)
    return _band_power(
        lambda a, b: arr[a:b],
        arr.size,
        fs,
        fmin,
        fmax,
        omega0=omega0,
        voices_per_octave=voices_per_octave,
        freqs=freqs,
        decimate=decimate,
        dtype=dtype,
        block=block,
        workers=workers,
    )


def band_power_channel(channel: Channel, fmin: float = 450.0, fmax: float = 3500.0, **kwargs: Any) -> Channel:
    """:func:`band_power` of a channel, read block by block, as a new channel
    named ``<name>_band_power`` (role ``other``, unit squared, rate
    ``fs / decimate``); keyword arguments as for :func:`band_power`."""
    bp = _band_power(_channel_reader(channel), channel.n, channel.fs, fmin, fmax, **kwargs)
    unit = f"({channel.unit})^2" if channel.unit else ""
    return Channel.from_array(
        bp,
        channel.fs / int(kwargs.get("decimate", 1)),
        f"{channel.name}_band_power",
        role="other",
        side=channel.side,
        unit=unit,
        t0=channel.t0,
    )


def _band_power(
    read: Reader,
    n: int,
    fs: float,
    fmin: float,
    fmax: float,
    *,
    omega0: float = 8.0,
    voices_per_octave: float = 8.0,
    freqs: np.ndarray | Sequence[float] | None = None,
    decimate: int = 1,
    dtype: Any = np.float32,
    block: int | None = None,
    workers: int | None = None,
) -> np.ndarray:
    rd = np.dtype(dtype)
    if rd not in (np.float32, np.float64):
        raise SignalError(f"band_power dtype {rd} is not supported; use numpy.float32 or numpy.float64")
    cd = _check_options(np.complex64 if rd == np.float32 else np.complex128, decimate, block)
    check_omega0(omega0)
    f = resolve_frequencies(fs, freqs, fmin, fmax, None, None if freqs is not None else voices_per_octave)
    D = int(decimate)
    scales = scales_for(f, omega0, "torrence-compo")
    out = np.zeros(-(-n // D), dtype=rd)
    w_ = workers_or_default(workers)
    lock = threading.Lock()
    Dp = D
    if D == 1:
        # Coarsest rate that carries |W|^2: above twice the widest support.
        width_hz = 2 * half_width(TOL[cd]) / (2 * math.pi * float(np.min(scales)))
        Dp = max(1, int(fs // (2 * width_hz * (1 + 1e-9))))
    plan = make_plan(n, fs, scales, omega0, "torrence-compo", cd, Dp, block)
    wts = band_weights(scales, fs, omega0).astype(plan.rdtype)
    if Dp == D:

        def sink(j0: int, j1: int, q0: int, w: np.ndarray) -> None:
            part = wts[j0:j1] @ _abs2(w)
            with lock:
                out[q0 : q0 + w.shape[1]] += part

        run(plan, read, n, sink, w_, desc="band power")
        return out

    acc = np.zeros(plan.M, dtype=plan.rdtype)

    def sink_whole(j0: int, j1: int, a: int, w: np.ndarray) -> None:
        part = wts[j0:j1] @ _abs2(w)
        with lock:
            acc[:] += part

    def flush(a: int) -> None:
        full = sfft.irfft(sfft.rfft(acc, workers=w_), n=plan.L, workers=w_)
        m = min(plan.H, n - a)
        np.multiply(full[:m], Dp, out=out[a : a + m])
        acc[:] = 0

    run(plan, read, n, sink_whole, w_, whole=True, flush=flush, desc="band power")
    return out


# -------------------------------------------------------------- scalograms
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
    return _scalogram(
        lambda a, b: arr[a:b],
        arr.size,
        fs,
        t0,
        freqs,
        width=width,
        reduce=reduce,
        omega0=omega0,
        norm=norm,
        fmin=fmin,
        fmax=fmax,
        n_freqs=n_freqs,
        voices_per_octave=voices_per_octave,
        decimate=decimate,
        block=block,
        workers=workers,
    )


def scalogram_channel(channel: Channel, freqs: np.ndarray | Sequence[float] | None = None, **kwargs: Any) -> Scalogram:
    """:func:`scalogram` of a channel, read block by block (keyword arguments
    as for :func:`scalogram`)."""
    return _scalogram(_channel_reader(channel), channel.n, channel.fs, channel.t0, freqs, **kwargs)


def _scalogram(
    read: Reader,
    n: int,
    fs: float,
    t0: float,
    freqs: np.ndarray | Sequence[float] | None,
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
) -> Scalogram:
    check_norm(norm)
    check_omega0(omega0)
    f = resolve_frequencies(fs, freqs, fmin, fmax, n_freqs, voices_per_octave)
    D = max_decimation(fs, f, omega0=omega0, norm=norm) if decimate is None else decimate
    cd = _check_options(np.complex64, D, block)
    scales = scales_for(f, omega0, norm)
    plan = make_plan(n, fs, scales, omega0, norm, cd, int(D), block)
    pool = _Pooler(n, int(D), width, reduce, f, scales, fs, t0, norm, omega0)

    def sink(j0: int, j1: int, q0: int, w: np.ndarray) -> None:
        pool.add(j0, _abs2(w), q0)

    run(plan, read, n, sink, workers_or_default(workers), desc="scalogram")
    return pool.result()
