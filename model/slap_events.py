"""Predicted slap events from model traces by seed 000's four methods
(section 4.9) plus the lumped model's impacts, in the one events schema.

Methods, each applied to the traces columns present (CONTRACTS names):

- ``lateral-force reversal (quasi-static)`` on ``side_force_qs_n`` and
  ``lateral-force reversal (transient)`` on ``side_force_n``: the side force
  changes sign; the piston is then pushed onto the wall the force now points
  to (positive = TS, :mod:`model.spec`).  Seed 000 Fig 4.17 draws both the
  steady-state and the transient lateral force: they are two predictions,
  the transient one lagging the quasi-static one by a fraction of a degree
  to a few degrees, so each keeps its own name (and a user can see that
  lag); the merge below makes one event of the pair, so a reversal is
  counted once.  A hysteresis band (a fraction of the peak force) keeps
  noise near zero from chattering; the event is the last zero crossing
  before the force leaves the band on the new side.
- ``minimum film thickness`` on ``h_min_ts_m`` / ``h_min_ats_m``: local
  minima of each side's minimum film thickness, with a prominence of at
  least a fraction of that trace's range.
- ``energy maximum`` on ``energy_ts_j`` / ``energy_ats_j``: local maxima of
  the transferred energy per side (seed 004 eq 7), prominence as above.
- ``squeeze-velocity sign change`` on ``squeeze_velocity_ts_m_s`` /
  ``_ats_``: the squeeze velocity is -dh/dt of that side's film (positive
  while the film is squeezed, the skirt approaching the wall, as
  model.transient writes it); the event is the change from squeezing to
  separating (positive to negative), the end of the approach, with the same
  hysteresis as the force reversal.
- ``impact``: the lumped model's primary contacts (first contact after
  crossing the clearance).

Near-duplicates: events on one side within ``merge_tol_deg`` (default
:data:`MERGE_TOL_DEG`) of the first event of their group are one event
(:func:`merge_events`).  Its ``method``, angle, time and channel are those
of the group's primary method (the first of :data:`PRIORITY` among them);
``methods`` lists every method that found it, in that order, joined by
``"; "``.

Power: where the traces hold the sound power level per side (``lw_ts_db``,
``lw_ats_db``: seed 004 eqs 7-15, impact energy -> impact power ->
attenuation -> radiated power), ``power_db`` is the largest level of the
event's side within +-``power_window_deg`` (default
:data:`POWER_WINDOW_DEG`) of the event, in dB re 1 pW, and ``power_ref``
says so (:data:`POWER_REF`); elsewhere (quasi-static and lumped modes) it
is NaN and ``power_ref`` is empty.

Columns (:data:`EVENT_COLUMNS`, the order of the shared events schema,
``slapsig.events.schema``, plus ``methods``):

===================  =====  ====================================================
column               unit   meaning
===================  =====  ====================================================
cycle                -      engine cycle of the event, floor(unwrapped angle / 720)
time_s               s      time of the event in the simulation's time
crank_deg            deg    angle within ``cycle``, in [0, 720); 0 = firing TDC
channel              -      the traces column the primary method used
                            (``lumped`` for impacts)
side                 -      ``TS`` or ``ATS``: the wall the piston slaps
peak_freq_hz         Hz     NaN (the model gives no spectrum per event)
power_db             dB     peak sound power level Lw of the side (see above)
snr_db               dB     NaN (no noise in a model)
duration_ms          ms     contact duration (impacts), else NaN
label                -      ``slap``
source               -      ``predicted``
method               -      the primary method (:data:`PRIORITY`)
power_ref            -      reference of ``power_db`` (:data:`POWER_REF`) or empty
crank_deg_unwrapped  deg    ``720 cycle + crank_deg``
methods              -      every method that found the event, ``"; "``-joined
===================  =====  ====================================================
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.signal import find_peaks

from model.errors import ModelInputError

__all__ = [
    "EVENT_COLUMNS",
    "METHODS",
    "PRIORITY",
    "REVERSAL_QS",
    "REVERSAL_TRANSIENT",
    "MERGE_TOL_DEG",
    "POWER_WINDOW_DEG",
    "POWER_REF",
    "predict_events",
    "find_events",
    "merge_events",
    "add_power",
    "found_by",
    "sign_changes",
    "local_extrema",
    "empty_events",
]

EVENT_COLUMNS = [
    "cycle",
    "time_s",
    "crank_deg",
    "channel",
    "side",
    "peak_freq_hz",
    "power_db",
    "snr_db",
    "duration_ms",
    "label",
    "source",
    "method",
    "power_ref",
    "crank_deg_unwrapped",
    "methods",
]
_TEXT = ("channel", "side", "label", "source", "method", "power_ref", "methods")

_BOUNDARY_TOL_DEG = 1e-3

REVERSAL_QS = "lateral-force reversal (quasi-static)"
REVERSAL_TRANSIENT = "lateral-force reversal (transient)"

METHODS = (
    REVERSAL_QS,
    REVERSAL_TRANSIENT,
    "minimum film thickness",
    "energy maximum",
    "squeeze-velocity sign change",
    "impact",
)

#: Which method of a merged group is its primary.  The contact itself first
#: (the lumped impact; the energy maximum, the height of the energy the film
#: passes to the liner, seed 004 eq 7); then the film minimum, the end of the
#: approach located on the film trace itself, before the squeeze-velocity
#: sign change that marks the same instant through a derivative; the force
#: reversals, the cause, last, the transient before its quasi-static
#: approximation.
PRIORITY = (
    "impact",
    "energy maximum",
    "minimum film thickness",
    "squeeze-velocity sign change",
    REVERSAL_TRANSIENT,
    REVERSAL_QS,
)

#: Near-duplicate tolerance, deg CA.  The methods place one contact a little
#: apart: at 3500 rpm (CRF450R, transient) the transient reversals lag the
#: quasi-static ones by 0.06-0.6 deg and a film minimum and its squeeze-
#: velocity sign change lie within 0.01 deg; 2 deg is three times the largest
#: of these lags, and below the 5 deg between the closest distinct events on
#: one side (an ATS reversal at 180 deg and the ATS film minimum it causes at
#: 185 deg).
MERGE_TOL_DEG = 2.0

#: Half width of the window in which an event's sound power level is taken,
#: deg CA: the approach that ends at a film minimum radiates in the degrees
#: before it, and 5 deg stays within the closest distinct events on one side.
POWER_WINDOW_DEG = 5.0

#: The reference of ``power_db`` for predicted events with a sound power level.
POWER_REF = "1 pW: peak sound power level Lw of the side (seed 004 eq 15) within +-{w:g} deg"


def empty_events() -> pd.DataFrame:
    """An events table with the columns and no rows."""
    return pd.DataFrame({c: pd.Series(dtype=object if c in _TEXT else float) for c in EVENT_COLUMNS})


def sign_changes(x, *, hysteresis: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Sign changes of ``x`` with a hysteresis band.

    A change is counted when ``x`` leaves ``[-hysteresis, hysteresis]`` on
    the other side from where it last left it; its position is the last
    zero crossing before that, linearly interpolated (fractional index).

    Parameters
    ----------
    x : array_like
    hysteresis : float, >= 0

    Returns
    -------
    position : ndarray of float
        Fractional sample index of each change.
    new_sign : ndarray of int
        +1 for a change to positive, -1 to negative.
    """
    x = np.asarray(x, dtype=float)
    if hysteresis < 0:
        raise ModelInputError(f"hysteresis {hysteresis!r} must be >= 0")
    state = np.where(x > hysteresis, 1, np.where(x < -hysteresis, -1, 0))
    idx = np.flatnonzero(state)
    if idx.size < 2:
        return np.empty(0), np.empty(0, dtype=int)
    s = state[idx]
    ch = np.flatnonzero(s[1:] != s[:-1]) + 1
    pos = np.empty(ch.size)
    for n, c in enumerate(ch):
        j = idx[c]  # first sample on the new side
        i0 = idx[c - 1]  # last sample on the old side
        sgn = s[c]
        seg = x[i0 : j + 1] * sgn
        # last sample (from i0) not strictly on the new side; crossing after it
        not_new = np.flatnonzero(seg <= 0)
        k = i0 + (not_new[-1] if not_new.size else 0)
        xa, xb = x[k], x[k + 1]
        frac = 0.0 if xb == xa else float(np.clip(-xa / (xb - xa), 0.0, 1.0))
        pos[n] = k + frac
    return pos, s[ch].astype(int)


