"""Reading event tables from files: slapsig's own CSVs (events.csv,
predicted_events.csv, the demo's demo_events.csv) and ground-truth JSON
(``{"events": [...]}`` as in the shared detection cases, or a list)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pandas as pd

from slapsig.errors import FileFormatError, SignalError
from slapsig.events.schema import to_events_table

__all__ = ["read_events"]


def _from_json(path: Path) -> pd.DataFrame:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise FileFormatError(f"{path}: not a readable JSON file ({' '.join(str(exc).split())})") from None
    rows = data.get("events") if isinstance(data, dict) else data
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise FileFormatError(f"{path}: expected a list of events or an object with an 'events' list")
    ev = pd.DataFrame(rows)
    if "kind" in ev.columns and "label" not in ev.columns:
        ev["label"] = ev["kind"].map(lambda k: "valve-coincident" if str(k).lower() == "valve" else str(k))
    return ev


def _from_csv(path: Path) -> pd.DataFrame:
    try:
        return pd.read_csv(path, comment="#")
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise FileFormatError(f"{path}: not a readable CSV events table ({' '.join(str(exc).split())})") from None


def read_events(path: str | os.PathLike[str], source: str = "reference") -> pd.DataFrame:
    """An events table from ``path`` (CSV or JSON) in the events schema,
    :func:`slapsig.events.schema.to_events_table`, with ``source`` set.

    Raises
    ------
    FileFormatError
        Missing, unreadable, or not an events table (no ``crank_deg``).
    """
    p = Path(path)
    if not p.is_file():
        raise FileFormatError(f"{p}: no such events file; give an events CSV or a ground-truth JSON")
    ev = _from_json(p) if p.suffix.lower() == ".json" else _from_csv(p)
    try:
        return to_events_table(ev, source)
    except SignalError as exc:
        raise FileFormatError(f"{p}: {exc}") from None
