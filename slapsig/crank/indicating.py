"""Indicating analysis of the cylinder pressure: volume, pegging, gas force,
IMEP and its COV, and firing TDC from a polytropic fit (:func:`estimate_tdc`).

Plain functions on arrays with the cranktrain geometry as keyword arguments
(``bore, stroke, conrod_length, compression_ratio, pin_offset,
crank_offset`` in m / -), plus ``*_for(geometry, ...)`` wrappers that take a
:class:`model.spec.Geometry`.  Crank angles in degrees, 0 = firing TDC, a
cycle spans [0, 720); pressures in Pa.  Arrays of pressure may hold one
cycle ``(n_angles,)`` or many ``(n_cycles, n_angles)`` on the same angles.

Pegging (piezoelectric transducers measure pressure changes only; the
offset of each cycle must be fixed):

- :func:`peg_intake` -- to a known intake pressure near intake BDC (540 deg);
- :func:`peg_absolute` -- to an absolute (piezo-resistive) transducer at a
  reference angle; seed 003 section 5 relates it to the cylinder pressure at
  10 deg after BDC at the start of compression (550 deg) and applies the
  difference to the whole cycle;
- :func:`peg_polytropic` -- so that the compression follows
  ``(p + a) V^n = const`` with a given exponent n (two-point when the
  window holds two angles; least squares over the window otherwise).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from model import cylinder_pressure as _model_pressure
from model.quasistatic import gas_force as _model_gas_force
from model.spec import Geometry
from slapsig.errors import SignalError
from slapsig.io.recording import Channel

__all__ = [
    "Pegged",
    "Pegging",
    "Imep",
    "PolytropicFit",
    "cylinder_volume",
    "cylinder_volume_for",
    "gas_force",
    "gas_force_for",
    "imep",
    "imep_for",
    "cov",
    "peg_intake",
    "peg_absolute",
    "peg_polytropic",
    "peg_polytropic_for",
    "fit_polytropic",
    "fit_polytropic_for",
    "geometry_kwargs",
    "TdcEstimate",
    "estimate_tdc",
]

#: Default windows (crank deg) of the polytropic fits: compression after
#: IVC and before any spark, expansion after combustion and before EVO.
COMPRESSION_WINDOW = (600.0, 685.0)
EXPANSION_WINDOW = (70.0, 120.0)


@dataclass(frozen=True)
class Pegged:
    """Pegged pressure.

    Attributes
    ----------
    pressure : ndarray
        Absolute pressure in Pa, the input's shape.
    offset_pa : ndarray
        Offset added to each cycle (shape ``pressure.shape[:-1]``).
    method : str
        ``"intake"``, ``"absolute"`` or ``"polytropic"``.
    """

    pressure: np.ndarray
    offset_pa: np.ndarray
    method: str


@dataclass(frozen=True, eq=False)
class Pegging:
    """How a recording's cylinder pressure was pegged (:func:`slapsig.crank.pegging.peg_pressure`).

    Attributes
    ----------
    method : str
        ``"none"``, ``"intake"``, ``"absolute"`` or ``"polytropic"``.
    offset_pa : ndarray
        Offset added to each pegged cycle (zeros for ``"none"``).
    cycles : ndarray of int
        The cycles pegged (or checked).
    intake_level_pa : float
        Mean pressure within 5 deg of intake BDC, after pegging.
    unpegged : bool
        Whether the pressure looks unpegged: not pegged, and its intake level
        is not that of an absolute pressure.
    channel : Channel
        The pegged pressure channel (the channel itself for ``"none"``).
    note : str
        What was assumed, if anything.
    """

    method: str
    offset_pa: np.ndarray
    cycles: np.ndarray
    intake_level_pa: float
    unpegged: bool
    channel: Channel
    note: str = ""


@dataclass(frozen=True)
class Imep:
    """Indicated mean effective pressures in Pa (per cycle where the input had cycles).

    gross_pa : compression + power strokes (540-720 and 0-180 deg)
    net_pa : the whole cycle
    pumping_pa : net - gross (negative for a pumping loss)
    """

    gross_pa: np.ndarray
    net_pa: np.ndarray
    pumping_pa: np.ndarray


@dataclass(frozen=True)
class PolytropicFit:
    """Fit of ``p = -offset + K_i V(theta - shift)^-n_i`` over one or more windows.

    Attributes
    ----------
    offset_pa : ndarray
        Pressure to add to the measured trace to make it absolute (per cycle).
    k : ndarray
        ``K_i`` per cycle and window, shape ``(..., n_windows)``.
    n : ndarray
        Polytropic exponents ``n_i``, shape ``(..., n_windows)``.
    tdc_shift_deg : ndarray
        Angle of the true TDC on the given crank-angle axis (0 when not fitted).
    tdc_shift_sd_deg : ndarray
        Its standard error from the fit's curvature (residual variance times
        the inverse Gauss-Newton Hessian); NaN when not fitted.
    rms_pa : ndarray
        RMS residual.
    windows : tuple
        The crank-angle windows used.
    """

    offset_pa: np.ndarray
    k: np.ndarray
    n: np.ndarray
    tdc_shift_deg: np.ndarray
    tdc_shift_sd_deg: np.ndarray
    rms_pa: np.ndarray
    windows: tuple[tuple[float, float], ...]


def geometry_kwargs(geometry: Geometry) -> dict[str, float]:
    """The geometry keyword arguments of this module's functions from a Geometry."""
    return {
        "bore": geometry.bore,
        "stroke": geometry.stroke,
        "conrod_length": geometry.conrod_length,
        "compression_ratio": geometry.compression_ratio,
        "pin_offset": geometry.pin_offset,
        "crank_offset": geometry.crank_offset,
    }


