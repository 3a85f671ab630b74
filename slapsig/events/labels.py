"""Valve labels: events at the engine's valve timing.

An event within ``tolerance_deg`` of a valve event of the engine spec (IVO,
IVC, EVO, EVC; crank angle in the cycle, modulo 720) and heard alike on
both sides (accelerometer levels within ``max_ratio_db``: a valve seats on
the head, on the cylinder axis, and reaches both sides of the block alike,
while a slap strikes one side) is ``valve-coincident``; every other event is
``slap``.  The spec timings are nominal ("about", seed 004 section 8.1) and
seating impacts follow them by a few degrees.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["valve_labels"]


def valve_labels(
    crank_deg: np.ndarray,
    valves: Mapping[str, float],
    tolerance_deg: float = 5.0,
    *,
    ratio_db: np.ndarray | None = None,
    max_ratio_db: float = np.inf,
) -> tuple[np.ndarray, np.ndarray]:
    """Label crank angles near a valve event (module notes).

    Parameters
    ----------
    crank_deg : ndarray
        Angles (any unwrapping; taken modulo 720).
    valves : mapping of str to float
        Valve events, deg.
    tolerance_deg : float
        Largest distance to a valve event.
    ratio_db : ndarray, optional
        TS over ATS level of each event (NaN where unknown: not checked).
    max_ratio_db : float
        Largest ``|ratio_db|`` of a valve-coincident event.

    Returns
    -------
    label : ndarray of str
        ``"valve-coincident"`` or ``"slap"`` (``"slap"`` where the angle is
        unknown).
    valve : ndarray of str
        Name of the nearest valve event within tolerance, else ``""``.
    """
    a = np.asarray(crank_deg, dtype=np.float64)
    label = np.full(a.shape, "slap", dtype=object)
    valve = np.full(a.shape, "", dtype=object)
    if not valves or a.size == 0:
        return label, valve
    names = list(valves)
    ang = np.array([valves[k] for k in names], dtype=np.float64)
    d = np.abs((a[:, None] - ang[None, :] + 360.0) % 720.0 - 360.0)
    j = np.argmin(d, axis=1)
    near = np.isfinite(a) & (d[np.arange(a.size), j] <= tolerance_deg)
    if ratio_db is not None:
        r = np.asarray(ratio_db, dtype=np.float64)
        near &= ~(np.abs(r) > max_ratio_db)  # NaN passes
    label[near] = "valve-coincident"
    valve[near] = np.array(names, dtype=object)[j[near]]
    return label, valve
