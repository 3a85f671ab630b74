"""Universal File Format dataset 58 time records, through pyuff (extra ``slapsig[uff]``).

ASCII and binary (58b) files both work.  Every dataset 58 holding a real,
evenly spaced time response (function type 1, or a general/unknown type 0
with a time abscissa) becomes a channel named after its response entity
(``"Mic 01"``); its rate is 1 / ``abscissa_inc`` (snapped to the integer
rate the 6-digit ASCII increment stands for) and its unit the ordinate's
unit label.  Other records (FRFs, spectra, other datasets) are skipped with
the reason; mobility work reads FRF records itself.
"""

from __future__ import annotations

import collections
import os
from typing import Any

import numpy as np

from model.units import UnitError, parse_unit
from slapsig.errors import FileFormatError, MissingDependencyError
from slapsig.io.raw import RawChannel, RawFile, check_file, nice_rate, rate_from_times
from slapsig.io.recording import ArraySource

__all__ = ["read_uff"]

_FUNC_TYPES = {
    0: "general",
    1: "time response",
    2: "auto spectrum",
    3: "cross spectrum",
    4: "frequency response function",
    5: "transmissibility",
    6: "coherence",
    9: "power spectral density",
    12: "spectrum",
}


def _label(v: Any) -> str:
    s = str(v or "").strip()
    return "" if s.upper() == "NONE" else s


def read_uff(path: str | os.PathLike[str]) -> RawFile:
    """Read the time records (dataset 58) of a UFF file.

    Raises
    ------
    MissingDependencyError
        pyuff is not installed.
    FileFormatError
        Unreadable file, or no dataset 58 time record in it.
    """
    p = check_file(path)
    try:
        import pyuff
    except ImportError:
        raise MissingDependencyError(f"reading the UFF file {p} needs pyuff: pip install 'slapsig[uff]'") from None
    try:
        uff = pyuff.UFF(str(p))
        types = list(uff.get_set_types())
        sets = uff.read_sets() if types else []
    except Exception as e:
        raise FileFormatError(f"{p}: not a readable UFF file (pyuff: {str(e).strip() or type(e).__name__})") from e
    if isinstance(sets, dict):
        sets = [sets]
    if not sets:
        raise FileFormatError(f"{p}: no UFF datasets found (empty or not a universal file)")
    found = []
    skipped: dict[str, str] = {}
    for k, d in enumerate(sets):
        ent = _label(d.get("rsp_ent_name")) or _label(d.get("id1")) or f"record {k + 1}"
        key = f"{ent} ({k + 1})"
        if d.get("type") != 58:
            skipped[key] = f"dataset {d.get('type')} is not a dataset 58 function record"
            continue
        ft = int(d.get("func_type", 0))
        x_lab = _label(d.get("abscissa_axis_units_lab")) or "s"
        try:
            x_unit = parse_unit(x_lab)
        except UnitError:
            x_unit = None
        if ft not in (0, 1) or x_unit is None or x_unit.si != "s":
            skipped[key] = f"it is a {_FUNC_TYPES.get(ft, f'type {ft}')} record over {x_lab!r}, not a time record"
            continue
        y = np.asarray(d["data"])
        if np.iscomplexobj(y):
            skipped[key] = "its values are complex, not a time record"
            continue
        if y.size < 2:
            skipped[key] = f"it holds {y.size} sample(s)"
            continue
        if int(d.get("abscissa_spacing", 1)) == 1:
            inc = float(d["abscissa_inc"]) * x_unit.factor
            if not (np.isfinite(inc) and inc > 0):
                skipped[key] = f"its abscissa increment {d['abscissa_inc']!r} is not positive"
                continue
            fs, t0 = nice_rate(1.0 / inc), float(d.get("abscissa_min", 0.0)) * x_unit.factor
        else:
            fs, t0 = rate_from_times(
                np.asarray(d["x"], dtype=np.float64) * x_unit.factor, f"{p}: record {k + 1} ({ent}) abscissa"
            )
        arr = np.ascontiguousarray(y, dtype=np.float64)
        arr.setflags(write=False)
        props = {
            kk: (v if isinstance(v, (str, int, float)) else str(v))
            for kk, v in d.items()
            if kk not in ("data", "x") and not isinstance(v, np.ndarray)
        }
        found.append((k, ent, _label(d.get("ordinate_axis_units_lab")), fs, t0, arr, props))
    if not found and not skipped:
        raise FileFormatError(f"{p}: no dataset 58 time records in this UFF file")
    counts = collections.Counter(ent for _, ent, *_ in found)
    chans = []
    for k, ent, unit, fs, t0, arr, props in found:
        src = ent if counts[ent] == 1 else f"{ent} ({k + 1})"
        chans.append(
            RawChannel(
                source=src,
                name=src,
                unit=unit,
                fs=fs,
                t0=t0,
                data=ArraySource(arr),
                aliases=(str(k + 1),),
                properties=props,
            )
        )
    return RawFile(p, "uff", chans, {"datasets": [int(t) for t in types]}, skipped)
