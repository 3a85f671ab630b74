"""Engine cycles: resampling channels onto a crank-angle grid and the per-cycle table.

Cycle ``k`` spans ``[720 k, 720 (k + 1))`` of the unwrapped crank angle
(0 = firing TDC; DESIGN.md, Conventions).  Only complete cycles, covered by
both the crank angle and the channel, are resampled or tabulated.

Resampling (:func:`to_angle_grid`) has two methods:

- ``"interp"``: linear interpolation of the samples at the times of the
  grid angles (exact for a band-limited signal much slower than the grid;
  aliases anything faster than half the grid rate);
- ``"mean"``: the mean over each grid angle +- half a step of the linearly
  interpolated samples (the exact integral, so it does not depend on where
  within the bin the samples fall): a box-car anti-alias filter matched to
  the grid, without phase shift, response ``sinc(f step)``.

``"auto"`` takes ``"mean"`` when a grid step holds at least two samples at
the highest speed, else ``"interp"``.  For band-limited analysis of fast
signals (accelerations, sound) band-pass them first (``slapsig.filters``)
and resample their envelope or power rather than the raw signal.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from slapsig.errors import SignalError
from slapsig.recording import Channel

if TYPE_CHECKING:  # pragma: no cover
    from model.spec import Geometry
    from slapsig.angle import CrankAngle

__all__ = ["AngleGrid", "CYCLE_COLUMNS", "channel_span", "complete_cycles", "to_angle_grid", "cycle_table"]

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


@dataclass(frozen=True)
class AngleGrid:
    """A channel resampled onto a uniform crank-angle grid, one row per cycle.

    Attributes
    ----------
    crank_deg : ndarray, shape (n_angles,)
        Grid angles within the cycle, ``0, step, ..., 720 - step``.
    values : ndarray, shape (n_cycles, n_angles)
        The channel at ``720 * cycles[i] + crank_deg``.
    cycles : ndarray of int, shape (n_cycles,)
        Cycle numbers.
    name, unit : str
        Of the channel.
    method : str
        ``"interp"`` or ``"mean"``.
    """

    crank_deg: np.ndarray
    values: np.ndarray
    cycles: np.ndarray
    name: str = ""
    unit: str = ""
    method: str = "interp"

    @property
    def step_deg(self) -> float:
        return float(self.crank_deg[1] - self.crank_deg[0]) if self.crank_deg.size > 1 else 720.0

    def mean(self) -> np.ndarray:
        """Cycle average (ensemble mean over the cycles) at each grid angle."""
        return self.values.mean(axis=0)


def channel_span(channel: Channel) -> tuple[float, float]:
    """Times of the first and the last sample of ``channel`` in s."""
    return channel.t0, channel.t0 + (channel.n - 1) / channel.fs


def complete_cycles(ca: CrankAngle, t_lo: float | None = None, t_hi: float | None = None) -> np.ndarray:
    """Numbers of the cycles lying wholly within the crank angle's span and ``[t_lo, t_hi]``."""
    lo, hi = ca.span
    if t_lo is not None:
        lo = max(lo, t_lo)
    if t_hi is not None:
        hi = min(hi, t_hi)
    if hi <= lo:
        return np.empty(0, dtype=np.int64)
    a0, a1 = ca.angle(np.array([lo, hi]))
    first = int(np.ceil(a0 / 720.0 - 1e-9))
    last = int(np.floor(a1 / 720.0 + 1e-9)) - 1
    return np.arange(first, last + 1, dtype=np.int64) if last >= first else np.empty(0, dtype=np.int64)


def to_angle_grid(
    channel: Channel,
    ca: CrankAngle,
    step_deg: float = 1.0,
    *,
    method: str = "auto",
    cycles: np.ndarray | None = None,
) -> AngleGrid:
    """Resample a channel onto ``720 k + j * step_deg`` for each complete cycle ``k``.

    Parameters
    ----------
    channel : Channel
    ca : CrankAngle
        From :func:`slapsig.angle.crank_angle`.
    step_deg : float
        Grid step in degrees; 720 must be a whole multiple of it.
    method : {"auto", "interp", "mean"}
        See the module docstring.
    cycles : ndarray of int, optional
        Cycles to resample (default: all complete ones the channel covers).

    Returns
    -------
    AngleGrid

    Raises
    ------
    SignalError
        For a bad step or method, or when the channel covers no complete cycle.
    """
    n_ang = 720.0 / step_deg if step_deg > 0 else 0.0
    if not (step_deg > 0 and abs(n_ang - round(n_ang)) < 1e-9):
        raise SignalError(f"crank-angle step {step_deg!r} deg: expected a positive divisor of 720")
    if method not in ("auto", "interp", "mean"):
        raise SignalError(f"resampling method {method!r} unknown; expected 'auto', 'interp' or 'mean'")
    n_ang = int(round(n_ang))
    grid = np.arange(n_ang) * step_deg
    if cycles is None:
        cycles = complete_cycles(ca, *channel_span(channel))
    cycles = np.asarray(cycles, dtype=np.int64)
    if cycles.size == 0:
        raise SignalError(
            f"channel {channel.name!r} ({channel.t0:.6g}-{channel.t_end:.6g} s) covers no complete engine cycle; "
            "record at least one full cycle (720 deg)"
        )
    x = channel.data
    angles = 720.0 * cycles[:, None] + grid[None, :]
    t_grid = ca.time(angles.ravel())
    if method == "auto":
        rpm_max = float(np.max(ca.speed_rpm(t_grid)))
        samples_per_step = channel.fs * step_deg / (6.0 * rpm_max)
        method = "mean" if samples_per_step >= 2.0 else "interp"
    interp = _interp_at_times(x, channel, t_grid).reshape(angles.shape)
    if method == "interp":
        values = interp
    else:
        # only the samples of the requested cycles (plus a step) are looked at
        t_lo, t_hi = ca.time(np.array([720.0 * cycles[0] - step_deg, 720.0 * (cycles[-1] + 1) + step_deg]))
        i0 = max(int(np.floor((t_lo - channel.t0) * channel.fs)), 0)
        i1 = min(int(np.ceil((t_hi - channel.t0) * channel.fs)) + 1, channel.n)
        seg = x[i0:i1]
        th = ca.angle(channel.t0 + np.arange(i0, i1) / channel.fs)
        half = 0.5 * step_deg
        lo = _integral_at(th, seg, angles.ravel() - half)
        hi = _integral_at(th, seg, angles.ravel() + half)
        values = ((hi - lo) / step_deg).reshape(angles.shape)
    return AngleGrid(grid, values, cycles, channel.name, channel.unit, method)


