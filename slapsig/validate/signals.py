"""Measured against predicted block acceleration: band-passed levels per
side, and scale-averaged wavelet band power against crank angle with its
correlation and lag.

Band power (seed 004 eqs 18-19; :func:`slapsig.signal.wavelets.band_power`):
the Morlet (omega0 = 8) power averaged over the scales of the band, i.e. the
local variance of the band, of the measured accelerometer and of the
predicted acceleration at it (:mod:`slapsig.validate.structure`).  Each is
folded into :data:`BIN_DEG` bins of the angle in the cycle over the
complete cycles (mean power per bin: the ensemble average), in dB re
(1 um/s^2)^2.

The shapes are compared, not the levels (those are compared on their own,
band-passed, per side): the measured curve has a background (noise, tones,
combustion) that the model has not, and a model with no background shows
the Morlet transform's Gaussian leakage tens of dB down, over a hundred
degrees around each impact at the band's low edge.  So the predicted power
is scaled to the measured mean power above the background and the
background added: ``P' = g P_pred + B`` with ``B`` the median of the
measured curve (events are short: the median is the background) and ``g``
= mean(max(P_meas - B, 0)) / mean(P_pred).  The prediction is thus seen
as it would appear in the recording.

Correlation and lag: Pearson's r of the two clipped dB curves over the
cycle (the measured against the predicted seen through the background),
at zero lag and at the lag (within +-:data:`MAX_LAG_DEG`, circular
over the 720 deg cycle) where it is largest; a positive lag means the
prediction comes *after* the measurement (the predicted curve shifted back
by the lag fits best).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from slapsig.errors import SignalError

if TYPE_CHECKING:
    from slapsig.crank.timing import CrankAngle
    from slapsig.io.recording import Channel

__all__ = [
    "SideSignals",
    "BIN_DEG",
    "seen_in_background",
    "MAX_LAG_DEG",
    "DECIMATE",
    "cycle_band_power",
    "correlation_and_lag",
    "compare_side",
]

#: Width of the crank-angle bins of the band-power curves, deg.
BIN_DEG = 2.0
#: Largest lag searched, deg CA.
MAX_LAG_DEG = 90.0
#: Band power is computed at every DECIMATE-th sample (exact, not smoothed;
#: 51.2 kHz / 8 = 6.4 kHz still resolves 0.5 deg at 6000 rpm).
DECIMATE = 8
#: Reference of the acceleration levels, m/s^2 (ISO 1683).
ACC_REF = 1e-6


@dataclass(frozen=True, eq=False)
class SideSignals:
    """Measured and predicted block acceleration at one accelerometer.

    Attributes
    ----------
    side, channel : str
    force_column : str
        The model trace that drove the prediction.
    structure : str
        The response used (``StructureResponse.provenance``).
    predicted : ndarray
        Predicted acceleration at every sample of the channel, m/s^2.
    measured_leq_db, predicted_leq_db : float
        Band-passed equivalent level over the complete cycles, dB re 1 um/s^2.
    angle_deg : ndarray
        Bin centres in the cycle, deg.
    measured_db, predicted_db : ndarray
        Ensemble band power per bin, dB re (1 um/s^2)^2.
    predicted_seen_db : ndarray
        The predicted curve seen through the measured background (module docstring), dB.
    correlation, correlation_at_lag, lag_deg : float
    """

    side: str
    channel: str
    force_column: str
    structure: str
    predicted: np.ndarray
    measured_leq_db: float
    predicted_leq_db: float
    angle_deg: np.ndarray
    measured_db: np.ndarray
    predicted_db: np.ndarray
    predicted_seen_db: np.ndarray
    correlation: float
    correlation_at_lag: float
    lag_deg: float

    def summary(self) -> dict[str, Any]:
        return {
            "side": self.side,
            "channel": self.channel,
            "force_column": self.force_column,
            "structure": self.structure,
            "measured_leq_db": self.measured_leq_db,
            "predicted_leq_db": self.predicted_leq_db,
            "level_difference_db": self.predicted_leq_db - self.measured_leq_db,
            "band_power_correlation": self.correlation,
            "band_power_correlation_at_lag": self.correlation_at_lag,
            "band_power_lag_deg": self.lag_deg,
        }


def cycle_band_power(
    power: np.ndarray, t: np.ndarray, ca: CrankAngle, cycles: np.ndarray, bin_deg: float = BIN_DEG
) -> tuple[np.ndarray, np.ndarray]:
    """Mean of ``power`` (at times ``t``) in bins of the angle in the cycle over
    the complete ``cycles``; returns bin centres (deg) and the means (NaN in
    empty bins)."""
    a = ca.angle(t)
    cyc = np.floor(a / 720.0).astype(np.int64)
    keep = np.isin(cyc, cycles)
    n_bins = int(round(720.0 / bin_deg))
    b = np.minimum((np.mod(a[keep], 720.0) / bin_deg).astype(np.int64), n_bins - 1)
    s = np.bincount(b, weights=np.asarray(power, dtype=np.float64)[keep], minlength=n_bins)
    c = np.bincount(b, minlength=n_bins).astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(c > 0, s / c, np.nan)
    return (np.arange(n_bins) + 0.5) * bin_deg, mean


def _db(power: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(np.maximum(power, 1e-300) / ACC_REF**2)


def seen_in_background(measured: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    """The predicted band power (linear) scaled to the measured mean power
    above the measured background, plus that background (module docstring)."""
    m = np.asarray(measured, dtype=np.float64)
    p = np.asarray(predicted, dtype=np.float64)
    ok = np.isfinite(m) & np.isfinite(p)
    if not ok.any():
        return np.full(p.shape, np.nan)
    background = float(np.median(m[ok]))
    above = float(np.mean(np.maximum(m[ok] - background, 0.0)))
    mean_p = float(np.mean(p[ok]))
    g = above / mean_p if mean_p > 0 else 0.0
    return g * p + background


def _pearson(x: np.ndarray, y: np.ndarray) -> float:
    x, y = x - x.mean(), y - y.mean()
    den = float(np.sqrt(np.sum(x * x) * np.sum(y * y)))
    return float(np.sum(x * y) / den) if den > 0 else float("nan")


def correlation_and_lag(
    measured_db: np.ndarray,
    predicted_db: np.ndarray,
    bin_deg: float = BIN_DEG,
    *,
    max_lag_deg: float = MAX_LAG_DEG,
) -> tuple[float, float, float]:
    """Correlation at zero lag, the best correlation and its lag in deg
    (positive: the prediction is late) of two dB curves over one cycle;
    empty bins are left out."""
    m = np.asarray(measured_db, float)
    p = np.asarray(predicted_db, float)
    if m.shape != p.shape:
        raise SignalError(f"band-power curves of {m.size} and {p.size} bins cannot be compared")
    k = int(round(max_lag_deg / bin_deg))
    lags = np.arange(-k, k + 1)

    def r_at(lag: int) -> float:
        q = np.roll(p, -lag)
        ok = np.isfinite(m) & np.isfinite(q)
        return _pearson(m[ok], q[ok]) if ok.sum() > 2 else float("nan")

    r = np.array([r_at(int(L)) for L in lags])
    r0 = float(r[k])
    if not np.any(np.isfinite(r)):
        return r0, float("nan"), float("nan")
    best = float(np.nanmax(r))
    ties = np.flatnonzero(r >= best - 1e-12)  # a flat curve: the smallest shift
    j = int(ties[np.argmin(np.abs(lags[ties]))])
    return r0, float(r[j]), float(lags[j] * bin_deg)


def compare_side(
    channel: Channel,
    predicted: np.ndarray,
    ca: CrankAngle,
    cycles: np.ndarray,
    band: tuple[float, float],
    *,
    force_column: str,
    structure: str,
) -> SideSignals:
    """Levels and band-power curves of one accelerometer, measured against
    ``predicted`` (m/s^2 at its samples)."""
    from slapsig.signal.filters import bandpass
    from slapsig.signal.levels import level_db
    from slapsig.signal.wavelets import band_power

    x = channel.read()
    if predicted.shape != x.shape:
        raise SignalError(f"prediction of {predicted.size} samples for channel {channel.name!r} of {x.size}")
    t0s = ca.time(720.0 * np.asarray(cycles, float))
    t1s = ca.time(720.0 * (np.asarray(cycles, float) + 1.0))
    i0 = int(np.clip(np.ceil((t0s.min() - channel.t0) * channel.fs), 0, x.size))
    i1 = int(np.clip(np.floor((t1s.max() - channel.t0) * channel.fs), i0 + 1, x.size))
    meas_lev = level_db(bandpass(x, channel.fs, *band)[i0:i1], ACC_REF)
    pred_lev = level_db(bandpass(predicted, channel.fs, *band)[i0:i1], ACC_REF)
    bp_m = band_power(x, channel.fs, band[0], band[1], decimate=DECIMATE, dtype=np.float64)
    bp_p = band_power(predicted, channel.fs, band[0], band[1], decimate=DECIMATE, dtype=np.float64)
    t = channel.t0 + np.arange(bp_m.size) * DECIMATE / channel.fs
    ang, pm = cycle_band_power(bp_m, t, ca, cycles)
    _, pp = cycle_band_power(bp_p, t, ca, cycles)
    mdb, pdb, seen = _db(pm), _db(pp), _db(seen_in_background(pm, pp))
    r0, rl, lag = correlation_and_lag(mdb, seen)
    return SideSignals(
        channel.side or "",
        channel.name,
        force_column,
        structure,
        predicted,
        meas_lev,
        pred_lev,
        ang,
        mdb,
        pdb,
        seen,
        r0,
        rl,
        lag,
    )