def _geometry(
    bore: float, stroke: float, conrod_length: float, compression_ratio: float, pin_offset: float, crank_offset: float
) -> Geometry:
    if not (bore > 0 and stroke > 0 and conrod_length > 0 and compression_ratio > 1):
        raise SignalError(
            f"geometry bore={bore!r} m, stroke={stroke!r} m, conrod_length={conrod_length!r} m, "
            f"compression_ratio={compression_ratio!r}: expected positive lengths and a compression ratio > 1"
        )
    return Geometry(
        bore=bore,
        stroke=stroke,
        conrod_length=conrod_length,
        compression_ratio=compression_ratio,
        pin_offset=pin_offset,
        crank_offset=crank_offset,
    )


# ---------------------------------------------------------------------------
# volume and gas force
# ---------------------------------------------------------------------------
def cylinder_volume(
    crank_deg: np.ndarray | float,
    *,
    bore: float,
    stroke: float,
    conrod_length: float,
    compression_ratio: float,
    pin_offset: float = 0.0,
    crank_offset: float = 0.0,
) -> np.ndarray:
    """Cylinder volume in m^3 at the crank angles: ``V = V_c + A x(theta)``.

    ``x`` is the piston displacement from its top position, ``A`` the bore
    area and ``V_c = V_d / (CR - 1)`` the clearance volume (the model's
    :func:`model.cylinder_pressure.cylinder_volume`, the one implementation).
    """
    g = _geometry(bore, stroke, conrod_length, compression_ratio, pin_offset, crank_offset)
    return _model_pressure.cylinder_volume(g, crank_deg)


def cylinder_volume_for(geometry: Geometry, crank_deg: np.ndarray | float) -> np.ndarray:
    """:func:`cylinder_volume` for a :class:`~model.spec.Geometry`."""
    return cylinder_volume(crank_deg, **geometry_kwargs(geometry))


def gas_force(pressure: np.ndarray, *, bore: float, crankcase_pressure: float = 101325.0) -> np.ndarray:
    """Axial gas force on the piston crown in N: ``(p - p_crankcase) pi bore^2 / 4``
    (seed 003 section 5: net cylinder pressure times the bore area; the
    crankcase of its engine is open to the atmosphere)."""
    if not bore > 0:
        raise SignalError(f"bore {bore!r} m: expected a positive length")
    return (np.asarray(pressure, dtype=np.float64) - crankcase_pressure) * (np.pi * bore**2 / 4.0)


