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
signals (accelerations, sound) band-pass them first (``slapsig.signal.filters``)
and resample their envelope or power rather than the raw signal.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from slapsig.crank.encoder import BLOCK
from slapsig.crank.timing import CYCLE_COLUMNS, CrankAngle
from slapsig.errors import SignalError
from slapsig.io.recording import Channel

if TYPE_CHECKING:  # pragma: no cover
    from model.spec import Geometry

__all__ = ["AngleGrid", "CYCLE_COLUMNS", "channel_span", "complete_cycles", "to_angle_grid", "cycle_table"]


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
    block: int = BLOCK,
) -> AngleGrid:
    """Resample a channel onto ``720 k + j * step_deg`` for each complete cycle ``k``.

    Parameters
    ----------
    channel : Channel
    ca : CrankAngle
        From :func:`slapsig.crank.angle.crank_angle`.
    step_deg : float
        Grid step in degrees; 720 must be a whole multiple of it.
    method : {"auto", "interp", "mean"}
        See the module docstring.
    cycles : ndarray of int, optional
        Cycles to resample (default: all complete ones the channel covers).
    block : int
        About this many samples are read and resampled at a time (memory is
        the grid plus a block; the result does not depend on it but through
        the round-off of the ``"mean"`` integrals).

    Returns
    -------
    AngleGrid

    Raises
    ------
    SignalError
        For a bad step or method, or when the channel covers no complete cycle.
    """
    grid = _angle_grid(step_deg)
    if method not in ("auto", "interp", "mean"):
        raise SignalError(f"resampling method {method!r} unknown; expected 'auto', 'interp' or 'mean'")
    if cycles is None:
        cycles = complete_cycles(ca, *channel_span(channel))
    cycles = np.asarray(cycles, dtype=np.int64)
    if cycles.size == 0:
        raise SignalError(
            f"channel {channel.name!r} ({channel.t0:.6g}-{channel.t_end:.6g} s) covers no complete engine cycle; "
            "record at least one full cycle (720 deg)"
        )
    method = _resolve_method(channel, ca, cycles, grid, method)
    # cycles in groups of about a block of samples: memory is the grid plus a block
    values = np.empty((cycles.size, grid.size))
    group = _cycles_per_block(channel, ca, block)
    for g in range(0, cycles.size, group):
        values[g : g + group] = _grid_values(channel, ca, cycles[g : g + group], grid, step_deg, method)
    return AngleGrid(grid, values, cycles, channel.name, channel.unit, method)


def _peaks(
    pressure: Channel, ca: CrankAngle, cycles: np.ndarray, window: tuple[float, float], block: int
) -> tuple[np.ndarray, np.ndarray]:
    """Sample index and value of the highest pressure of each cycle within
    ``window`` (deg from the cycle's start), reading cycles a block at a time."""
    n = pressure.n
    lo = ca.time(720.0 * cycles + window[0])
    hi = ca.time(720.0 * cycles + window[1])
    i0 = np.clip(np.ceil((lo - pressure.t0) * pressure.fs - 1e-9).astype(np.int64), 0, n - 1)
    i1 = np.maximum(np.clip(np.ceil((hi - pressure.t0) * pressure.fs - 1e-9).astype(np.int64), 1, n), i0 + 1)
    group = _cycles_per_block(pressure, ca, block)
    peak_i = np.empty(cycles.size, dtype=np.int64)
    peak_p = np.empty(cycles.size)
    for g in range(0, cycles.size, group):
        a, b = int(i0[g : g + group].min()), int(i1[g : g + group].max())
        x = pressure.read(a, b)
        for k in range(g, min(g + group, cycles.size)):
            peak_i[k] = i0[k] + int(np.argmax(x[i0[k] - a : i1[k] - a]))
            peak_p[k] = x[peak_i[k] - a]
    return peak_i, peak_p


def _angle_grid(step_deg: float) -> np.ndarray:
    n_ang = 720.0 / step_deg if step_deg > 0 else 0.0
    if not (step_deg > 0 and abs(n_ang - round(n_ang)) < 1e-9):
        raise SignalError(f"crank-angle step {step_deg!r} deg: expected a positive divisor of 720")
    return np.arange(int(round(n_ang))) * step_deg


