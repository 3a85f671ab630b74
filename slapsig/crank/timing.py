"""The map between time and crank angle of a recording: :class:`CrankAngle`.

Made by :func:`slapsig.crank.angle.crank_angle` from an encoder, the
cylinder pressure or a nominal speed, and by :func:`from_knots` from any
(time, angle) knots.  The angle is unwrapped, in degrees, 0 = firing TDC,
cycle ``k`` is ``[720 k, 720 (k + 1))`` (DESIGN.md, Conventions).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.interpolate import CubicSpline

from slapsig.crank.encoder import EncoderDecode
from slapsig.crank.indicating import TdcEstimate
from slapsig.io.recording import Channel

__all__ = ["CrankAngle", "CYCLE_COLUMNS", "from_knots", "normalised"]

#: Columns of the per-cycle table (stable; users script against them).
CYCLE_COLUMNS = (
    "cycle",
    "t_start_s",
    "t_end_s",
    "mean_rpm",
    "peak_pressure_pa",
    "peak_pressure_deg",
    "imep_gross_pa",
    "imep_net_pa",
)

#: Values evaluated at a time by the interpolants (their temporaries stay small).
_CHUNK = 1 << 16


def _chunked(f, x: np.ndarray | float) -> np.ndarray:
    """``f(x)`` evaluated ``_CHUNK`` values at a time (elementwise, so equal to one call)."""
    x = np.asarray(x, dtype=np.float64)
    if x.size <= _CHUNK:
        return f(x)
    flat = x.ravel()
    out = np.empty(flat.size)
    for a in range(0, flat.size, _CHUNK):
        out[a : a + _CHUNK] = f(flat[a : a + _CHUNK])
    return out.reshape(x.shape)


@dataclass(frozen=True, eq=False)
class CrankAngle:
    """Crank angle as a function of time (see the module docstring).

    Attributes
    ----------
    method : str
        ``"encoder"``, ``"pressure"`` or ``"nominal"``.
    knot_time_s, knot_deg : ndarray
        Times and crank angles the angle is interpolated through (tooth
        edges, per-cycle TDC times, or the two ends).
    speed_time_s, speed_knots_rad_s, accel_knots_rad_s2 : ndarray
        Speed and angular acceleration at these times (interpolated linearly).
    span : tuple of float
        Times in s within which the angle is measured (extrapolated linearly
        with the end speed outside).
    tdc_offset_deg : float or None
        Crank angle of the encoder's reference mark after firing TDC, in
        [0, 360) (None without a reference or when TDC is unknown).
    tdc_uncertainty_deg : float or None
        About 95 % uncertainty of firing TDC (0 when given, None when unknown).
    tdc_source : str
        ``"given"``, ``"pressure"`` or ``"unknown"``.
    firing_known : bool
        Whether the firing revolution (not just the reference) is known.
    cycles : DataFrame
        The per-cycle table (:data:`CYCLE_COLUMNS`).
    warnings : tuple of str
        Everything assumed or repaired on the way.
    encoder : EncoderDecode or None
    tdc : TdcEstimate or None
    """

    method: str
    knot_time_s: np.ndarray
    knot_deg: np.ndarray
    speed_time_s: np.ndarray
    speed_knots_rad_s: np.ndarray
    accel_knots_rad_s2: np.ndarray
    span: tuple[float, float]
    tdc_offset_deg: float | None = None
    tdc_uncertainty_deg: float | None = None
    tdc_source: str = "unknown"
    firing_known: bool = False
    cycles: pd.DataFrame = field(default_factory=lambda: pd.DataFrame(columns=list(CYCLE_COLUMNS)))
    warnings: tuple[str, ...] = ()
    encoder: EncoderDecode | None = None
    tdc: TdcEstimate | None = None

    # -- interpolants ---------------------------------------------------
    @functools.cached_property
    def _fwd(self) -> CubicSpline:
        return CubicSpline(self.knot_time_s, self.knot_deg)

    @functools.cached_property
    def _inv(self) -> CubicSpline:
        return CubicSpline(self.knot_deg, self.knot_time_s)

    @functools.cached_property
    def _end_rates(self) -> tuple[float, float]:
        d = self._fwd.derivative()
        return float(d(self.knot_time_s[0])), float(d(self.knot_time_s[-1]))

    def angle(self, t: np.ndarray | float) -> np.ndarray:
        """Unwrapped crank angle in degrees at times ``t`` (s); 0 = firing TDC."""
        return _chunked(self._angle, t)

    def _angle(self, t: np.ndarray) -> np.ndarray:
        t0, t1 = self.knot_time_s[0], self.knot_time_s[-1]
        w0, w1 = self._end_rates
        out = self._fwd(np.clip(t, t0, t1))
        out = out + np.where(t < t0, (t - t0) * w0, 0.0) + np.where(t > t1, (t - t1) * w1, 0.0)
        return out

    def time(self, deg: np.ndarray | float) -> np.ndarray:
        """Time in s at which the crank reaches the (unwrapped) angles ``deg``."""
        return _chunked(self._time, deg)

    def _time(self, a: np.ndarray) -> np.ndarray:
        a0, a1 = self.knot_deg[0], self.knot_deg[-1]
        w0, w1 = self._end_rates
        out = self._inv(np.clip(a, a0, a1))
        out = out + np.where(a < a0, (a - a0) / w0, 0.0) + np.where(a > a1, (a - a1) / w1, 0.0)
        return out

    def speed_rad_s(self, t: np.ndarray | float) -> np.ndarray:
        """Crank speed in rad/s at times ``t``."""
        return np.interp(np.asarray(t, dtype=np.float64), self.speed_time_s, self.speed_knots_rad_s)

    def speed_rpm(self, t: np.ndarray | float) -> np.ndarray:
        """Crank speed in rpm at times ``t``."""
        return self.speed_rad_s(t) * (60.0 / (2.0 * np.pi))

    def accel_rad_s2(self, t: np.ndarray | float) -> np.ndarray:
        """Crank angular acceleration d omega/dt in rad/s^2 at times ``t``."""
        return np.interp(np.asarray(t, dtype=np.float64), self.speed_time_s, self.accel_knots_rad_s2)

    def channel_angle(self, channel: Channel, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Crank angle of samples ``[start, stop)`` of ``channel`` (default all),
        from their times without holding the times of all of them."""
        stop = channel.n if stop is None else min(stop, channel.n)
        start = max(0, min(start, stop))
        out = np.empty(stop - start)
        for a in range(start, stop, _CHUNK):
            b = min(stop, a + _CHUNK)
            out[a - start : b - start] = self._angle(channel.times(a, b))
        return out

    def cycle_of(self, t: np.ndarray | float) -> np.ndarray:
        """Cycle number (``floor(angle / 720)``) at times ``t``."""
        return np.floor(self.angle(t) / 720.0).astype(np.int64)

    @property
    def n_cycles(self) -> int:
        """Number of complete cycles."""
        return int(len(self.cycles))

    @property
    def mean_rpm(self) -> float:
        """Mean crank speed in rpm: 720 deg times the complete cycles over their
        time (first start to last end), or over the span when there is no
        complete cycle.  The one mean speed every command and summary reports."""
        cyc = self.cycles
        if len(cyc):
            t = float(cyc["t_end_s"].iloc[-1]) - float(cyc["t_start_s"].iloc[0])
            return 120.0 * len(cyc) / t
        a = self.angle(np.array(self.span))
        return float((a[1] - a[0]) / (self.span[1] - self.span[0]) / 6.0)

    def shifted(self, deg: float) -> CrankAngle:
        """The same motion with ``deg`` added to every angle (no table)."""
        return CrankAngle(
            self.method,
            self.knot_time_s,
            self.knot_deg + deg,
            self.speed_time_s,
            self.speed_knots_rad_s,
            self.accel_knots_rad_s2,
            self.span,
            encoder=self.encoder,
        )


def from_knots(method: str, t: np.ndarray, deg: np.ndarray, span: tuple[float, float]) -> CrankAngle:
    """A CrankAngle through (t, deg) knots, speed and acceleration from the spline's derivatives."""
    spl = CubicSpline(t, deg)
    w = np.radians(spl.derivative()(t))
    a = np.radians(spl.derivative(2)(t)) if t.size > 2 else np.zeros_like(t)
    return CrankAngle(method, np.asarray(t, float), np.asarray(deg, float), np.asarray(t, float), w, a, span)


def normalised(ca: CrankAngle, t_origin: float | None = None) -> CrankAngle:
    """Shift by whole cycles so that the angle at ``t_origin`` (default the
    span's start) lies in [0, 720): cycle 0 is the one the recording starts
    in, usually incomplete, and the first complete cycle is 0 or 1."""
    a0 = float(ca.angle(ca.span[0] if t_origin is None else t_origin))
    k = np.floor(a0 / 720.0)
    return ca.shifted(-720.0 * k) if k else ca
