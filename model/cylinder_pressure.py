"""Cylinder-pressure traces for the model: measured (one or several cycles,
optionally with a per-angle speed) or synthetic.

The synthetic trace is a single-zone closed cycle from IVC to EVO with a
constant polytropic exponent n for compression, expansion and the apparent
heat release (first law, no wall heat transfer):

    dp/dtheta = (n - 1)/V dQ/dtheta - n p/V dV/dtheta
    => p V^n = p_ivc V_ivc^n + (n - 1) int V^(n-1) dQ

with a Wiebe burn fraction x_b = 1 - exp(-a y^(m+1)), y = (theta - theta_s)/dtheta
and Q = Q_total x_b; an exponential blowdown from EVO to the exhaust
pressure, the exhaust pressure until IVO, a linear blend over the valve
overlap, and the intake pressure until IVC.  The trace is linear in
Q_total, ``p = p_base + Q_total p_unit``, so scaling to an IMEP is exact and
scaling to a peak pressure is the closed form
``Q = min_i (p_peak - p_base_i) / p_unit_i``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from model.errors import ModelInputError
from model.kinematics import slider_crank
from model.spec import EngineSpec, Geometry

__all__ = [
    "PressureTrace",
    "synthetic_pressure",
    "load_pressure",
    "cylinder_volume",
    "imep",
    "imep_from_torque",
    "friction_mep",
]

_CYCLE = 720.0


@dataclass(frozen=True)
class PressureTrace:
    """Cylinder pressure against crank angle, one row per cycle.

    Parameters
    ----------
    crank_deg : ndarray (n_angles,)
        Uniform grid in [0, 720) covering the cycle (0 = firing TDC).
    pressure : ndarray (n_cycles, n_angles)
        Absolute pressure, Pa (a 1-D array is one cycle).
    speed_rpm : ndarray (n_cycles, n_angles), optional
        Measured crank speed per angle.
    source : str
        What the trace is (file name, "synthetic: ...").
    """

    crank_deg: np.ndarray
    pressure: np.ndarray
    speed_rpm: np.ndarray | None = None
    source: str = ""
    meta: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        th = np.array(self.crank_deg, dtype=float)
        p = np.array(self.pressure, dtype=float)
        if p.ndim == 1:
            p = p[None, :]
        where = self.source or "pressure trace"
        if th.ndim != 1 or th.size < 8:
            raise ModelInputError(f"{where}: crank_deg must be 1-D with at least 8 angles per cycle")
        if p.ndim != 2 or p.shape[1] != th.size or p.shape[0] < 1:
            raise ModelInputError(
                f"{where}: pressure has shape {p.shape}; expected (n_cycles, {th.size}) to match crank_deg"
            )
        step = np.diff(th)
        if np.any(step <= 0) or not np.allclose(step, step[0], rtol=1e-6, atol=1e-9):
            raise ModelInputError(f"{where}: crank_deg must be uniform and increasing")
        if th[0] < 0 or th[-1] >= _CYCLE or abs(th[-1] + step[0] - th[0] - _CYCLE) > 1e-6 * _CYCLE:
            raise ModelInputError(
                f"{where}: crank_deg spans {th[0]:g}..{th[-1]:g} deg; expected one full cycle in [0, 720)"
            )
        if not np.all(np.isfinite(p)) or np.any(p <= 0):
            raise ModelInputError(
                f"{where}: pressures must be finite and > 0 Pa (absolute, pegged); min {np.nanmin(p):g} Pa"
            )
        sp = None
        if self.speed_rpm is not None:
            sp = np.array(self.speed_rpm, dtype=float)
            if sp.ndim == 1:
                sp = np.broadcast_to(sp, p.shape).copy()
            if sp.shape != p.shape or not np.all(np.isfinite(sp)) or np.any(sp <= 0):
                raise ModelInputError(
                    f"{where}: speed_rpm must be positive, finite and of the pressure's shape {p.shape}"
                )
            sp.setflags(write=False)
        th.setflags(write=False)
        p.setflags(write=False)
        object.__setattr__(self, "crank_deg", th)
        object.__setattr__(self, "pressure", p)
        object.__setattr__(self, "speed_rpm", sp)

    @property
    def n_cycles(self) -> int:
        return int(self.pressure.shape[0])

    @property
    def step_deg(self) -> float:
        return float(self.crank_deg[1] - self.crank_deg[0])

    def cycle(self, k: int) -> PressureTrace:
        """Cycle ``k`` (modulo the number of cycles) as a one-cycle trace."""
        k = k % self.n_cycles
        sp = None if self.speed_rpm is None else self.speed_rpm[k]
        return PressureTrace(self.crank_deg, self.pressure[k], sp, f"{self.source} cycle {k}")

    def mean(self) -> PressureTrace:
        """Ensemble average over the cycles."""
        sp = None if self.speed_rpm is None else self.speed_rpm.mean(axis=0)
        return PressureTrace(self.crank_deg, self.pressure.mean(axis=0), sp, f"{self.source} (mean)")

    def _periodic(self, values: np.ndarray, crank_deg) -> np.ndarray:
        th = np.asarray(crank_deg, dtype=float)
        cyc = np.floor(th / _CYCLE).astype(np.int64)
        phase = th - cyc * _CYCLE
        grid = np.append(self.crank_deg, self.crank_deg[0] + _CYCLE)
        out = np.empty_like(th)
        n = self.n_cycles
        for k in np.unique(cyc):
            m = cyc == k
            row = values[k % n]
            # the last interval runs into the next cycle's first sample
            ext = np.append(row, values[(k + 1) % n][0])
            ph = phase[m]
            below = ph < grid[0]
            ph_use = np.where(below, ph + _CYCLE, ph)
            if np.any(below):  # before the first sample: previous cycle's tail
                prev = values[(k - 1) % n]
                ext_prev = np.append(prev, row[0])
                res = np.interp(ph_use, grid, ext_prev)
                res[~below] = np.interp(ph[~below], grid, ext)
                out[m] = res
            else:
                out[m] = np.interp(ph, grid, ext)
        return out

    def at(self, crank_deg) -> np.ndarray:
        """Pressure at unwrapped crank angles; cycle k of the run uses cycle
        k modulo ``n_cycles`` of the trace (linear interpolation, continuous
        across cycle boundaries)."""
        return self._periodic(self.pressure, crank_deg)

    def speed_at(self, crank_deg) -> np.ndarray | None:
        """Measured speed at unwrapped crank angles, or None without a speed trace."""
        if self.speed_rpm is None:
            return None
        return self._periodic(self.speed_rpm, crank_deg)


def cylinder_volume(geometry: Geometry, crank_deg) -> np.ndarray:
    """Cylinder volume, m^3: clearance volume plus bore area times the pin
    displacement from its top position."""
    x = slider_crank(geometry, crank_deg, 1.0).x
    return geometry.clearance_volume + geometry.bore_area * x


def imep(crank_deg, pressure, geometry: Geometry, kind: str = "net") -> np.ndarray | float:
    """Indicated mean effective pressure, Pa, of one or several cycles.

    ``net``: closed integral of p dV over the 720 deg cycle (trapezoid on the
    periodic grid); ``gross``: compression and expansion strokes only,
    540 -> 900 deg (intake BDC to power BDC).

    Parameters
    ----------
    crank_deg : ndarray (n,), uniform over [0, 720)
    pressure : ndarray (n,) or (n_cycles, n)
    geometry : Geometry
    kind : "net" | "gross"
    """
    th = np.asarray(crank_deg, dtype=float)
    p = np.asarray(pressure, dtype=float)
    single = p.ndim == 1
    p2 = p[None, :] if single else p
    vd = geometry.displacement
    if kind == "net":
        grid = np.append(th, th[0] + _CYCLE)
        v = cylinder_volume(geometry, grid)
        pc = np.concatenate([p2, p2[:, :1]], axis=1)
        work = np.sum(0.5 * (pc[:, 1:] + pc[:, :-1]) * np.diff(v), axis=1)
    elif kind == "gross":
        step = th[1] - th[0]
        sub = np.arange(540.0, 900.0 + 0.5 * step, step)
        v = cylinder_volume(geometry, sub)
        work = np.empty(p2.shape[0])
        for i, row in enumerate(p2):
            grid = np.append(th, th[0] + _CYCLE)
            ps = np.interp(np.mod(sub - th[0], _CYCLE) + th[0], grid, np.append(row, row[0]))
            work[i] = np.sum(0.5 * (ps[1:] + ps[:-1]) * np.diff(v))
    else:
        raise ModelInputError(f"imep kind {kind!r}: expected 'net' or 'gross'")
    out = work / vd
    return float(out[0]) if single else out


def friction_mep(speed_rpm: float) -> float:
    """Total friction mean effective pressure, Pa, of an SI engine at wide-open
    throttle: ``97 + 15 (N/1000) + 5 (N/1000)^2`` kPa (Heywood 1988, ch. 13
    correlation); used as a rough estimate for every engine."""
    k = speed_rpm / 1000.0
    return (97.0 + 15.0 * k + 5.0 * k**2) * 1e3


def imep_from_torque(spec: EngineSpec, torque_nm: float, speed_rpm: float) -> float:
    """Net IMEP, Pa, for a brake torque: BMEP = 4 pi T / V_d (4-stroke, all
    cylinders) plus :func:`friction_mep`."""
    vd = spec.geometry.displacement * spec.geometry.cylinders
    return 4.0 * math.pi * torque_nm / vd + friction_mep(speed_rpm)


def _wiebe(theta, start, duration, a, m):
    # Wiebe burn fraction x_b = 1 - exp(-a y^(m+1)) (Heywood 1988, ch. 9; not in the seeds)
    y = np.clip((theta - start) / duration, 0.0, None)
    xb = 1.0 - np.exp(-a * np.minimum(y, 1.0) ** (m + 1.0))
    return np.where(theta < start, 0.0, xb)


def _components(spec: EngineSpec, step_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grid and the two linear components (p_base, p_unit per joule) of the
    synthetic trace."""
    g, op, cb, vl = spec.geometry, spec.operating, spec.combustion, spec.valves
    n = cb.polytropic_exponent
    th = np.arange(0.0, _CYCLE, step_deg)
    p_int, p_exh = op.intake_pressure, op.exhaust_pressure
    # closed part on an unwrapped fine grid IVC -> EVO + 720
    sub = max(1, int(math.ceil(step_deg / 0.02)))
    fine_step = step_deg / sub
    ivc, evo = vl.ivc, vl.evo + _CYCLE
    k0 = math.floor(ivc / fine_step)
    k1 = math.ceil(evo / fine_step)
    tf = np.arange(k0, k1 + 1) * fine_step
    vf = cylinder_volume(g, tf)
    v_ivc = float(cylinder_volume(g, [ivc])[0])
    base_f = p_int * (v_ivc / vf) ** n  # polytropic compression/expansion (motored)
    xb = _wiebe(tf, _CYCLE + cb.start_deg, cb.duration_deg, cb.wiebe_a, cb.wiebe_m)
    integrand = vf ** (n - 1.0)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(xb))])
    unit_f = (n - 1.0) * cum / vf**n  # first law with constant n (module docstring), per joule released
    p_base = np.empty_like(th)
    p_unit = np.zeros_like(th)
    # closed part samples (angles in [ivc, 720) and [0, evo - 720])
    un = np.where(th >= ivc, th, th + _CYCLE)
    closed = (un >= ivc) & (un <= evo)
    p_base[closed] = np.interp(un[closed], tf, base_f)
    p_unit[closed] = np.interp(un[closed], tf, unit_f)
    b_evo = float(np.interp(evo, tf, base_f))
    u_evo = float(np.interp(evo, tf, unit_f))
    open_ = ~closed
    tau = 15.0  # deg, blowdown time constant (assumed)
    ang = th[open_]
    # gas exchange: blowdown from EVO, exhaust stroke, overlap blend, intake
    since_evo = ang - vl.evo
    decay = np.exp(-since_evo / tau)
    w = np.clip((ang - vl.ivo) / max(vl.evc - vl.ivo, 1e-9), 0.0, 1.0) if vl.evc > vl.ivo else (ang >= vl.ivo) * 1.0
    exch = p_exh + (p_int - p_exh) * w
    pb = exch + (b_evo - p_exh) * decay
    pu = u_evo * decay
    p_base[open_] = pb
    p_unit[open_] = pu
    return th, p_base, p_unit