def _cycles_per_block(channel: Channel, ca: CrankAngle, block: int) -> int:
    """Cycles that hold about ``block`` samples of ``channel`` at the mean speed."""
    return max(1, int(block // max(channel.fs * 120.0 / max(ca.mean_rpm, 1e-9), 1.0)))


def _resolve_method(channel: Channel, ca: CrankAngle, cycles: np.ndarray, grid: np.ndarray, method: str) -> str:
    """``"auto"`` made ``"mean"`` or ``"interp"`` (module notes) for the grid of ``cycles``:
    ``"mean"`` when a step holds at least two samples at the highest speed at a grid angle."""
    if method != "auto":
        return method
    step = grid[1] - grid[0] if grid.size > 1 else 720.0

    def too_fast(rpm: np.ndarray) -> bool:
        return bool(channel.fs * step / (6.0 * np.max(rpm)) < 2.0)

    # The speed is interpolated linearly between its knots, so no grid angle is
    # faster than the fastest knot within the grid's span (or its ends); only
    # when that one is too fast are grid angles looked at: those next to it, then all.
    t_lo, t_hi = ca.time(np.array([720.0 * cycles[0] + grid[0], 720.0 * cycles[-1] + grid[-1]]))
    kt = ca.speed_time_s
    cand_t = np.concatenate(([t_lo, t_hi], kt[(kt > t_lo) & (kt < t_hi)]))
    cand = ca.speed_rpm(cand_t)
    if not too_fast(cand * (1.0 + 1e-9)):  # (the margin covers the interpolation's round-off)
        return "mean"
    a_star = float(ca.angle(cand_t[int(np.argmax(cand))]))
    c_star = np.floor(a_star / 720.0)
    j = np.floor((a_star - 720.0 * c_star) / step).astype(np.int64) + np.arange(-1, 3)
    c = c_star + np.floor_divide(j, grid.size)
    j = np.mod(j, grid.size)
    ok = np.isin(c, cycles)
    if ok.any() and too_fast(ca.speed_rpm(ca.time(720.0 * c[ok] + grid[j[ok]]))):
        return "interp"
    for a in range(0, cycles.size, 64):
        if too_fast(ca.speed_rpm(ca.time((720.0 * cycles[a : a + 64, None] + grid[None, :]).ravel()))):
            return "interp"
    return "mean"


def _grid_values(
    channel: Channel, ca: CrankAngle, cycles: np.ndarray, grid: np.ndarray, step_deg: float, method: str
) -> np.ndarray:
    """Rows of :func:`to_angle_grid` for ``cycles``, reading only their samples."""
    angles = 720.0 * cycles[:, None] + grid[None, :]
    if method == "interp":
        return _interp_at_times(channel, ca.time(angles.ravel())).reshape(angles.shape)
    # the samples of these cycles plus a step
    t_lo, t_hi = ca.time(np.array([720.0 * cycles[0] - step_deg, 720.0 * (cycles[-1] + 1) + step_deg]))
    i0 = max(int(np.floor((t_lo - channel.t0) * channel.fs)), 0)
    i1 = min(int(np.ceil((t_hi - channel.t0) * channel.fs)) + 1, channel.n)
    seg = channel.read(i0, i1)
    th = ca.channel_angle(channel, i0, i1)
    half = 0.5 * step_deg
    lo = _integral_at(th, seg, angles.ravel() - half)
    hi = _integral_at(th, seg, angles.ravel() + half)
    return ((hi - lo) / step_deg).reshape(angles.shape)


def _integral_at(th: np.ndarray, x: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Integral over angle of the linearly interpolated samples from th[0] to a (exact)."""
    cum = np.concatenate(([0.0], np.cumsum(0.5 * (x[1:] + x[:-1]) * np.diff(th))))
    i = np.clip(np.searchsorted(th, a, side="right") - 1, 0, th.size - 2)
    d = th[i + 1] - th[i]
    u = a - th[i]
    return cum[i] + x[i] * u + 0.5 * (x[i + 1] - x[i]) / d * u * u


def _interp_at_times(channel: Channel, t: np.ndarray) -> np.ndarray:
    """The channel linearly interpolated at times ``t``, reading only the samples around them."""
    u = (np.asarray(t, dtype=np.float64) - channel.t0) * channel.fs
    n = channel.n
    if n < 2:
        return np.full(u.shape, channel.read(0, 1)[0] if n else np.nan)
    i = np.clip(np.floor(u).astype(np.int64), 0, n - 2)
    w = np.clip(u - i, 0.0, 1.0)
    a = int(i.min()) if i.size else 0
    x = channel.read(a, (int(i.max()) if i.size else a) + 2)
    return x[i - a] * (1.0 - w) + x[i - a + 1] * w


#: Crank angles (deg from firing TDC) within which a cycle's peak pressure is
#: sought: compression and power strokes, so that the peak of a cycle cannot
#: be the rising compression of the next one (a motored or late-burning
#: cycle peaks within a few degrees of TDC, on either side).
PEAK_WINDOW_DEG = (-180.0, 180.0)


def cycle_table(
    ca: CrankAngle,
    pressure: Channel | None = None,
    geometry: Geometry | None = None,
    *,
    step_deg: float = 0.5,
    block: int = BLOCK,
    firing_tdc: bool = True,
) -> pd.DataFrame:
    """The per-cycle table (columns :data:`CYCLE_COLUMNS`) of the complete cycles.

    Peak pressure and its angle come from the samples themselves, within
    :data:`PEAK_WINDOW_DEG` of the cycle's firing TDC (``peak_pressure_deg``
    is then in [-180, 180), e.g. -1 for a motored cycle, 15 for a fired one);
    with ``firing_tdc=False`` (angle 0 is not firing TDC) over the whole
    cycle, in [0, 720).  IMEP (gross and net,
    :func:`slapsig.crank.indicating.imep`) comes from the pressure on a
    ``step_deg`` grid.  Pressure columns are NaN without a pressure channel
    (or outside its span), IMEP without a geometry.  The pressure is read
    and resampled cycles at a time (about ``block`` samples), so memory
    does not grow with the record.
    """
    from slapsig.crank.indicating import geometry_kwargs, imep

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
    window = PEAK_WINDOW_DEG if firing_tdc else (0.0, 720.0)
    peak_i, peak_p = _peaks(pressure, ca, pc, window, block)
    table.loc[rows, "peak_pressure_pa"] = peak_p
    table.loc[rows, "peak_pressure_deg"] = ca.angle(pressure.t0 + peak_i / pressure.fs) - 720.0 * pc
    if geometry is not None:
        # IMEP group by group on the grid of one method for all cycles
        kw = geometry_kwargs(geometry)
        method = _resolve_method(pressure, ca, pc, _angle_grid(step_deg), "auto")
        group = _cycles_per_block(pressure, ca, block)
        for g in range(0, pc.size, group):
            grid = to_angle_grid(pressure, ca, step_deg, cycles=pc[g : g + group], method=method, block=block)
            res = imep(grid.crank_deg, grid.values, **kw)
            table.loc[rows[g : g + group], "imep_gross_pa"] = res.gross_pa
            table.loc[rows[g : g + group], "imep_net_pa"] = res.net_pa
    return table
