"""The one events table shared by detected, predicted and reference events.

DESIGN.md, Events table: one row per event with

=============  =====  ==========================================================
column         unit   meaning
=============  =====  ==========================================================
cycle          -      engine cycle: ``floor(unwrapped angle / 720)``; cycle 0 is
                      the cycle the recording starts in
time_s         s      onset in the recording's time (predicted events: placed on
                      the recording's own cycles through its crank angle)
crank_deg      deg    onset angle within ``cycle``, in [0, 720); 0 = firing TDC
channel        -      channel (detected), model trace (predicted) or empty
side           -      ``TS``, ``ATS``, ``both`` (a reference valve event heard on
                      both sides) or empty (not attributed)
peak_freq_hz   Hz     frequency of the CWT power maximum (seed 004 eqs 18-19)
power_db       dB     peak power; its reference is in ``power_ref``
snr_db         dB     peak over the noise estimate of the channel
duration_ms    ms     onset until the band-passed envelope is 20 dB below its maximum
label          -      ``slap``, ``valve-coincident``, ...
source         -      ``detected``, ``predicted`` or ``reference``
method         -      how the event was found (predicted: the model's method)
power_ref      -      what ``power_db`` is relative to (e.g. ``1 um/s^2``)
crank_deg_unwrapped deg  ``720 cycle + crank_deg``
=============  =====  ==========================================================

Tables may carry further columns after these (the detector's attribution,
the reference's kind and amplitude, ...).  :func:`to_events_table` brings any
table with either ``cycle`` and ``crank_deg`` or an unwrapped ``crank_deg``
into this form without changing the input.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from slapsig.errors import SignalError

__all__ = ["SCHEMA_COLUMNS", "COLUMN_UNITS", "SOURCES", "to_events_table", "stroke_of"]

#: The columns every events table starts with, in this order.
SCHEMA_COLUMNS: tuple[str, ...] = (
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
)

#: Unit of each schema column ("-" for none).
COLUMN_UNITS: dict[str, str] = {
    "cycle": "-",
    "time_s": "s",
    "crank_deg": "deg",
    "channel": "-",
    "side": "-",
    "peak_freq_hz": "Hz",
    "power_db": "dB",
    "snr_db": "dB",
    "duration_ms": "ms",
    "label": "-",
    "source": "-",
    "method": "-",
    "power_ref": "-",
    "crank_deg_unwrapped": "deg",
}

#: Values of the ``source`` column.
SOURCES = ("detected", "predicted", "reference")

_TEXT = ("channel", "side", "label", "source", "method", "power_ref")

#: The four strokes of a cycle (DESIGN.md, Conventions), by their start angle.
STROKES = (("power", 0.0), ("exhaust", 180.0), ("intake", 360.0), ("compression", 540.0))


def stroke_of(crank_deg: np.ndarray | float) -> np.ndarray:
    """The stroke (``power``, ``exhaust``, ``intake``, ``compression``) of angles in the cycle."""
    a = np.mod(np.asarray(crank_deg, dtype=np.float64), 720.0)
    names = np.array([s for s, _ in STROKES])
    return names[np.minimum((a // 180.0).astype(np.int64), 3)]


def to_events_table(events: pd.DataFrame, source: str, *, method: str | None = None) -> pd.DataFrame:
    """A copy of ``events`` in the schema above, with ``source`` set.

    ``crank_deg`` is taken as unwrapped where there is no ``cycle`` column or
    where it lies outside [0, 720); the cycle and the angle within it are then
    derived from it.  Missing schema columns are added (NaN, or empty text).

    Raises
    ------
    SignalError
        ``source`` is not one of :data:`SOURCES`, or the table has no
        ``crank_deg``.
    """
    if source not in SOURCES:
        raise SignalError(f"events source {source!r}: expected one of {', '.join(SOURCES)}")
    if "crank_deg" not in events.columns:
        raise SignalError(
            f"events table without a crank_deg column (columns: {', '.join(map(str, events.columns)) or 'none'}); "
            "give each event's crank angle"
        )
    ev = events.copy()
    a = ev["crank_deg"].to_numpy(dtype=np.float64)
    if "crank_deg_unwrapped" in ev.columns:
        unwrapped = ev["crank_deg_unwrapped"].to_numpy(dtype=np.float64)
    elif "cycle" in ev.columns and len(ev) and np.all((a >= 0.0) & (a < 720.0)):
        unwrapped = 720.0 * ev["cycle"].to_numpy(dtype=np.float64) + a
    else:
        unwrapped = a
    cycle = np.floor(unwrapped / 720.0)
    ev["cycle"] = cycle.astype(np.int64) if len(ev) else pd.Series(dtype=np.int64)
    ev["crank_deg"] = unwrapped - 720.0 * cycle
    ev["crank_deg_unwrapped"] = unwrapped
    ev["source"] = source
    if method is not None:
        ev["method"] = method
    for col in SCHEMA_COLUMNS:
        if col not in ev.columns:
            ev[col] = "" if col in _TEXT else np.nan
    for col in _TEXT:
        ev[col] = ev[col].fillna("").astype(str)
    rest = [c for c in ev.columns if c not in SCHEMA_COLUMNS]
    return ev[list(SCHEMA_COLUMNS) + rest].reset_index(drop=True)
