"""The source papers' asymptote method, kept as a labelled comparison.

Seeds 001 (eqs 5-6) and 002 read the dynamic parameters at the first
anti-resonance omega_a of the mobility: below it Y ~ -j/(m omega), above it
Y ~ j omega/K, and they evaluate both asymptotes with the mobility measured
AT omega_a.  This is biased; use :func:`slapsig.mobility.fit.fit_model`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slapsig.errors import FitError
from slapsig.mobility.fit import check_band
from slapsig.mobility.frf import FRF

__all__ = ["AsymptoteEstimate", "asymptote_method", "asymptote_bias"]

#: How far |Y| must rise from its minimum to both band edges to count as an anti-resonance dip.
DIP_RISE = 2.0


@dataclass(frozen=True)
class AsymptoteEstimate:
    """M, K, C read off the anti-resonance as the seeds do (biased, see
    :func:`asymptote_method`)."""

    anti_resonance_hz: float
    mobility_at_anti_resonance: float
    M: float
    K: float
    C: float
    method: str = "seeds 001/002 asymptote method (biased by ~1/(2 zeta); comparison only)"

    def summary(self) -> dict:
        return {
            "method": self.method,
            "anti_resonance_hz": self.anti_resonance_hz,
            "mobility_at_anti_resonance_m_per_n_s": self.mobility_at_anti_resonance,
            "M_kg": self.M,
            "K_n_per_m": self.K,
            "C_n_s_per_m": self.C,
        }


def asymptote_bias(zeta: float) -> dict[str, float]:
    """Ratios estimate/true of the asymptote method on the series model with
    damping ratio zeta = C / (2 sqrt(K M)), read exactly at omega_a:
    M and K: sqrt(1 + 4 zeta^2) / (2 zeta); C: sqrt(1 + 4 zeta^2) / (4 zeta^2)."""
    r = np.sqrt(1 + 4 * zeta**2)
    return {"M": float(r / (2 * zeta)), "K": float(r / (2 * zeta)), "C": float(r / (4 * zeta**2))}


def asymptote_method(frf: FRF, *, band_hz: tuple[float, float] | None = None) -> AsymptoteEstimate:
    """M, K, C by the seeds' asymptote method (seed 001 eqs 5-6).

    The first anti-resonance omega_a is taken as the minimum of |Y| in the
    band; then M = 1/(omega_a |Y(omega_a)|) (eq 5), K = omega_a / |Y(omega_a)|
    (eq 6), and C = 1/|Y(omega_a)| (the damper line that the series model
    reduces to at omega_a; the papers do not say how they obtain C).

    Bias: for the series model Y = 1/(jwM) + jw/(K + jwC) with
    zeta = C/(2 sqrt(KM)), |Y(omega_a)| = 2 zeta / (sqrt(KM) sqrt(1 + 4 zeta^2))
    is the bottom of the dip, not the asymptotes' value 1/sqrt(KM) there, so
    M and K come out too large by sqrt(1 + 4 zeta^2)/(2 zeta) ~ 1/(2 zeta)
    (+905 % at zeta = 0.05, +2400 % at zeta = 0.02) and C by
    sqrt(1 + 4 zeta^2)/(4 zeta^2) (x100 at zeta = 0.05); noise at the dip
    and a coarse frequency grid change these further.  Only omega_a = sqrt(K/M)
    is unbiased.  See :func:`asymptote_bias`.
    """
    lo, hi = check_band(frf, band_hz)
    y = frf.to("mobility")
    f = y.freq.hz
    sel = (f >= lo) & (f <= hi) & (f > 0) & np.isfinite(y.values)
    if np.count_nonzero(sel) < 3:
        raise FitError(f"band {lo:g}-{hi:g} Hz holds fewer than 3 frequencies for the asymptote method")
    fs_, ys = f[sel], np.abs(y.values[sel])
    i = int(np.argmin(ys))
    # a dip rises on both sides: the band's edges (median of their first and
    # last 5 % of lines) stand at DIP_RISE times the minimum or more; a
    # minimum that noise puts near the edge of a falling mobility is none
    edge = max(1, ys.size // 20)
    rise = min(np.median(ys[:edge]), np.median(ys[-edge:])) / ys[i]
    if i == 0 or i == ys.size - 1 or rise < DIP_RISE:
        raise FitError(
            f"no anti-resonance inside {lo:g}-{hi:g} Hz (|Y| is smallest at {fs_[i]:g} Hz, and the "
            f"band's edges stand only {rise:.3g} times above it); the asymptote method needs the dip "
            "inside the band"
        )
    wa = 2 * np.pi * fs_[i]
    ya = float(ys[i])
    return AsymptoteEstimate(
        anti_resonance_hz=float(fs_[i]), mobility_at_anti_resonance=ya, M=1.0 / (wa * ya), K=wa / ya, C=1.0 / ya
    )
