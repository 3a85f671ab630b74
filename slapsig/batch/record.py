"""The record a batch keeps in each recording's folder, by which a rerun
knows whether the folder is complete and up to date.

``batch_record.json`` holds the recording's resolved path, the settings it
was processed with (task, channel map, the validation's settings, slapsig
version), the sha256 of every input file (the recording, the channel map,
the engine spec, structure files), the size of every file written, and the
recording's row of ``batch.csv`` with its recurring events (so that a
skipped recording still has its row and its trend points without being
read again).  The record is written last, after the folder's files moved
into place (:mod:`slapsig.output`, whose manifest does not list it and
leaves it alone): a folder without one was not finished by a batch.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from slapsig.io.raw import sha256_of

__all__ = ["RECORD", "current_record", "write_record", "file_sizes"]

#: File name of the record in each recording's folder.
RECORD = "batch_record.json"
_KIND = "slapsig batch record"
_FORMAT = 1


def file_sizes(folder: Path) -> dict[str, int]:
    """Size in bytes of every file in ``folder`` but the record and slapsig.output's
    bookkeeping (manifest, lock), by name."""
    return {
        p.name: p.stat().st_size
        for p in sorted(folder.iterdir())
        if p.is_file() and p.name != RECORD and not p.name.startswith(".slapsig")
    }


def _read(folder: Path) -> dict[str, Any] | None:
    try:
        rec = json.loads((folder / RECORD).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return rec if isinstance(rec, dict) and rec.get("kind") == _KIND and rec.get("format") == _FORMAT else None


def current_record(folder: Path, recording: str, settings: dict[str, Any]) -> dict[str, Any] | None:
    """The folder's record when its outputs are complete and up to date for
    ``recording`` processed with ``settings``, else None.

    Up to date: the same recording path and settings, every input file
    still has the sha256 recorded, and every file written is there with its
    size.
    """
    rec = _read(folder)
    if rec is None or rec.get("recording") != recording or rec.get("settings") != settings:
        return None
    for name, size in (rec.get("files") or {}).items():
        p = folder / name
        if not p.is_file() or p.stat().st_size != size:
            return None
    for inp in rec.get("inputs") or []:
        p = Path(inp["file"])
        if not p.is_file() or sha256_of(p) != inp["sha256"]:
            return None
    return rec


def write_record(
    folder: Path,
    recording: str,
    settings: dict[str, Any],
    inputs: list[dict[str, str]],
    row: dict[str, Any],
    clusters: list[dict[str, Any]],
) -> None:
    """Write the record of a finished folder (temporary file, then rename)."""
    from slapsig.output import write_json

    rec = {
        "kind": _KIND,
        "format": _FORMAT,
        "recording": recording,
        "settings": settings,
        "inputs": inputs,
        "files": file_sizes(folder),
        "row": row,
        "clusters": clusters,
    }
    tmp = folder / f".{RECORD}.{os.getpid()}.tmp"
    write_json(tmp, rec)
    os.replace(tmp, folder / RECORD)