def synthetic_pressure(
    spec: EngineSpec,
    speed_rpm: float | None = None,
    *,
    peak_pressure: float | None = None,
    imep: float | None = None,
    imep_kind: str = "net",
    step_deg: float = 0.5,
    cycles: int = 1,
    cov_imep: float = 0.0,
    seed: int | None = None,
    motored: bool = False,
) -> PressureTrace:
    """Motored polytropic compression plus Wiebe heat release, scaled to a
    peak pressure or an IMEP (see the module docstring).

    Parameters
    ----------
    spec : EngineSpec
        Geometry, valve timing, operating pressures and ``spec.combustion``.
    speed_rpm : float, optional
        Recorded in the trace's meta only (the synthetic cycle does not
        depend on speed).
    peak_pressure : float, optional
        Absolute peak pressure, Pa.  Default ``spec.operating.peak_pressure``.
    imep : float, optional
        Target IMEP, Pa (``imep_kind`` "net" or "gross"); exclusive with
        ``peak_pressure``.
    step_deg : float
        Grid step; 720 / step_deg must be an integer.
    cycles : int
        Number of cycles; with ``cov_imep > 0`` each cycle's heat release is
        scaled by ``1 + cov_imep * N(0, 1)`` (cycle-to-cycle variation,
        reproducible with ``seed``).
    motored : bool
        No heat release.

    Returns
    -------
    PressureTrace
    """
    if peak_pressure is not None and imep is not None:
        raise ModelInputError("give peak_pressure or imep for the synthetic pressure, not both")
    if not (step_deg > 0 and abs(_CYCLE / step_deg - round(_CYCLE / step_deg)) < 1e-9):
        raise ModelInputError(f"step_deg = {step_deg!r}: 720 must be a whole multiple of the step")
    if int(cycles) != cycles or cycles < 1:
        raise ModelInputError(f"cycles = {cycles!r}: expected a whole number >= 1")
    th, pb, pu = _components(spec, float(step_deg))
    what = ""
    if motored:
        q = 0.0
        what = "motored"
    elif imep is not None:  # peak_pressure is None (both given was refused above)
        # one cycle of pressure: imep() gives a float
        i_b = float(imep_fn(th, pb, spec.geometry, imep_kind))
        i_u = float(imep_fn(th, pu, spec.geometry, imep_kind))
        q = (imep - i_b) / i_u  # IMEP is linear in the heat released
        if not (np.isfinite(q) and q >= 0):
            raise ModelInputError(
                f"imep = {imep:g} Pa is below the motored IMEP {i_b:g} Pa ({imep_kind}); give a larger one"
            )
        what = f"{imep_kind} IMEP {imep / 1e5:.4g} bar"
    else:
        if peak_pressure is None:
            peak_pressure = spec.operating.peak_pressure
            if peak_pressure is None:
                raise ModelInputError(
                    f"{spec.name}: no peak_pressure or imep for the synthetic pressure and none in "
                    "the spec's [operating]; give one (or a torque)"
                )
        if not (np.isfinite(peak_pressure) and peak_pressure > pb.max()):
            raise ModelInputError(f"peak_pressure = {peak_pressure:g} Pa must exceed the motored peak {pb.max():g} Pa")
        pos = pu > 0
        q = float(np.min((peak_pressure - pb[pos]) / pu[pos]))  # exact closed form
        what = f"peak {peak_pressure / 1e5:.4g} bar"
    rng = np.random.default_rng(seed)
    scale = np.ones(int(cycles))
    if cov_imep and cycles > 1:
        scale = np.clip(1.0 + cov_imep * rng.standard_normal(int(cycles)), 0.0, None)
    p = pb[None, :] + (q * scale)[:, None] * pu[None, :]
    meta = {"heat_release_j": q * scale, "speed_rpm": speed_rpm, "target": what, "cov_imep": cov_imep}
    return PressureTrace(th, p, None, f"synthetic: Wiebe heat release, {what}", meta)