def gas_force_for(geometry: Geometry, pressure: np.ndarray, crankcase_pressure: float = 101325.0) -> np.ndarray:
    """:func:`gas_force` for a :class:`~model.spec.Geometry` (the model's
    :func:`model.quasistatic.gas_force`)."""
    return _model_gas_force(pressure, geometry, crankcase_pressure)


# ---------------------------------------------------------------------------
# IMEP
# ---------------------------------------------------------------------------
def _cycle_axis(crank_deg: np.ndarray, pressure: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    th = np.asarray(crank_deg, dtype=np.float64)
    p = np.asarray(pressure, dtype=np.float64)
    if th.ndim != 1 or p.shape[-1:] != th.shape:
        raise SignalError(f"pressure of shape {p.shape} does not match {th.size} crank angles on its last axis")
    if th.size < 8 or np.any(np.diff(th) <= 0) or th[0] < 0 or th[-1] >= 720.0:
        raise SignalError(
            "crank angles must increase strictly within one cycle [0, 720) deg with at least 8 of them "
            f"(got {th.size} from {th[0] if th.size else float('nan'):g} to {th[-1] if th.size else float('nan'):g})"
        )
    return th, p


def imep(
    crank_deg: np.ndarray,
    pressure: np.ndarray,
    *,
    bore: float,
    stroke: float,
    conrod_length: float,
    compression_ratio: float,
    pin_offset: float = 0.0,
    crank_offset: float = 0.0,
) -> Imep:
    """Gross and net IMEP from ``W = integral of p dV`` divided by the swept volume.

    The integration is the model's (:func:`model.cylinder_pressure.imep`, the one
    implementation): the trapezoid rule in V (exact for a constant p, so a
    pegging offset cancels over a closed path), error of order (step)^2.

    Parameters
    ----------
    crank_deg : ndarray, shape (n_angles,)
        Uniform crank angles over [0, 720) (e.g. from
        :func:`slapsig.crank.angle.to_angle_grid`).
    pressure : ndarray, shape (n_angles,) or (n_cycles, n_angles)
        Pressure in Pa.

    Returns
    -------
    Imep
        Net over the whole cycle, gross over 540-900 deg (compression and
        power strokes), pumping = net - gross.
    """
    th, p = _cycle_axis(crank_deg, pressure)
    step = np.diff(th)
    if not np.allclose(step, step[0], rtol=1e-6) or abs(th[-1] + step[0] - th[0] - 720.0) > 1e-6:
        raise SignalError(
            f"IMEP needs a uniform crank-angle grid over the whole cycle [0, 720); got {th[0]:g}..{th[-1]:g} deg"
        )
    g = _geometry(bore, stroke, conrod_length, compression_ratio, pin_offset, crank_offset)
    net = np.asarray(_model_pressure.imep(th, p, g, kind="net"))
    gross = np.asarray(_model_pressure.imep(th, p, g, kind="gross"))
    return Imep(gross_pa=gross, net_pa=net, pumping_pa=net - gross)


def imep_for(geometry: Geometry, crank_deg: np.ndarray, pressure: np.ndarray) -> Imep:
    """:func:`imep` for a :class:`~model.spec.Geometry`."""
    return imep(crank_deg, pressure, **geometry_kwargs(geometry))


def cov(values: Sequence[float] | np.ndarray) -> float:
    """Coefficient of variation ``std(ddof=1) / |mean|`` (a fraction; x100 for %).

    NaN with fewer than two finite values or a zero mean.
    """
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size < 2 or np.mean(v) == 0:
        return float("nan")
    return float(np.std(v, ddof=1) / abs(np.mean(v)))


# ---------------------------------------------------------------------------
# pegging
# ---------------------------------------------------------------------------
def _window(th: np.ndarray, lo: float, hi: float, what: str) -> np.ndarray:
    lo, hi = lo % 720.0, hi % 720.0
    m = (th >= lo) & (th <= hi) if lo <= hi else (th >= lo) | (th <= hi)
    if not m.any():
        raise SignalError(
            f"no crank angle within the {what} window {lo:g}-{hi:g} deg; use a finer grid or a wider window"
        )
    return m


def peg_intake(
    crank_deg: np.ndarray,
    pressure: np.ndarray,
    intake_pressure: float,
    *,
    ref_deg: float = 540.0,
    window_deg: float = 10.0,
) -> Pegged:
    """Peg each cycle so that its mean pressure within ``ref_deg +- window_deg/2``
    (intake BDC by default) equals ``intake_pressure`` (Pa, e.g. the manifold pressure)."""
    th, p = _cycle_axis(crank_deg, pressure)
    m = _window(th, ref_deg - window_deg / 2, ref_deg + window_deg / 2, "pegging")
    off = intake_pressure - p[..., m].mean(axis=-1)
    return Pegged(p + off[..., None], np.asarray(off), "intake")


def peg_absolute(
    crank_deg: np.ndarray,
    pressure: np.ndarray,
    absolute: np.ndarray,
    *,
    ref_deg: float = 550.0,
    window_deg: float = 2.0,
) -> Pegged:
    """Peg to an absolute transducer: the offset of each cycle is the mean of
    ``absolute - pressure`` within ``ref_deg +- window_deg/2`` (seed 003 section 5:
    10 deg after BDC at the start of compression, where the cylinder pressure
    changes least), applied to the whole cycle.  ``absolute`` has the shape of
    ``pressure`` (same angles)."""
    th, p = _cycle_axis(crank_deg, pressure)
    a = np.asarray(absolute, dtype=np.float64)
    if a.shape != p.shape:
        raise SignalError(f"absolute pressure of shape {a.shape} does not match the pressure's {p.shape}")
    m = _window(th, ref_deg - window_deg / 2, ref_deg + window_deg / 2, "pegging")
    off = (a[..., m] - p[..., m]).mean(axis=-1)
    return Pegged(p + off[..., None], np.asarray(off), "absolute")


def peg_polytropic(
    crank_deg: np.ndarray,
    pressure: np.ndarray,
    *,
    bore: float,
    stroke: float,
    conrod_length: float,
    compression_ratio: float,
    pin_offset: float = 0.0,
    crank_offset: float = 0.0,
    n: float | None = 1.32,
    window: tuple[float, float] = (590.0, 660.0),
) -> Pegged:
    """Peg so that the compression in ``window`` is polytropic: ``(p + a) V^n = K``.

    With a given exponent ``n`` this is linear least squares for ``a`` and
    ``K`` (the classic two-point method when the window holds two angles);
    ``n=None`` fits ``n`` too (three-parameter pegging, which needs low noise).
    """
    geo = {
        "bore": bore,
        "stroke": stroke,
        "conrod_length": conrod_length,
        "compression_ratio": compression_ratio,
        "pin_offset": pin_offset,
        "crank_offset": crank_offset,
    }
    fit = fit_polytropic(crank_deg, pressure, windows=(window,), n=n, fit_tdc=False, **geo)
    p = np.asarray(pressure, dtype=np.float64)
    return Pegged(p + fit.offset_pa[..., None], fit.offset_pa, "polytropic")


def peg_polytropic_for(geometry: Geometry, crank_deg: np.ndarray, pressure: np.ndarray, **kw) -> Pegged:
    """:func:`peg_polytropic` for a :class:`~model.spec.Geometry`."""
    return peg_polytropic(crank_deg, pressure, **geometry_kwargs(geometry), **kw)


# ---------------------------------------------------------------------------
# polytropic fit (pegging and TDC estimation)
# ---------------------------------------------------------------------------
def fit_polytropic(
    crank_deg: np.ndarray,
    pressure: np.ndarray,
    *,
    bore: float,
    stroke: float,
    conrod_length: float,
    compression_ratio: float,
    pin_offset: float = 0.0,
    crank_offset: float = 0.0,
    windows: Sequence[tuple[float, float]] = (COMPRESSION_WINDOW, EXPANSION_WINDOW),
    n: float | None = None,
    fit_tdc: bool = True,
    max_shift_deg: float = 25.0,
    start: tuple[float, Sequence[float]] | None = None,
) -> PolytropicFit:
    """Fit ``p(theta) = -a + K_i V(theta - s)^(-n_i)`` in each window ``i``.

    One offset ``a`` (the transducer's) is shared by all windows; each
    window has its own ``K_i`` and exponent ``n_i`` (or the fixed ``n``).
    With ``fit_tdc`` the TDC shift ``s`` is fitted too: the crank-angle
    axis's true TDC lies at ``s``.  A compression window before combustion
    and an expansion window after it shift the volume curve in opposite
    senses, which separates ``s`` from the exponents (the polytropic
    "loss-angle" method of TDC determination).  ``a`` and ``K_i`` enter
    linearly and are solved for exactly inside the nonlinear least squares
    over ``(s, n_i)`` (variable projection).

    Parameters
    ----------
    crank_deg : ndarray, shape (n_angles,)
        Crank angles in [0, 720).
    pressure : ndarray, shape (..., n_angles)
    windows : sequence of (start, end)
        Crank-angle windows in degrees (wrapping through 720 allowed).
    n : float, optional
        Fixed polytropic exponent; fitted per window when None.
    fit_tdc : bool
        Fit the TDC shift.
    max_shift_deg : float
        Bound of the shift.
    start : (shift, exponents), optional
        Starting point of the nonlinear fit (default 0 deg and 1.3).

    Returns
    -------
    PolytropicFit
    """
    g = _geometry(bore, stroke, conrod_length, compression_ratio, pin_offset, crank_offset)
    th, p = _cycle_axis(crank_deg, pressure)
    windows = tuple((float(a), float(b)) for a, b in windows)
    masks = [_window(th, a, b, "polytropic-fit") for a, b in windows]
    sel = [np.flatnonzero(m) for m in masks]
    fits = [_fit_one(row, g, th, sel, n, fit_tdc, max_shift_deg, start) for row in p.reshape(-1, th.size)]
    shape = p.shape[:-1]
    nw = len(windows)
    return PolytropicFit(
        offset_pa=np.asarray([f[0] for f in fits]).reshape(shape),
        k=np.asarray([f[1] for f in fits]).reshape(shape + (nw,)),
        n=np.asarray([f[2] for f in fits]).reshape(shape + (nw,)),
        tdc_shift_deg=np.asarray([f[3] for f in fits]).reshape(shape),
        tdc_shift_sd_deg=np.asarray([f[4] for f in fits]).reshape(shape),
        rms_pa=np.asarray([f[5] for f in fits]).reshape(shape),
        windows=windows,
    )


def _fit_one(
    row: np.ndarray,
    g: Geometry,
    th: np.ndarray,
    sel: list[np.ndarray],
    n: float | None,
    fit_tdc: bool,
    max_shift_deg: float,
    start: tuple[float, Sequence[float]] | None,
) -> tuple[float, np.ndarray, np.ndarray, float, float, float]:
    """The fit of one cycle (:func:`fit_polytropic`): offset, K_i, n_i, shift, its sd and the rms residual."""
    nw = len(sel)
    ang = [th[s] for s in sel]
    y = np.concatenate([row[s] for s in sel])
    nvar = nw if n is None else 0

    def design(x: np.ndarray) -> np.ndarray:
        shift = x[0] if fit_tdc else 0.0
        exps = x[1 if fit_tdc else 0 :] if n is None else np.full(nw, n)
        cols = [np.ones(y.size)]
        at = 0
        for i, a_ in enumerate(ang):
            col = np.zeros(y.size)
            col[at : at + a_.size] = _model_pressure.cylinder_volume(g, a_ - shift) ** (-exps[i])
            cols.append(col)
            at += a_.size
        return np.column_stack(cols)

    def solve(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # a and K_i enter linearly: solved exactly for each (shift, n_i) (variable projection)
        m = design(x)
        scale = np.abs(m).max(axis=0)
        c, *_ = np.linalg.lstsq(m / scale, y, rcond=None)
        c = c / scale
        return c, m @ c - y

    s0, n0 = (0.0, [1.3] * nw) if start is None else (float(start[0]), list(start[1]))
    x0 = ([min(max(s0, -max_shift_deg), max_shift_deg)] if fit_tdc else []) + [min(max(v, 1.0), 1.8) for v in n0][:nvar]
    sd = float("nan")
    if x0:
        lo = ([-max_shift_deg] if fit_tdc else []) + [1.0] * nvar
        hi = ([max_shift_deg] if fit_tdc else []) + [1.8] * nvar
        sol = least_squares(lambda x: solve(x)[1], x0, bounds=(lo, hi), x_scale=[1.0] * fit_tdc + [0.05] * nvar)
        x = sol.x
        if fit_tdc:
            dof = max(y.size - len(x) - nw - 1, 1)
            s2 = float(np.sum(sol.fun**2)) / dof
            try:
                sd = float(np.sqrt(np.linalg.inv(sol.jac.T @ sol.jac)[0, 0] * s2))
            except np.linalg.LinAlgError:
                sd = float("inf")
    else:
        x = np.empty(0)
    c, res = solve(x)
    exps = (x[1:] if fit_tdc else x) if n is None else np.full(nw, n)
    return -c[0], c[1:], exps, (x[0] if fit_tdc else 0.0), sd, float(np.sqrt(np.mean(res**2)))


def fit_polytropic_for(geometry: Geometry, crank_deg: np.ndarray, pressure: np.ndarray, **kw) -> PolytropicFit:
    """:func:`fit_polytropic` for a :class:`~model.spec.Geometry`."""
    return fit_polytropic(crank_deg, pressure, **geometry_kwargs(geometry), **kw)


@dataclass(frozen=True)
class TdcEstimate:
    """Firing TDC estimated from the cylinder pressure.

    Attributes
    ----------
    shift_deg : float
        Position of firing TDC on the crank-angle axis the pressure was
        given on (the estimate).
    uncertainty_deg : float
        About 95 % uncertainty (2 standard errors).
    per_cycle_deg : ndarray
        Estimates of the cycles fitted one by one (for the scatter).
    used : ndarray of bool
        Which of those entered the scatter (outliers are left out).
    exponents : tuple of float
        Mean fitted polytropic exponents per window.
    windows : tuple
        The crank-angle windows of the fit (relative to the estimated TDC).
    method : str
        Description for reports.
    """

    shift_deg: float
    uncertainty_deg: float
    per_cycle_deg: np.ndarray
    used: np.ndarray
    exponents: tuple[float, ...]
    windows: tuple[tuple[float, float], ...]
    method: str = "polytropic fit of compression and expansion with the TDC shift free"


def estimate_tdc(
    crank_deg: np.ndarray,
    pressure: np.ndarray,
    geometry: Geometry,
    *,
    windows: tuple[tuple[float, float], ...] = (COMPRESSION_WINDOW, EXPANSION_WINDOW),
    iterations: int = 4,
    max_scatter_cycles: int = 30,
    starts_deg: tuple[float, ...] = (0.0, -8.0, 8.0, -16.0, 16.0),
) -> TdcEstimate:
    """Estimate firing TDC on a crank-angle grid from cycles of pressure.

    The estimate is the fit of the ensemble-mean cycle (its windows re-centred
    on the estimate until it moves less than 0.01 deg).  The windows end a
    few degrees before exhaust-valve opening and combustion, so a provisional
    TDC that is several degrees off puts blow-down or heat release into them
    and the fit into a false minimum: the fit therefore starts from
    provisional shifts across ``starts_deg`` and keeps the one whose
    re-centred windows are the most polytropic (smallest residual).  Up to
    ``max_scatter_cycles`` cycles, spread evenly, are fitted one by one for
    the scatter.  The uncertainty is twice the larger of the standard error
    ``std(per-cycle) / sqrt(n_cycles)`` and the mean fit's curvature error.

    Parameters
    ----------
    crank_deg : ndarray, shape (n_angles,)
        Provisional crank angles within [0, 720) (TDC within +-25 deg of 0).
    pressure : ndarray, shape (n_cycles, n_angles) or (n_angles,)
        Cylinder pressure (pegging not needed: the fit has an offset).
    geometry : Geometry
    windows : tuple
        Compression and expansion windows relative to TDC.
    iterations : int
        Re-centre the windows on the estimate this many times at most.
    max_scatter_cycles : int
        Cycles fitted one by one.
    starts_deg : tuple of float
        Provisional TDC shifts the fit starts from.

    Returns
    -------
    TdcEstimate

    Raises
    ------
    SignalError
        If the fit runs to its bounds (no compression/expansion found).
    """
    p = np.atleast_2d(np.asarray(pressure, dtype=np.float64))
    mean = p.mean(axis=0)

    def converge(s: float) -> tuple[float, tuple[tuple[float, float], ...], PolytropicFit, tuple]:
        """Fit from provisional shift ``s``, re-centring the windows on the estimate."""
        start = (s, [1.3] * len(windows))
        for _ in range(max(iterations, 1)):
            win = tuple((a + s, b + s) for a, b in windows)
            fit = fit_polytropic_for(geometry, crank_deg, mean, windows=win, fit_tdc=True, start=start)
            new = float(fit.tdc_shift_deg)
            start = (new, np.ravel(fit.n))
            done = abs(new - s) < 0.01
            s = new
            if done:
                break
        return s, win, fit, start

    s, win, fit, start = min((converge(float(s0)) for s0 in starts_deg), key=lambda r: float(r[2].rms_pa))
    comp = (crank_deg >= win[0][0]) & (crank_deg <= win[0][1])
    rise = float(mean[comp][-1] - mean[comp][0]) if comp.sum() >= 2 else 0.0
    if not rise > 10.0 * float(fit.rms_pa):
        raise SignalError(
            f"firing TDC could not be estimated: the pressure rises by {rise:.4g} Pa over the compression window "
            f"{win[0][0]:.0f}-{win[0][1]:.0f} deg, no clear compression against the fit residual "
            f"{float(fit.rms_pa):.3g} Pa; give tdc_offset_deg in the channel map"
        )
    exps = np.ravel(fit.n)
    if np.any((exps < 1.01) | (exps > 1.79)):
        raise SignalError(
            f"firing TDC could not be estimated: polytropic exponents {', '.join(f'{v:.3f}' for v in exps)} at the "
            "fit's bounds (1.0-1.8), not a compression and expansion; give tdc_offset_deg in the channel map"
        )
    if abs(s) > 24.0:
        raise SignalError(
            f"firing TDC could not be estimated from the pressure: the polytropic fit ran to its bound ({s:+.1f} deg); "
            "is the channel a cylinder pressure of a 4-stroke engine? give tdc_offset_deg in the channel map"
        )
    n = p.shape[0]
    pick = np.unique(np.linspace(0, n - 1, min(n, max_scatter_cycles)).round().astype(np.int64))
    per = fit_polytropic_for(geometry, crank_deg, p[pick], windows=win, fit_tdc=True, start=start).tdc_shift_deg
    med = float(np.median(per))
    mad = 1.4826 * float(np.median(np.abs(per - med)))
    used = np.abs(per - med) <= max(5.0 * mad, 0.5)
    scatter = float(np.std(per[used], ddof=1) / np.sqrt(n)) if used.sum() >= 3 else 0.0
    curv = float(fit.tdc_shift_sd_deg)
    return TdcEstimate(
        shift_deg=s,
        uncertainty_deg=2.0 * max(curv, scatter),
        per_cycle_deg=per,
        used=used,
        exponents=tuple(float(v) for v in np.ravel(fit.n)),
        windows=tuple(windows),
    )
