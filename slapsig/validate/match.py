"""One-to-one matching of two event tables by crank angle, and its metrics.

The matcher behind ``slapsig score`` (detected against reference events)
and ``slapsig validate`` (detected against predicted events).

Matching
--------
Events are compared on the unwrapped crank angle ``720 cycle + crank_deg``
(so that the same cycle's events meet, and an event at 719 deg still meets
one at 1 deg of the next cycle).  A pair may match when its angles differ by
at most ``tolerance_deg`` (and, with ``by_side``, its sides agree; a
reference side ``both`` agrees with either).  Among all one-to-one
assignments the matcher takes the one with the most pairs and, among those,
the smallest total angle error: an optimal assignment
(:func:`scipy.optimize.linear_sum_assignment`), not a greedy nearest-first
pass, which loses pairs when events lie closer than the tolerance.  The
problem splits exactly into runs of events no further than the tolerance
from their neighbours, so each run is solved on its own and the cost stays
linear in the number of events.

Metrics
-------
TP (matched pairs), FP (unmatched events of the first table), FN (unmatched
events of the second); precision TP/(TP+FP), recall TP/(TP+FN), F1; the
onset error of the pairs (first minus second) in deg and, where both tables
carry ``time_s``, in ms; side agreement (pairs whose sides agree, among
those where both sides are TS/ATS); the agreement of the valve label; and
recall per stroke of the second table's events.  Where the second table's
events repeat cycle after cycle (predicted events placed on every cycle),
:func:`class_recall` gives, per class of event, the fraction of cycles in
which it was matched, and :func:`chance_coverage` the fraction of the
cycle that lies within the tolerance of one of them: the precision that
events at random angles would reach.  ``min_snr_db`` restricts
the recall to second-table events at least that strong (``snr_db``) while
precision still counts a match to any event, as the detection targets
state them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from scipy.optimize import linear_sum_assignment

from slapsig.errors import SignalError
from slapsig.events.schema import stroke_of

__all__ = ["MatchSettings", "MatchResult", "match_events", "class_recall", "chance_coverage", "DEFAULT_TOLERANCE_DEG"]

#: Default tolerance: 3 deg CA, the detection targets' window (issue 9) and
#: about 3 x the onset scatter of a repeatable slap (seed 000 Table 4.1 lists
#: event angles to the degree; the shared cases jitter by 0.5 deg).
DEFAULT_TOLERANCE_DEG = 3.0

#: Cost of a forbidden pair in a run; larger than any run's total error, so
#: the assignment first maximises the number of pairs.
_FORBIDDEN = 1e9


@dataclass(frozen=True)
class MatchSettings:
    """How two event tables are matched.

    Attributes
    ----------
    tolerance_deg : float
        Largest angle difference of a pair, deg CA.
    by_side : bool
        Pairs must agree in side (``both`` agrees with either).
    min_snr_db : float or None
        Recall counts only second-table events with ``snr_db`` at least this.
    """

    tolerance_deg: float = DEFAULT_TOLERANCE_DEG
    by_side: bool = False
    min_snr_db: float | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.tolerance_deg, (int, float)) and 0.0 < self.tolerance_deg < 360.0):
            raise SignalError(f"tolerance {self.tolerance_deg!r} deg: expected a number in (0, 360)")
        if self.min_snr_db is not None and not math.isfinite(self.min_snr_db):
            raise SignalError(f"min_snr_db {self.min_snr_db!r}: expected a finite number of dB")


@dataclass(frozen=True, eq=False)
class MatchResult:
    """Pairs and metrics of :func:`match_events`.

    Attributes
    ----------
    pairs : DataFrame
        One row per pair: ``index_a``, ``index_b`` (row positions in the two
        tables), ``cycle``, ``crank_deg_a``, ``crank_deg_b``, ``error_deg``
        (a - b), ``error_ms``, ``side_a``, ``side_b``, ``stroke``.
    matched_a, matched_b : ndarray of bool
        Which rows of each table were matched.
    counted_b : ndarray of bool
        Which rows of the second table count for recall (``min_snr_db``).
    settings : MatchSettings
    metrics : dict
        ``tp, fp, fn, precision, recall, f1``, ``error_deg_mean/median/max``
        (of |error|), ``error_ms_mean/median/max``, ``bias_deg``,
        ``side_agreement``, ``label_agreement``, ``n_a``, ``n_b``,
        ``n_b_counted``, ``per_stroke``.
    """

    pairs: pd.DataFrame
    matched_a: np.ndarray
    matched_b: np.ndarray
    counted_b: np.ndarray
    settings: MatchSettings
    metrics: dict[str, Any] = field(default_factory=dict)


def _angles(ev: pd.DataFrame, name: str) -> np.ndarray:
    if "crank_deg_unwrapped" in ev.columns:
        a = ev["crank_deg_unwrapped"].to_numpy(dtype=np.float64)
    elif {"cycle", "crank_deg"} <= set(ev.columns):
        a = 720.0 * ev["cycle"].to_numpy(dtype=np.float64) + ev["crank_deg"].to_numpy(dtype=np.float64)
    else:
        raise SignalError(f"{name} events need cycle and crank_deg columns (or crank_deg_unwrapped)")
    if not np.all(np.isfinite(a)):
        raise SignalError(f"{name} events: {int((~np.isfinite(a)).sum())} crank angles are not finite")
    return a


def _sides(ev: pd.DataFrame) -> np.ndarray:
    if "side" not in ev.columns:
        return np.full(len(ev), "", dtype=object)
    return ev["side"].fillna("").astype(str).to_numpy(dtype=object)


def _side_ok(sa: np.ndarray, sb: np.ndarray) -> np.ndarray:
    return (sa == sb) | (sb == "both") | (sa == "both")


def _assign(a: np.ndarray, b: np.ndarray, tol: float, sa: np.ndarray, sb: np.ndarray, by_side: bool) -> np.ndarray:
    """Optimal pairs (rows of ``a``, rows of ``b``) as an (n, 2) int array."""
    if a.size == 0 or b.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    # runs: events of both tables sorted together, cut where the gap exceeds the tolerance
    allv = np.concatenate([a, b])
    order = np.argsort(allv, kind="stable")
    gaps = np.diff(allv[order]) > tol
    run_of = np.empty(allv.size, dtype=np.int64)
    run_of[order] = np.concatenate([[0], np.cumsum(gaps)])
    ra, rb = run_of[: a.size], run_of[a.size :]
    ia_by = pd.Series(np.arange(a.size)).groupby(ra).indices
    ib_by = pd.Series(np.arange(b.size)).groupby(rb).indices
    out = []
    for run, ia in ia_by.items():
        ib = ib_by.get(run)
        if ib is None:
            continue
        d = np.abs(a[ia][:, None] - b[ib][None, :])
        ok = d <= tol
        if by_side:
            ok &= _side_ok(sa[ia][:, None], sb[ib][None, :])
        if not ok.any():
            continue
        cost = np.where(ok, d / tol, _FORBIDDEN)
        r, c = linear_sum_assignment(cost)
        keep = ok[r, c]
        out.append(np.column_stack([ia[r[keep]], ib[c[keep]]]))
    return np.concatenate(out).astype(np.int64) if out else np.zeros((0, 2), dtype=np.int64)


def _stats(x: np.ndarray, prefix: str) -> dict[str, float | None]:
    x = np.abs(x[np.isfinite(x)])
    if x.size == 0:
        return {f"{prefix}_mean": None, f"{prefix}_median": None, f"{prefix}_max": None}
    return {f"{prefix}_mean": float(x.mean()), f"{prefix}_median": float(np.median(x)), f"{prefix}_max": float(x.max())}


def _ratio(num: int, den: int) -> float | None:
    return float(num / den) if den else None


def _is_valve(ev: pd.DataFrame) -> np.ndarray | None:
    """Whether each event is a valve event (label ``valve-coincident`` or kind ``valve``); None without either."""
    if "kind" in ev.columns:
        return ev["kind"].fillna("").astype(str).str.lower().eq("valve").to_numpy()
    if "label" in ev.columns:
        return ev["label"].fillna("").astype(str).str.lower().str.startswith("valve").to_numpy()
    return None


def match_events(
    a: pd.DataFrame,
    b: pd.DataFrame,
    *,
    tolerance_deg: float = DEFAULT_TOLERANCE_DEG,
    by_side: bool = False,
    min_snr_db: float | None = None,
) -> MatchResult:
    """Match the events of ``a`` (e.g. detected) one-to-one to those of ``b``
    (e.g. reference or predicted); see the module docstring.

    Both tables need ``cycle`` and ``crank_deg`` (angle in the cycle) or
    ``crank_deg_unwrapped``; ``side``, ``time_s``, ``snr_db``, ``label`` or
    ``kind`` are used where present.

    Returns
    -------
    MatchResult

    Raises
    ------
    SignalError
        A table without crank angles, non-finite angles, a bad tolerance.
    """
    st = MatchSettings(float(tolerance_deg), bool(by_side), None if min_snr_db is None else float(min_snr_db))
    xa, xb = _angles(a, "first"), _angles(b, "second")
    sa, sb = _sides(a), _sides(b)
    pairs = _assign(xa, xb, st.tolerance_deg, sa, sb, st.by_side)
    ia, ib = pairs[:, 0], pairs[:, 1]
    matched_a = np.zeros(len(a), dtype=bool)
    matched_b = np.zeros(len(b), dtype=bool)
    matched_a[ia] = True
    matched_b[ib] = True
    counted = np.ones(len(b), dtype=bool)
    if st.min_snr_db is not None:
        if "snr_db" not in b.columns:
            raise SignalError("min_snr_db given, but the second events table has no snr_db column")
        counted = b["snr_db"].to_numpy(dtype=np.float64) >= st.min_snr_db

    err = xa[ia] - xb[ib]
    if "time_s" in a.columns and "time_s" in b.columns:
        err_ms = 1e3 * (a["time_s"].to_numpy(dtype=np.float64)[ia] - b["time_s"].to_numpy(dtype=np.float64)[ib])
    else:
        err_ms = np.full(ia.size, np.nan)
    tab = pd.DataFrame(
        {
            "index_a": ia,
            "index_b": ib,
            "cycle": np.floor(xb[ib] / 720.0).astype(np.int64),
            "crank_deg_a": np.mod(xa[ia], 720.0),
            "crank_deg_b": np.mod(xb[ib], 720.0),
            "error_deg": err,
            "error_ms": err_ms,
            "side_a": sa[ia],
            "side_b": sb[ib],
            "stroke": stroke_of(xb[ib]),
        }
    )
    tp = int(ia.size)
    fp = int(len(a) - tp)
    tp_counted = int(counted[ib].sum())
    fn = int(counted.sum() - tp_counted)
    precision = _ratio(tp, tp + fp)
    recall = _ratio(tp_counted, tp_counted + fn)
    if precision is None or recall is None:
        f1 = None
    else:
        f1 = 2.0 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
    sided = np.isin(sa[ia], ("TS", "ATS")) & np.isin(sb[ib], ("TS", "ATS"))
    valve_a, valve_b = _is_valve(a), _is_valve(b)
    label = _ratio(int((valve_a[ia] == valve_b[ib]).sum()), tp) if valve_a is not None and valve_b is not None else None
    strokes_b = stroke_of(np.mod(xb, 720.0))
    per_stroke = {}
    for s in ("power", "exhaust", "intake", "compression"):
        mine = counted & (strokes_b == s)
        per_stroke[s] = {
            "n": int(mine.sum()),
            "matched": int((mine & matched_b).sum()),
            "recall": _ratio(int((mine & matched_b).sum()), int(mine.sum())),
        }
    metrics: dict[str, Any] = {
        "tp": tp,
        "fp": fp,
        "fn": fn,
        "precision": precision,
        "recall": recall,
        "f1": f1,
        **_stats(err, "error_deg"),
        "bias_deg": float(np.mean(err)) if tp else None,
        **_stats(err_ms, "error_ms"),
        "side_agreement": _ratio(int((sa[ia][sided] == sb[ib][sided]).sum()), int(sided.sum())),
        "label_agreement": label,
        "n_a": int(len(a)),
        "n_b": int(len(b)),
        "n_b_counted": int(counted.sum()),
        "per_stroke": per_stroke,
        "tolerance_deg": st.tolerance_deg,
        "by_side": st.by_side,
        "min_snr_db": st.min_snr_db,
    }
    return MatchResult(tab, matched_a, matched_b, counted, st, metrics)


def class_recall(result: MatchResult, b: pd.DataFrame, column: str = "event_class") -> pd.DataFrame:
    """Per class of the second table's events (``b[column]``): in how many of
    the cycles it occurs it was matched.

    Returns
    -------
    DataFrame
        One row per class, in order of first appearance: ``column``,
        ``side``, ``crank_deg`` (mean angle in the cycle), ``n_cycles`` (cycles
        it occurs in), ``matched`` (cycles it was matched in),
        ``fraction_detected``, ``error_deg_median`` (median of a - b over its
        pairs, NaN without any).
    """
    cols = [column, "side", "crank_deg", "n_cycles", "matched", "fraction_detected", "error_deg_median"]
    if column not in b.columns:
        raise SignalError(f"the second events table has no {column!r} column to group its events by")
    if len(b) != result.matched_b.size:
        raise SignalError(f"the match was made with {result.matched_b.size} second-table events, not {len(b)}")
    if len(b) == 0:
        return pd.DataFrame(columns=cols)
    err = np.full(len(b), np.nan)
    err[result.pairs["index_b"].to_numpy(np.int64)] = result.pairs["error_deg"].to_numpy(float)
    tab = pd.DataFrame(
        {
            "cls": b[column].astype(str).to_numpy(),
            "side": _sides(b),
            "crank_deg": np.mod(_angles(b, "second"), 720.0),
            "cycle": np.floor(_angles(b, "second") / 720.0).astype(np.int64),
            "matched": result.matched_b,
            "err": err,
        }
    )
    rows = []
    for cls, g in tab.groupby("cls", sort=False):
        per_cycle = g.groupby("cycle")["matched"].any()
        rows.append(
            {
                column: cls,
                "side": g["side"].iat[0],
                "crank_deg": float(g["crank_deg"].mean()),
                "n_cycles": int(per_cycle.size),
                "matched": int(per_cycle.sum()),
                "fraction_detected": float(per_cycle.mean()),
                "error_deg_median": float(np.nanmedian(g["err"])) if g["err"].notna().any() else np.nan,
            }
        )
    return pd.DataFrame(rows, columns=cols)


def chance_coverage(b: pd.DataFrame, tolerance_deg: float = DEFAULT_TOLERANCE_DEG, *, by_side: bool = False) -> dict:
    """The fraction of the 720 deg cycle within ``tolerance_deg`` of an event
    of ``b`` (the angles of its events in the cycle, pooled over the
    cycles; per side with ``by_side``): the precision events at uniformly
    random angles would reach against ``b``.

    Returns
    -------
    dict
        ``all`` and, with ``by_side``, ``TS`` and ``ATS``: fractions in [0, 1].
    """
    st = MatchSettings(float(tolerance_deg))
    a = np.mod(_angles(b, "second"), 720.0) if len(b) else np.zeros(0)
    sides = _sides(b)

    def covered(x: np.ndarray) -> float:
        if x.size == 0:
            return 0.0
        lo, hi = np.sort(x) - st.tolerance_deg, np.sort(x) + st.tolerance_deg
        # the union of the windows on the circle: unwrap by one period on either side, clip to [0, 720)
        lo = np.concatenate([lo - 720.0, lo, lo + 720.0])
        hi = np.concatenate([hi - 720.0, hi, hi + 720.0])
        order = np.argsort(lo, kind="stable")
        lo, hi = np.clip(lo[order], 0.0, 720.0), np.clip(hi[order], 0.0, 720.0)
        run_hi = np.maximum.accumulate(hi)
        starts = np.concatenate([[True], lo[1:] > run_hi[:-1]])
        group = np.cumsum(starts) - 1
        g_lo = lo[starts]
        g_hi = np.zeros(g_lo.size)
        np.maximum.at(g_hi, group, hi)
        return float(np.sum(g_hi - g_lo) / 720.0)

    out = {"all": covered(a)}
    if by_side:
        for s in ("TS", "ATS"):
            out[s] = covered(a[(sides == s) | (sides == "both")])
    return out