def _integral_at(th: np.ndarray, x: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Integral over angle of the linearly interpolated samples from th[0] to a (exact)."""
    cum = np.concatenate(([0.0], np.cumsum(0.5 * (x[1:] + x[:-1]) * np.diff(th))))
    i = np.clip(np.searchsorted(th, a, side="right") - 1, 0, th.size - 2)
    d = th[i + 1] - th[i]
    u = a - th[i]
    return cum[i] + x[i] * u + 0.5 * (x[i + 1] - x[i]) / d * u * u


def _interp_at_times(x: np.ndarray, channel: Channel, t: np.ndarray) -> np.ndarray:
    u = (np.asarray(t, dtype=np.float64) - channel.t0) * channel.fs
    i = np.clip(np.floor(u).astype(np.int64), 0, max(x.size - 2, 0))
    w = np.clip(u - i, 0.0, 1.0)
    if x.size < 2:
        return np.full(u.shape, x[0] if x.size else np.nan)
    return x[i] * (1.0 - w) + x[i + 1] * w


def cycle_table(
    ca: CrankAngle,
    pressure: Channel | None = None,
    geometry: Geometry | None = None,
    *,
    step_deg: float = 0.5,
) -> pd.DataFrame:
    """The per-cycle table (columns :data:`CYCLE_COLUMNS`) of the complete cycles.

    Peak pressure and its angle come from the samples themselves; IMEP
    (gross and net, :func:`slapsig.pressure.imep`) from the pressure on a
    ``step_deg`` grid.  Pressure columns are NaN without a pressure channel
    (or outside its span), IMEP without a geometry.
    """
    from slapsig.pressure import geometry_kwargs, imep

    cyc = complete_cycles(ca)
    t_start = ca.time(720.0 * cyc)
    t_end = ca.time(720.0 * (cyc + 1))
    nan = np.full(cyc.size, np.nan)
    table = pd.DataFrame(
        {
            "cycle": cyc,
            "t_start_s": t_start,
            "t_end_s": t_end,
            "mean_rpm": 120.0 / (t_end - t_start) if cyc.size else nan,
            "peak_pressure_pa": nan,
            "peak_pressure_deg": nan.copy(),
            "imep_gross_pa": nan.copy(),
            "imep_net_pa": nan.copy(),
        },
        columns=list(CYCLE_COLUMNS),
    )
    if pressure is None or cyc.size == 0:
        return table
    pc = complete_cycles(ca, *channel_span(pressure))
    if pc.size == 0:
        return table
    rows = np.searchsorted(cyc, pc)
    x = pressure.data
    i0 = np.ceil((t_start[rows] - pressure.t0) * pressure.fs - 1e-9).astype(np.int64)
    i1 = np.ceil((t_end[rows] - pressure.t0) * pressure.fs - 1e-9).astype(np.int64)
    i0, i1 = np.clip(i0, 0, x.size - 1), np.clip(i1, 1, x.size)
    peak_i = np.array([a + int(np.argmax(x[a:b])) for a, b in zip(i0, i1, strict=True)])
    table.loc[rows, "peak_pressure_pa"] = x[peak_i]
    table.loc[rows, "peak_pressure_deg"] = ca.angle(pressure.t0 + peak_i / pressure.fs) - 720.0 * pc
    if geometry is not None:
        g = to_angle_grid(pressure, ca, step_deg, cycles=pc)
        res = imep(g.crank_deg, g.values, **geometry_kwargs(geometry))
        table.loc[rows, "imep_gross_pa"] = res.gross_pa
        table.loc[rows, "imep_net_pa"] = res.net_pa
    return table