imep_fn = imep  # the keyword argument ``imep`` of synthetic_pressure shadows the function

_PRESSURE_COL = re.compile(r"^pressure(?:_(pa|kpa|mpa|bar|mbar|psi|atm))?(?:_(\d+))?$", re.IGNORECASE)
_SPEED_COL = re.compile(r"^speed_rpm(?:_(\d+))?$", re.IGNORECASE)
_UNIT_OF = {"pa": "Pa", "kpa": "kPa", "mpa": "MPa", "bar": "bar", "mbar": "mbar", "psi": "psi", "atm": "atm"}


def load_pressure(path: str | Path) -> PressureTrace:
    """Read a pressure trace from CSV.

    The header names the columns: ``crank_deg`` (0 = firing TDC; any span
    of one cycle, e.g. -360..360 or 0..719.5; or an unwrapped angle over
    several whole cycles with one pressure column), then one column per
    cycle named ``pressure_pa`` / ``pressure_pa_1``, ``pressure_bar_2`` ...
    (absolute pressure; the unit from the name, Pa by default), and
    optionally ``speed_rpm`` / ``speed_rpm_<k>`` (one for all, or one per
    cycle).  A non-uniform grid is resampled onto a uniform one.

    Raises
    ------
    ModelInputError
        Naming the file and column.
    """
    import csv

    import pandas as pd

    from model.units import to_si

    p = Path(path)
    if not p.is_file():
        raise ModelInputError(f"pressure file {p} not found")
    try:
        df = pd.read_csv(p, sep=None, engine="python", comment="#")
    except (pd.errors.EmptyDataError, pd.errors.ParserError, csv.Error, UnicodeDecodeError, ValueError) as exc:
        raise ModelInputError(f"{p}: cannot read it as CSV ({' '.join(str(exc).split())})") from None
    cols = {c.strip(): c for c in df.columns.astype(str)}
    if "crank_deg" not in cols:
        raise ModelInputError(
            f"{p}: no 'crank_deg' column (columns: {', '.join(cols)}); expected crank_deg, pressure_pa[, ...]"
        )
    pmatch = {c: m for c in cols if (m := _PRESSURE_COL.match(c))}
    pcols = list(pmatch)
    if not pcols:
        raise ModelInputError(f"{p}: no pressure column; name it pressure_pa (or pressure_bar, pressure_kpa ...)")
    scols = [c for c in cols if _SPEED_COL.match(c)]
    try:
        th = pd.to_numeric(df[cols["crank_deg"]], errors="raise").to_numpy(float)
        ps = []
        for c in pcols:
            unit = _UNIT_OF[(pmatch[c].group(1) or "pa").lower()]
            ps.append(to_si(pd.to_numeric(df[cols[c]], errors="raise").to_numpy(float), unit, "pressure"))
        sp = [pd.to_numeric(df[cols[c]], errors="raise").to_numpy(float) for c in scols]
    except (ValueError, TypeError) as exc:
        raise ModelInputError(f"{p}: non-numeric value ({exc}); every row must hold numbers") from None
    if th.size < 8:
        raise ModelInputError(f"{p}: {th.size} rows; expected a whole cycle (at least 8 angles)")
    bad = ~np.isfinite(th)
    for arr in ps + sp:
        bad |= ~np.isfinite(arr)
    if bad.any():
        raise ModelInputError(f"{p}: row {int(np.argmax(bad)) + 2} holds an empty or non-finite value")
    if np.any(np.diff(th) <= 0):
        raise ModelInputError(f"{p}: crank_deg must increase strictly (row {int(np.argmax(np.diff(th) <= 0)) + 3})")
    span = th[-1] - th[0] + np.median(np.diff(th))
    if span < _CYCLE * (1 - 1e-6):
        raise ModelInputError(f"{p}: crank_deg spans {span:g} deg; expected a whole cycle of 720 deg")
    if len(sp) not in (0, 1, len(ps)):
        raise ModelInputError(f"{p}: {len(sp)} speed columns for {len(ps)} pressure columns; give one or one per cycle")
    step = float(np.median(np.diff(th)))
    n_per = int(round(_CYCLE / step))
    step = _CYCLE / n_per
    grid = np.arange(n_per) * step
    if span >= 2 * _CYCLE * (1 - 1e-6):
        if len(ps) != 1:
            raise ModelInputError(f"{p}: an unwrapped crank_deg over several cycles takes one pressure column")
        k_first = math.ceil(th[0] / _CYCLE - 1e-9)
        k_last = math.floor((th[-1] + step) / _CYCLE + 1e-9)
        rows, srows = [], []
        for k in range(k_first, k_last):
            ang = grid + k * _CYCLE
            rows.append(np.interp(ang, th, ps[0]))
            if sp:
                srows.append(np.interp(ang, th, sp[0]))
        if not rows:
            raise ModelInputError(f"{p}: no whole cycle [720k, 720(k+1)) within crank_deg")
        return PressureTrace(grid, np.array(rows), np.array(srows) if sp else None, str(p))
    # one cycle per column: wrap into [0, 720) and resample periodically
    ph = np.mod(th, _CYCLE)
    order = np.argsort(ph, kind="stable")
    ph = ph[order]
    keep = np.concatenate([[True], np.diff(ph) > 1e-9])
    ph = ph[keep]
    rows = []
    for arr in ps:
        a = arr[order][keep]
        rows.append(np.interp(grid, ph, a, period=_CYCLE))
    speed = None
    if sp:
        speed = np.array([np.interp(grid, ph, s[order][keep], period=_CYCLE) for s in sp])
        if speed.shape[0] == 1 and len(rows) > 1:
            speed = np.repeat(speed, len(rows), axis=0)
    return PressureTrace(grid, np.array(rows), speed, str(p))
