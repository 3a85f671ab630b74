"""Predicted slap events from model traces by seed 000's four methods
(section 4.9) plus the lumped model's impacts.

Methods, each applied to the traces columns present (CONTRACTS names):

- ``lateral-force reversal`` on ``side_force_qs_n`` and ``side_force_n``: the
  side force changes sign; the piston is then pushed onto the wall the force
  now points to (positive = TS, :mod:`model.spec`).  A hysteresis band
  (a fraction of the peak force) keeps noise near zero from chattering; the
  event is the last zero crossing before the force leaves the band on the
  new side.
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

The table has the DESIGN events columns plus ``method``; ``crank_deg`` is
the angle within the event's cycle, [0, 720), and ``channel`` names the
traces column (``"lumped"`` for impacts).  Fields a method does not give
(peak frequency, power, SNR) are NaN.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.signal import find_peaks

from model.errors import ModelInputError

__all__ = [
    "EVENT_COLUMNS",
    "METHODS",
    "predict_events",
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
    "method",
]

_BOUNDARY_TOL_DEG = 1e-3

METHODS = (
    "lateral-force reversal",
    "minimum film thickness",
    "energy maximum",
    "squeeze-velocity sign change",
    "impact",
)


def empty_events() -> pd.DataFrame:
    """An events table with the columns and no rows."""
    return pd.DataFrame(
        {
            c: pd.Series(dtype=float if c not in ("channel", "side", "label", "method") else object)
            for c in EVENT_COLUMNS
        }
    )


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


def _rows(traces: pd.DataFrame, pos: np.ndarray, channel: str, sides, method: str) -> list[dict]:
    if pos.size == 0:
        return []
    n = len(traces)
    grid = np.arange(n, dtype=float)
    t = np.interp(pos, grid, traces["time_s"].to_numpy(float))
    th = np.interp(pos, grid, traces["crank_deg"].to_numpy(float))
    # an event a hair before 720k (interpolation on a grid that misses the
    # boundary) is the firing-TDC event of cycle k, at 0 deg
    cyc = np.floor((th + _BOUNDARY_TOL_DEG) / 720.0).astype(int)
    rows = []
    for k in range(pos.size):
        rows.append(
            {
                "cycle": int(cyc[k]),
                "time_s": float(t[k]),
                "crank_deg": max(float(th[k] - 720.0 * cyc[k]), 0.0),
                "channel": channel,
                "side": sides[k] if not isinstance(sides, str) else sides,
                "peak_freq_hz": np.nan,
                "power_db": np.nan,
                "snr_db": np.nan,
                "duration_ms": np.nan,
                "label": "slap",
                "method": method,
            }
        )
    return rows


def predict_events(
    traces: pd.DataFrame,
    spec=None,
    *,
    hysteresis_frac: float = 0.005,
    prominence_frac: float = 0.1,
    impacts: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """Predicted events by every method whose columns ``traces`` holds.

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

    Returns
    -------
    DataFrame
        :data:`EVENT_COLUMNS`, sorted by time.
    """
    for c in ("time_s", "crank_deg"):
        if c not in traces.columns:
            raise ModelInputError(f"traces have no {c!r} column; predict_events needs time_s and crank_deg")
    rows: list[dict] = []
    for col in ("side_force_qs_n", "side_force_n"):
        if col in traces.columns:
            f = traces[col].to_numpy(float)
            peak = float(np.nanmax(np.abs(f))) if f.size else 0.0
            pos, sgn = sign_changes(np.nan_to_num(f), hysteresis=hysteresis_frac * peak)
            rows += _rows(traces, pos, col, ["TS" if s > 0 else "ATS" for s in sgn], METHODS[0])
    for side in ("ts", "ats"):
        label = side.upper()
        col = f"h_min_{side}_m"
        if col in traces.columns:
            pos = local_extrema(traces[col].to_numpy(float), kind="min", prominence_frac=prominence_frac)
            rows += _rows(traces, pos, col, label, METHODS[1])
        col = f"energy_{side}_j"
        if col in traces.columns:
            e = traces[col].to_numpy(float)
            if np.nanmax(np.abs(e)) > 0:
                pos = local_extrema(e, kind="max", prominence_frac=prominence_frac)
                rows += _rows(traces, pos, col, label, METHODS[2])
        col = f"squeeze_velocity_{side}_m_s"
        if col in traces.columns:
            v = np.nan_to_num(traces[col].to_numpy(float))
            peak = float(np.max(np.abs(v))) if v.size else 0.0
            pos, sgn = sign_changes(v, hysteresis=hysteresis_frac * peak)
            pos = pos[sgn < 0]  # squeezing (-dh/dt > 0) -> separating
            rows += _rows(traces, pos, col, label, METHODS[3])
    ev = pd.DataFrame(rows, columns=EVENT_COLUMNS) if rows else empty_events()
    if impacts is not None and len(impacts):
        if "primary" in impacts.columns:
            impacts = impacts[impacts["primary"].astype(bool)]
        imp = pd.DataFrame(
            {
                "cycle": impacts["cycle"].astype(int),
                "time_s": impacts["time_s"].astype(float),
                "crank_deg": impacts["crank_deg"].astype(float) - 720.0 * impacts["cycle"].astype(int),
                "channel": "lumped",
                "side": impacts["side"].astype(str),
                "peak_freq_hz": np.nan,
                "power_db": np.nan,
                "snr_db": np.nan,
                "duration_ms": impacts["duration_s"].astype(float) * 1e3,
                "label": "slap",
                "method": METHODS[4],
            }
        )
        ev = pd.concat([ev, imp], ignore_index=True) if len(ev) else imp
    return ev.sort_values(["time_s", "method"], kind="stable").reset_index(drop=True)
