"""Simulated impact tests: force pulses into a lumped model, exact in discrete time.

The response of a model's transfer function (receptance, mobility or
accelerance) to a sampled force is computed by partial fractions: each pole
lambda_i with residue r_i is a first-order system y' = lambda_i y + r_i u,
discretised exactly for a force that is linear between samples
(first-order hold), plus the direct term.  The hold's relative error is
(omega T)^2 / 12, so :func:`simulate_hammer_test` simulates on a grid
``oversample`` times finer than the DAQ's, applies the same zero-phase
anti-alias filter to force and response (identical filters cancel in the
FRF) and keeps every ``oversample``-th sample, as a DAQ records a continuous
test.  Used by the tests and for planning a test (record length, hits,
windows).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from scipy import signal as sps

from slapsig.errors import SignalError
from slapsig.mobility.conversions import KINDS
from slapsig.mobility.models import LumpedModel, get_model, poly_roots

__all__ = ["half_sine_pulses", "simulate_response", "simulate_hammer_test", "transfer_polynomials"]

_RESPONSE_KIND = {"displacement": "receptance", "velocity": "mobility", "acceleration": "accelerance"}


def half_sine_pulses(
    n: int, fs: float, *, times_s: Sequence[float], width_s: float | Sequence[float], peaks_n: float | Sequence[float]
) -> np.ndarray:
    """Force record of ``n`` samples with half-sine pulses starting at
    ``times_s``, of duration ``width_s`` and peak ``peaks_n`` (N)."""
    times = np.atleast_1d(np.asarray(times_s, dtype=np.float64))
    widths = np.broadcast_to(np.asarray(width_s, dtype=np.float64), times.shape)
    peaks = np.broadcast_to(np.asarray(peaks_n, dtype=np.float64), times.shape)
    t = np.arange(n) / fs
    out = np.zeros(n)
    for t0, w, a in zip(times, widths, peaks, strict=True):
        i0 = max(int(np.floor(t0 * fs)), 0)
        i1 = min(int(np.ceil((t0 + w) * fs)) + 1, n)
        tt = t[i0:i1] - t0
        inside = (tt >= 0) & (tt <= w)
        out[i0:i1] += np.where(inside, a * np.sin(np.pi * np.clip(tt, 0, w) / w), 0.0)
    return out


def transfer_polynomials(model: str | LumpedModel, params: Mapping[str, float], response: str = "acceleration"):
    """Numerator and denominator in s of response/force for ``response`` in
    {"displacement", "velocity", "acceleration"}."""
    m = get_model(model)
    if response not in _RESPONSE_KIND:
        raise SignalError(f"response {response!r}: expected one of {', '.join(_RESPONSE_KIND)}")
    num, den = m.polynomials(m.pack(params))
    p = KINDS[_RESPONSE_KIND[response]] - KINDS["mobility"]
    if p > 0:
        num = np.polymul(num, [1.0] + [0.0] * p)
    elif p < 0:
        den = np.polymul(den, [1.0] + [0.0] * (-p))
    return np.trim_zeros(np.asarray(num, dtype=np.float64), "f"), np.trim_zeros(np.asarray(den, dtype=np.float64), "f")


def simulate_response(
    model: str | LumpedModel,
    params: Mapping[str, float],
    force: np.ndarray,
    fs: float,
    *,
    response: str = "acceleration",
) -> np.ndarray:
    """Response samples of ``model`` to ``force`` (N, sampled at ``fs``),
    starting at rest, exact for a force linear between samples.

    Raises
    ------
    SignalError
        When the transfer function is improper (e.g. the acceleration of the
        massless drive point of the ``series`` model: simulate its velocity).
    """
    num, den = transfer_polynomials(model, params, response)
    if num.size > den.size:
        raise SignalError(
            f"{response} of model {get_model(model).name!r} over force is improper "
            "(grows without bound with frequency); simulate a lower derivative"
        )
    u = np.asarray(force, dtype=np.float64)
    # direct term and strictly proper remainder
    direct = 0.0
    if num.size == den.size:
        direct = num[0] / den[0]
        num = np.polysub(num, direct * den)
    poles = _all_roots(den)
    dden = np.polyder(den)
    h = 1.0 / fs
    y = np.full(u.shape, direct) * u
    for lam in poles:
        if lam.imag < 0:
            continue  # its conjugate adds the real part twice below
        r = np.polyval(num, lam) / np.polyval(dden, lam)
        x = lam * h
        phi = np.exp(x)
        if abs(x) < 1e-6:
            g1 = h * (0.5 + x / 6.0)
            g0 = h * (0.5 + x / 3.0)
        else:
            g1 = (phi - 1 - x) / (lam * x)
            g0 = (phi - 1) / lam - g1
        # y[n] = phi y[n-1] + r (g1 u[n] + g0 u[n-1]): exact first-order hold
        yi = sps.lfilter(np.array([r * g1, r * g0]), np.array([1.0, -phi]), u.astype(np.complex128))
        y += 2.0 * yi.real if abs(lam.imag) > 0 else yi.real
    return y


def _all_roots(den: np.ndarray) -> np.ndarray:
    """All roots including those at s = 0 (trailing zero coefficients)."""
    den = np.trim_zeros(np.asarray(den, dtype=np.float64), "f")
    n_zero = den.size - np.trim_zeros(den, "b").size
    roots = poly_roots(den)
    roots = np.concatenate([roots, np.zeros(n_zero, dtype=np.complex128)])
    # snap nearly real roots so that conjugate pairs are counted once
    roots = np.where(np.abs(roots.imag) <= 1e-10 * np.maximum(np.abs(roots), 1e-300), roots.real + 0j, roots)
    if np.unique(np.round(roots, 9)).size < roots.size:
        raise SignalError("repeated poles are not supported by the exact simulation")
    return roots


def simulate_hammer_test(
    model: str | LumpedModel,
    params: Mapping[str, float],
    *,
    fs: float,
    n: int,
    hit_times_s: Sequence[float],
    width_s: float | Sequence[float] = 0.3e-3,
    peaks_n: float | Sequence[float] = 100.0,
    response: str = "acceleration",
    oversample: int = 8,
) -> tuple[np.ndarray, np.ndarray]:
    """Force and response (noise-free) of an impact test as a DAQ at ``fs`` records it.

    Half-sine pulses (``width_s``, ``peaks_n``) at ``hit_times_s`` drive the
    model; the response is simulated exactly on a grid ``oversample`` times
    finer, both channels pass the same zero-phase anti-alias filter (8th
    order Butterworth at 0.4 fs) and are sampled at ``fs``.  Add noise,
    clipping or double hits to the returned arrays as the test needs.
    """
    if oversample < 1:
        raise SignalError(f"oversample {oversample} must be >= 1")
    fine = n * oversample
    ffs = fs * oversample
    f_fine = half_sine_pulses(fine, ffs, times_s=hit_times_s, width_s=width_s, peaks_n=peaks_n)
    x_fine = simulate_response(model, params, f_fine, ffs, response=response)
    if oversample > 1:
        sos = sps.butter(8, 0.4 * fs, fs=ffs, output="sos")
        # an offset keeps the filter state out of subnormal numbers (slow) in
        # the silent stretches; the filter passes it unchanged (unit DC gain)
        cf = float(np.max(np.abs(f_fine))) or 1.0
        cx = float(np.max(np.abs(x_fine))) or 1.0
        f_fine = sps.sosfiltfilt(sos, f_fine + cf) - cf
        x_fine = sps.sosfiltfilt(sos, x_fine + cx) - cx
    return f_fine[::oversample].copy(), x_fine[::oversample].copy()