def local_extrema(x, *, kind: str = "min", prominence_frac: float = 0.1) -> np.ndarray:
    """Fractional indices of local minima or maxima of ``x`` whose prominence
    is at least ``prominence_frac`` times the trace's range (parabolic
    refinement on three samples)."""
    x = np.asarray(x, dtype=float)
    finite = np.isfinite(x)
    if finite.sum() < 3:
        return np.empty(0)
    y = np.where(finite, x, np.nanmax(x) if kind == "min" else np.nanmin(x))
    y = -y if kind == "min" else y
    rng = float(np.nanmax(y) - np.nanmin(y))
    if rng <= 0:
        return np.empty(0)
    peaks, _ = find_peaks(y, prominence=prominence_frac * rng)
    out = peaks.astype(float)
    for n, i in enumerate(peaks):
        if 0 < i < y.size - 1:
            a, b, c = y[i - 1], y[i], y[i + 1]
            den = a - 2 * b + c
            if den != 0:
                out[n] = i + float(np.clip(0.5 * (a - c) / den, -0.5, 0.5))
    return out


def _in_cycle(unwrapped: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cycle and angle within it, [0, 720), of unwrapped angles; an event a
    hair before 720k (interpolation on a grid that misses the boundary) is
    the firing-TDC event of cycle k, at 0 deg."""
    a = np.asarray(unwrapped, dtype=float)
    cyc = np.floor((a + _BOUNDARY_TOL_DEG) / 720.0).astype(int)
    return cyc, np.clip(a - 720.0 * cyc, 0.0, np.nextafter(720.0, 0.0))


def _table(cols: dict) -> pd.DataFrame:
    """An events table from the columns given; the others NaN or empty."""
    n = len(cols["crank_deg_unwrapped"])
    cyc, within = _in_cycle(cols["crank_deg_unwrapped"])
    out = {"cycle": cyc, "crank_deg": within}
    for c in EVENT_COLUMNS:
        if c not in out:
            out[c] = cols.get(c, "" if c in _TEXT else np.full(n, np.nan))
    return pd.DataFrame(out, columns=EVENT_COLUMNS)


def _rows(traces: pd.DataFrame, pos: np.ndarray, channel: str, sides, method: str) -> pd.DataFrame | None:
    if pos.size == 0:
        return None
    grid = np.arange(len(traces), dtype=float)
    return _table(
        {
            "time_s": np.interp(pos, grid, traces["time_s"].to_numpy(float)),
            "crank_deg_unwrapped": np.interp(pos, grid, traces["crank_deg"].to_numpy(float)),
            "channel": channel,
            "side": sides if isinstance(sides, str) else np.asarray(sides, dtype=object),
            "label": "slap",
            "source": "predicted",
            "method": method,
            "methods": method,
        }
    )


def _impact_rows(impacts: pd.DataFrame) -> pd.DataFrame | None:
    if "primary" in impacts.columns:
        impacts = impacts[impacts["primary"].astype(bool)]
    if not len(impacts):
        return None
    return _table(
        {
            "time_s": impacts["time_s"].to_numpy(float),
            "crank_deg_unwrapped": impacts["crank_deg"].to_numpy(float),  # unwrapped (model.lumped)
            "channel": "lumped",
            "side": impacts["side"].astype(str).to_numpy(dtype=object),
            "duration_ms": impacts["duration_s"].to_numpy(float) * 1e3,
            "label": "slap",
            "source": "predicted",
            "method": "impact",
            "methods": "impact",
        }
    )


def _sorted(ev: pd.DataFrame) -> pd.DataFrame:
    rank = ev["method"].map({m: i for i, m in enumerate(PRIORITY)}).fillna(len(PRIORITY))
    order = np.lexsort((rank.to_numpy(), ev["time_s"].to_numpy(float)))
    return ev.iloc[order].reset_index(drop=True)


def find_events(
    traces: pd.DataFrame,
    *,
    hysteresis_frac: float = 0.005,
    prominence_frac: float = 0.1,
    impacts: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """Every method's events on its own (no merging, no power), sorted by time.

    Parameters as :func:`predict_events`.
    """
    for c in ("time_s", "crank_deg"):
        if c not in traces.columns:
            raise ModelInputError(f"traces have no {c!r} column; predict_events needs time_s and crank_deg")
    parts: list[pd.DataFrame | None] = []
    for col, method in (("side_force_qs_n", REVERSAL_QS), ("side_force_n", REVERSAL_TRANSIENT)):
        if col in traces.columns:
            f = traces[col].to_numpy(float)
            peak = float(np.nanmax(np.abs(f))) if f.size else 0.0
            pos, sgn = sign_changes(np.nan_to_num(f), hysteresis=hysteresis_frac * peak)
            parts.append(_rows(traces, pos, col, ["TS" if s > 0 else "ATS" for s in sgn], method))
    for side in ("ts", "ats"):
        label = side.upper()
        col = f"h_min_{side}_m"
        if col in traces.columns:
            pos = local_extrema(traces[col].to_numpy(float), kind="min", prominence_frac=prominence_frac)
            parts.append(_rows(traces, pos, col, label, "minimum film thickness"))
        col = f"energy_{side}_j"
        if col in traces.columns:
            e = traces[col].to_numpy(float)
            if np.nanmax(np.abs(e)) > 0:
                pos = local_extrema(e, kind="max", prominence_frac=prominence_frac)
                parts.append(_rows(traces, pos, col, label, "energy maximum"))
        col = f"squeeze_velocity_{side}_m_s"
        if col in traces.columns:
            v = np.nan_to_num(traces[col].to_numpy(float))
            peak = float(np.max(np.abs(v))) if v.size else 0.0
            pos, sgn = sign_changes(v, hysteresis=hysteresis_frac * peak)
            pos = pos[sgn < 0]  # squeezing (-dh/dt > 0) -> separating
            parts.append(_rows(traces, pos, col, label, "squeeze-velocity sign change"))
    if impacts is not None and len(impacts):
        parts.append(_impact_rows(impacts))
    found = [p for p in parts if p is not None]
    if not found:
        return empty_events()
    return _sorted(pd.concat(found, ignore_index=True))


def merge_events(events: pd.DataFrame, tol_deg: float = MERGE_TOL_DEG) -> pd.DataFrame:
    """Merge near-duplicates: events on one side whose unwrapped angles lie
    within ``tol_deg`` of the first event of their group become one event.

    The group takes the row of its primary method (first in
    :data:`PRIORITY`; the earliest where that method found two);
    ``methods`` lists the group's methods in :data:`PRIORITY` order.  A new
    table; ``tol_deg = 0`` merges only events at the same angle.
    """
    if not (np.isfinite(tol_deg) and tol_deg >= 0):
        raise ModelInputError(f"merge tolerance {tol_deg!r} deg: expected a finite angle >= 0")
    if not len(events):
        return events.copy()
    rank = {m: i for i, m in enumerate(PRIORITY)}
    keep: list[int] = []
    methods: list[str] = []
    for _side, grp in events.groupby("side", sort=False):
        ang = grp["crank_deg_unwrapped"].to_numpy(float)
        order = np.argsort(ang, kind="stable")
        idx = grp.index.to_numpy()[order]
        ang = ang[order]
        start = 0
        while start < ang.size:
            stop = start + int(np.searchsorted(ang[start:], ang[start] + tol_deg, side="right"))
            members = idx[start:stop]  # in angle order: min() below takes the earliest of equal rank
            names = {m for i in members for m in str(events.at[i, "methods"]).split("; ") if m}
            keep.append(int(min(members, key=lambda i: rank.get(events.at[i, "method"], len(rank)))))
            methods.append("; ".join(sorted(names, key=lambda m: (rank.get(m, len(rank)), m))))
            start = stop
    out = events.loc[keep].copy()
    out["methods"] = methods
    return _sorted(out)


def add_power(events: pd.DataFrame, traces: pd.DataFrame, window_deg: float = POWER_WINDOW_DEG) -> pd.DataFrame:
    """``power_db`` and ``power_ref`` of each event from the traces' sound
    power level of its side (``lw_ts_db`` / ``lw_ats_db``, seed 004 eq 15):
    the largest within +-``window_deg`` of the event.  A new table; events
    whose side has no level trace, or no finite level in the window, keep
    NaN and an empty reference."""
    if not (np.isfinite(window_deg) and window_deg >= 0):
        raise ModelInputError(f"power window {window_deg!r} deg: expected a finite angle >= 0")
    out = events.copy()
    if not len(out):
        return out
    th = traces["crank_deg"].to_numpy(float)
    order = np.argsort(th, kind="stable")
    th = th[order]
    at = out["crank_deg_unwrapped"].to_numpy(float)
    lo = np.searchsorted(th, at - window_deg, side="left")
    hi = np.searchsorted(th, at + window_deg, side="right")
    power = out["power_db"].to_numpy(float).copy()
    ref = out["power_ref"].to_numpy(dtype=object).copy()
    sides = out["side"].to_numpy(dtype=object)
    for side in ("TS", "ATS"):
        col = f"lw_{side.lower()}_db"
        if col not in traces.columns:
            continue
        lw = traces[col].to_numpy(float)[order]
        for k in np.flatnonzero(sides == side):
            seg = lw[lo[k] : hi[k]]
            seg = seg[np.isfinite(seg)]
            if seg.size:
                power[k] = float(seg.max())
                ref[k] = POWER_REF.format(w=window_deg)
    out["power_db"] = power
    out["power_ref"] = ref
    return out


def found_by(events: pd.DataFrame, method: str) -> np.ndarray:
    """Boolean mask of the events that ``method`` found (alone or merged)."""
    if not len(events):
        return np.zeros(0, dtype=bool)
    return np.array([method in str(m).split("; ") for m in events["methods"]], dtype=bool)


def predict_events(
    traces: pd.DataFrame,
    spec=None,
    *,
    hysteresis_frac: float = 0.005,
    prominence_frac: float = 0.1,
    impacts: pd.DataFrame | None = None,
    merge_tol_deg: float = MERGE_TOL_DEG,
    power_window_deg: float = POWER_WINDOW_DEG,
) -> pd.DataFrame:
    """Predicted events by every method whose columns ``traces`` holds,
    near-duplicates merged, with their sound power level where the traces
    carry one.

    Parameters
    ----------
    traces : DataFrame
        Model traces with at least ``time_s`` and ``crank_deg`` (unwrapped,
        0 = firing TDC).
    spec : EngineSpec, optional
        Not needed by the methods; accepted for the contract signature.
    hysteresis_frac : float
        Hysteresis of sign changes as a fraction of the trace's peak |value|.
    prominence_frac : float
        Minimum prominence of extrema as a fraction of the trace's range.
    impacts : DataFrame, optional
        Lumped-model impacts (:func:`model.lumped.run_lumped`) appended as
        method ``impact``: only the primary ones (first contact after
        crossing the clearance) where the table says which.
    merge_tol_deg : float
        Near-duplicate tolerance, deg (:data:`MERGE_TOL_DEG`, :func:`merge_events`).
    power_window_deg : float
        Half width of the window of ``power_db``, deg (:func:`add_power`).

    Returns
    -------
    DataFrame
        :data:`EVENT_COLUMNS`, sorted by time.
    """
    ev = find_events(traces, hysteresis_frac=hysteresis_frac, prominence_frac=prominence_frac, impacts=impacts)
    return add_power(merge_events(ev, merge_tol_deg), traces, power_window_deg)
