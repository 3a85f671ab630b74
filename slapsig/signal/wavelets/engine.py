"""Block-wise (overlap-save) FFT engine of the Morlet transform.

A record is cut into blocks of ``H`` output samples.  Each block is
transformed from an FFT of length ``L`` over the block plus ``K`` samples of
context on both sides (``K`` = the largest wavelet's time support; zeros
beyond the record's ends, so nothing wraps around), laid out circularly with
the block's first sample at index 0 and the left context at the end: its
results are then the first ``H / D`` samples of each inverse FFT.

Exact decimation: ``W`` at every ``D``-th sample is ``W_{Dq} = (1/L) sum_k
Y_k exp(2 pi i k q / (L/D))``, i.e. the spectrum ``Y = X G`` folded modulo
``M = L/D`` and one inverse FFT of length ``M`` (any ``D``).  Only the bins
where the wavelet exceeds :data:`~slapsig.signal.wavelets.morlet.TOL` are computed.
Batches of scales go through one ``scipy.fft.ifft`` call (pocketfft
vectorises across lines) and are shared among threads.
"""

from __future__ import annotations

import functools
import math
import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
import scipy.fft as sfft

from slapsig.progress import progress
from slapsig.signal.wavelets.morlet import TOL, gain, half_width

__all__ = ["Plan", "make_plan", "run", "store_width", "workers_or_default", "Reader", "Sink"]

# Block geometry: inverse FFTs of at least 2^_M_MIN_LOG2 points, and at least
# _CTX_FACTOR times the context (rounded up to a power of two).
_M_MIN_LOG2 = 13
_CTX_FACTOR = 8
# Output values (scales x block samples x blocks) from which threads are used.
_THREADED_MIN = 1 << 18


@dataclass
class Plan:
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


def _context(scales: np.ndarray, fs: float, tol: float) -> int:
    return int(math.ceil(half_width(tol) * float(np.max(scales)) * fs)) + 2


def _fast_len(m: int) -> int:
    """Smallest 2^a 3^b >= m (pocketfft's fastest lengths)."""
    best = 1 << max(0, (m - 1).bit_length())
    p3 = 1
    while p3 < best:
        p2 = p3 << max(0, (-(-m // p3) - 1).bit_length())
        best = min(best, p2)
        p3 *= 3
    return best


def make_plan(
    n: int,
    fs: float,
    scales: np.ndarray,
    omega0: float,
    norm: str,
    cdtype: np.dtype,
    D: int,
    block: int | None,
) -> Plan:
    """The block geometry and wavelet spectra for a record of ``n`` samples
    (cached: repeated transforms of equal-length segments reuse it)."""
    return _make_plan(
        int(n),
        float(fs),
        tuple(float(s) for s in scales),
        float(omega0),
        norm,
        np.dtype(cdtype),
        int(D),
        None if block is None else int(block),
    )


@functools.lru_cache(maxsize=16)
def _make_plan(
    n: int,
    fs: float,
    scales_t: tuple[float, ...],
    omega0: float,
    norm: str,
    cdtype: np.dtype,
    D: int,
    block: int | None,
) -> Plan:
    scales = np.array(scales_t)
    tol = TOL[cdtype]
    K = -(-_context(scales, fs, tol) // D) * D
    n_d = -(-n // D) * D
    if block is None:
        # Inverse FFTs of 8-16 k points stay in cache (measured fastest with
        # pocketfft here); the context stays below ~1/8 of a block; blocks
        # split n evenly.
        m_goal = 1 << max(_M_MIN_LOG2, (_CTX_FACTOR * (-(-2 * K // D)) - 1).bit_length())
        H = D * m_goal - 2 * K
        nblocks = -(-n_d // H)
        H = -(-n_d // nblocks)
    else:
        H = int(block)
    H = min(-(-H // D) * D, n_d)
    M = _fast_len(-(-(H + 2 * K) // D))
    L = M * D
    H = (L - 2 * K) // D * D  # use the whole FFT length
    plan = Plan(fs, scales, omega0, norm, cdtype, D, L, K, H)
    half = half_width(tol)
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
        plan.gains.append((gain(omega, float(s), omega0, norm, dt) / D).astype(plan.rdtype))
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


def workers_or_default(workers: int | None) -> int:
    return max(1, os.cpu_count() or 1) if workers is None else int(workers)


Reader = Callable[[int, int], np.ndarray]
Sink = Callable[[int, int, int, np.ndarray], None]


def run(
    plan: Plan,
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
    (complex, zeros, ``(J, >= (blocks - 1) H / D + L / D)``) the inverse FFTs
    run in place in ``store`` instead: each block's garbage tail is zeroed or
    overwritten by the next block, whose other samples are still zero.
    ``flush(a)`` runs after each block.  Scale batches are
    shared among ``workers`` threads (numpy and pocketfft release the GIL),
    so sinks must only write rows ``j0:j1`` or lock.
    """
    D, L, K, H, M = plan.D, plan.L, plan.K, plan.H, plan.M
    J = len(plan.scales)
    batches = [(j0, min(J, j0 + batch)) for j0 in range(0, J, batch)]
    starts = list(range(0, n, H))
    # Threads pay off from a few hundred thousand output values on.
    T = max(1, min(workers, len(batches))) if J * M * len(starts) >= _THREADED_MIN else 1
    bufs = [np.zeros((batch, M), dtype=plan.cdtype) for _ in range(T)] if store is None else []

    def spectrum(a: int) -> np.ndarray:
        seg = np.zeros(L, dtype=plan.rdtype)
        hi = min(a + H + K, n)
        seg[: hi - a] = read(a, hi)
        if a > 0:
            lo = max(a - K, 0)
            seg[L - (a - lo) :] = read(lo, a)
        return sfft.rfft(seg)

    def work(t: int, X: np.ndarray, a: int) -> None:
        q0 = a // D
        nq = -(-min(H, n - a) // D)
        for j0, j1 in batches[t::T]:
            buf = bufs[t][: j1 - j0] if store is None else store[j0:j1, q0 : q0 + M]
            # A zeroed store holds zeros beyond the previous block's tail.
            dirty = M if store is None else (0 if a == 0 else M - H // D)
            for r, j in enumerate(range(j0, j1)):
                _fill(buf[r], X, int(plan.k0[j]), plan.gains[j], plan.pieces[j], dirty)
            w = sfft.ifft(buf, axis=-1, overwrite_x=True, workers=1)
            if store is not None:
                if not np.shares_memory(w, store):  # pragma: no cover - scipy works in place here
                    store[j0:j1, q0 : q0 + M] = w
            elif whole:
                sink(j0, j1, a, w)  # type: ignore[misc]
            else:
                sink(j0, j1, q0, w[:, :nq])  # type: ignore[misc]

    pool = _pool(T) if T > 1 else None
    X = spectrum(starts[0])
    # delay: the many short transforms inside a longer job (e.g. per-event peak
    # frequencies under analyse's bar) draw no bar of their own
    for i, a in enumerate(progress(starts, total=len(starts), desc=desc, delay=0.5)):
        if pool is None:
            work(0, X, a)
            X_next = spectrum(starts[i + 1]) if i + 1 < len(starts) else None
        else:
            futs = [pool.submit(work, t, X, a) for t in range(T)]
            # the next block's spectrum while the threads work on this one
            X_next = spectrum(starts[i + 1]) if i + 1 < len(starts) else None
            for fut in futs:
                fut.result()
        if flush is not None:
            flush(a)
        X = X_next  # type: ignore[assignment]


_POOLS: dict[int, ThreadPoolExecutor] = {}
_POOLS_LOCK = threading.Lock()


def _pool(T: int) -> ThreadPoolExecutor:
    """A process-wide pool of ``T`` threads, created once (starting threads
    for every call costs milliseconds)."""
    with _POOLS_LOCK:
        if T not in _POOLS:
            _POOLS[T] = ThreadPoolExecutor(T, thread_name_prefix="slapsig-cwt")
        return _POOLS[T]


def store_width(plan: Plan, n: int) -> int:
    """Columns an in-place store needs: the last block's whole buffer."""
    last = (max(n - 1, 0) // plan.H) * plan.H
    return last // plan.D + plan.M


def _fill(
    row: np.ndarray, X: np.ndarray, k0: int, g: np.ndarray, pieces: list[tuple[int, int, int]], dirty: int
) -> None:
    """Write the folded product ``X[k] G[k]`` into ``row`` and zeros
    elsewhere in ``row[:dirty]`` (the rest of ``row`` is zero already)."""
    if len(pieces) == 1:
        i0, i1, d0 = pieces[0]
        d1 = d0 + (i1 - i0)
        row[: min(d0, dirty)] = 0
        np.multiply(X[k0 + i0 : k0 + i1], g[i0:i1], out=row[d0:d1])
        if dirty > d1:
            row[d1:dirty] = 0
        return
    row[:dirty] = 0
    for i0, i1, d0 in pieces:
        row[d0 : d0 + (i1 - i0)] += X[k0 + i0 : k0 + i1] * g[i0:i1]
