"""CSV/TSV exports: delimited text with a time column or a given sample rate.

Detected from the first lines of the file:

- the delimiter (tab, ``;``, ``,``, ``|`` or white space: the one that splits
  every line into the same number of fields, more than one);
- the decimal separator (``,`` with ``;``/tab/space delimiters when numbers
  are written ``1,25``);
- comment lines at the top (``#``, ``%`` or ``//``), kept as file properties;
- a header row of channel names, with units written ``acc_ts [m/s^2]`` or
  ``acc_ts (g)``, as a suffix (``force_N``, ``accel_ms2``, ``p_bar``:
  :data:`UNIT_SUFFIXES`; the column keeps its whole name), or in a second
  row of units;
- no header at all: columns are then named by their 1-based number, which
  is what a channel map's ``source`` (and ``[recording] time``) give.

The time base is the ``time`` column (a header named ``time``, ``t``,
``time_s``, ``Time [ms]`` ... or the one the map names, converted from its
unit to s), which must increase strictly and uniformly; or
``sample_rate_hz``.  The samples are read by pandas' C parser.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from model.units import UnitError, parse_unit
from slapsig.errors import FileFormatError
from slapsig.io.raw import RawChannel, RawFile, check_file, nice_rate, rate_from_times

__all__ = ["read_delimited", "sniff", "suffix_unit", "UNIT_SUFFIXES"]

_HEAD_BYTES = 256 * 1024
_COMMENTS = ("#", "%", "//")
_TIME_NAMES = {"time", "t", "time_s", "times", "zeit", "x_value", "timestamp", "time_sec", "seconds", "sec", "s"}
_UNIT_IN_NAME = re.compile(r"^(?P<name>.*?)\s*(?:\[(?P<u1>[^\]]*)\]|\((?P<u2>[^)]*)\))\s*$")
_COMPLEX = re.compile(r"^\(?[-+]?[\d.]+([eE][-+]?\d+)?[-+][\d.]+([eE][-+]?\d+)?j\)?$")
_NUMBER = re.compile(r"^[-+]?(\d+([.,]\d*)?|[.,]\d+)([eE][-+]?\d+)?$|^[-+]?(nan|NaN|inf|Inf)$")


@dataclass(frozen=True)
class _Layout:
    delimiter: str  # the separator (regex r"\s+" for white space)
    decimal: str
    comments: tuple[str, ...]
    skip: int  # lines before the first data row
    names: list[str] | None  # header names (units stripped), or None
    units: list[str]
    raw_header: list[str] | None


#: Unit suffixes of column names (``force_N``, ``accel_ms2``, ``p_bar``,
#: ``mic_Pa``, ``t_ms``), as loggers and scripts write them, and the unit
#: each stands for.  Case matters (``mPa`` is not ``MPa``); only these are
#: read, so that ``acc_ts`` (thrust side) or ``cyl_p`` stay names.
UNIT_SUFFIXES: dict[str, str] = {
    **{u: u for u in ("N", "kN", "Pa", "kPa", "MPa", "hPa", "bar", "mbar", "psi", "g", "V", "mV", "uV", "pC")},
    **{u: u for u in ("s", "ms", "us", "Hz", "rpm", "deg", "degC")},
    "ms2": "m/s^2",
    "mps2": "m/s^2",
    "m_s2": "m/s^2",
    "mss": "m/s^2",
    "mps": "m/s",
    "m_s": "m/s",
    "mm_s": "mm/s",
    "mmps": "mm/s",
    "pa": "Pa",
    "kpa": "kPa",
}


def suffix_unit(name: str) -> tuple[str, str]:
    """``(base, unit)`` of a column name that ends in a unit suffix
    (:data:`UNIT_SUFFIXES`, after ``_`` or a space), else ``(name, "")``."""
    text = name.strip()
    for sep in ("_", " "):
        parts = text.split(sep)
        for k in (2, 1):  # "accel_m_s2" before "accel_m_s2".split()[-1]
            if len(parts) > k:
                tail = "_".join(parts[-k:])
                base = sep.join(parts[:-k]).strip()
                if tail in UNIT_SUFFIXES and base:
                    return base, UNIT_SUFFIXES[tail]
    return text, ""


def _read_head(path: Path) -> list[str]:
    with open(path, "rb") as f:
        data = f.read(_HEAD_BYTES)
    if b"\x00" in data[:4096]:
        raise FileFormatError(f"{path}: binary content, not delimited text (CSV/TSV)")
    for enc in ("utf-8-sig", "latin-1"):
        try:
            text = data.decode(enc)
            break
        except UnicodeDecodeError:
            continue
    lines = text.splitlines()
    if len(data) == _HEAD_BYTES and lines:
        lines = lines[:-1]  # the last line may be cut off
    return lines


def _split(line: str, delim: str) -> list[str]:
    if delim == r"\s+":
        return line.split()
    return [f.strip().strip('"') for f in line.split(delim)]


def _is_number(s: str, decimal: str) -> bool:
    s = s.strip()
    if decimal == "," and "." in s and "," not in s and not re.search(r"[eE]", s):
        return bool(_NUMBER.match(s))
    return bool(_NUMBER.match(s))


def _unit_ok(u: str) -> bool:
    try:
        parse_unit(u)
        return True
    except UnitError:
        return False


def sniff(path: str | os.PathLike[str]) -> _Layout:
    """Detect delimiter, decimal separator, comments, header and units row."""
    p = Path(path)
    lines = _read_head(p)
    comments = []
    i = 0
    while i < len(lines) and (not lines[i].strip() or lines[i].lstrip().startswith(_COMMENTS)):
        if lines[i].strip():
            comments.append(lines[i].strip())
        i += 1
    body = [ln for ln in lines[i : i + 60] if ln.strip()]
    if not body:
        raise FileFormatError(f"{p}: no rows of data (only {'comments' if comments else 'blank lines'})")
    data_rows = body[2:32] if len(body) > 3 else body
    delim = None
    for cand in ("\t", ";", ",", "|", r"\s+"):
        counts = {len(_split(ln, cand)) for ln in data_rows}
        if len(counts) == 1 and counts.pop() > 1:
            delim = cand
            break
    if delim is None:  # one column, or ragged lines: one column is still a valid file
        delim = ","
    decimal = "."
    if delim != ",":
        sample = [f for ln in body[1:30] for f in _split(ln, delim)]
        if any(re.fullmatch(r"[-+]?\d+,\d+([eE][-+]?\d+)?", f) for f in sample) and not any(
            re.fullmatch(r"[-+]?\d*\.\d+([eE][-+]?\d+)?", f) for f in sample
        ):
            decimal = ","

    def numeric_row(fields: list[str]) -> bool:
        vals = [f for f in fields if f != ""]
        return bool(vals) and all(_is_number(f, decimal) for f in vals)

    first = _split(body[0], delim)
    if all(_COMPLEX.match(f) for f in first if f) and any("j" in f for f in first):
        raise FileFormatError(f"{p}: the values are complex numbers (a frequency response?), not a time recording")
    skip_lines = i  # comment/blank lines before the first row
    if numeric_row(first):
        return _Layout(delim, decimal, tuple(comments), skip_lines, None, [""] * len(first), None)
    names, units = [], []
    for f in first:
        m = _UNIT_IN_NAME.match(f)
        u = (m.group("u1") if m and m.group("u1") is not None else m.group("u2")) if m else None
        if m and u is not None and (u.strip() == "" or _unit_ok(u.strip())):
            names.append(m.group("name").strip())
            units.append(u.strip())
        else:
            names.append(f)
            units.append(suffix_unit(f)[1])
    # skip = lines to drop before data in the raw file (comments, blanks, header, units row)
    header_line = lines.index(body[0], i)
    skip = header_line + 1
    if len(body) > 1:
        second = _split(body[1], delim)
        if not numeric_row(second) and all(_unit_ok(f) for f in second if f):
            # a row of units under the names
            units = [(s or u) for s, u in zip(second + [""] * len(names), units, strict=False)]
            skip = lines.index(body[1], header_line + 1) + 1
    return _Layout(delim, decimal, tuple(comments), skip, names, units, first)


def _column_index(layout: _Layout, key: str | int, n_cols: int, path: Path, what: str) -> int:
    if isinstance(key, int) or (isinstance(key, str) and key.isdigit() and layout.names is None):
        k = int(key)
        if not 1 <= k <= n_cols:
            raise FileFormatError(f"{path}: {what} column {k} does not exist; the file has {n_cols} columns")
        return k - 1
    names = layout.names or []
    for j, nm in enumerate(names):
        if key == nm or (layout.raw_header and key == layout.raw_header[j]):
            return j
    raise FileFormatError(
        f"{path}: no {what} column {key!r}; columns: {', '.join(repr(n) for n in names) or f'1..{n_cols}'}"
    )


def _show(d: str) -> str:
    return {"\t": "tab", r"\s+": "white space"}.get(d, repr(d))


def _n_data_fields(path: Path, layout: _Layout) -> int:
    lines = _read_head(path)[layout.skip : layout.skip + 5]
    rows = [ln for ln in lines if ln.strip()]
    return len(_split(rows[0], layout.delimiter)) if rows else len(layout.units)


def read_delimited(
    path: str | os.PathLike[str],
    *,
    time: str | int | None = None,
    sample_rate_hz: float | None = None,
    usecols: list[str | int] | None = None,
    delimiter: str | None = None,
    decimal: str | None = None,
) -> RawFile:
    """Read a CSV/TSV file.

    Parameters
    ----------
    path : path-like
    time : str or int, optional
        The time column (header name or 1-based number); default: a column
        named like ``time``.
    sample_rate_hz : float, optional
        Sample rate when there is no time column (time then starts at 0).
    usecols : list, optional
        Sources wanted (names or 1-based numbers); others are not parsed.
    delimiter, decimal : str, optional
        Override the detected ones.

    Raises
    ------
    FileFormatError
        Empty file, no numeric rows, a non-numeric value (row and column
        named), no time base, a time column that is not increasing or
        uniform.
    """
    import pandas as pd

    p = check_file(path)
    layout = sniff(p)
    if delimiter is not None or decimal is not None:
        layout = _Layout(
            delimiter or layout.delimiter,
            decimal or layout.decimal,
            layout.comments,
            layout.skip,
            layout.names,
            layout.units,
            layout.raw_header,
        )
    n_cols = len(layout.units)
    if layout.names is not None and len(layout.names) != _n_data_fields(p, layout):
        raise FileFormatError(
            f"{p}: the header has {len(layout.names)} fields but the rows have {_n_data_fields(p, layout)} "
            f"(delimiter {_show(layout.delimiter)}); fix the header or give delimiter="
        )
    names = layout.names or [str(k + 1) for k in range(n_cols)]

    # time base
    t_idx: int | None = None
    if time is not None:
        t_idx = _column_index(layout, time, n_cols, p, "time")
    elif layout.names is not None and sample_rate_hz is None:
        for j, nm in enumerate(layout.names):
            base = suffix_unit(nm)[0] if layout.units[j] else nm
            if nm.strip().lower().replace(" ", "_") in _TIME_NAMES or (
                layout.units[j] and base.strip().lower() in _TIME_NAMES
            ):
                t_idx = j
                break
    if t_idx is None and sample_rate_hz is None:
        raise FileFormatError(
            f"{p}: no time column found (columns: {', '.join(repr(n) for n in names[:12])}); say which column "
            "is time with [recording] time = <name or number> in the channel map, or give sample_rate_hz"
        )
    wanted: list[int] | None = None
    if usecols:
        try:
            wanted = sorted(
                {_column_index(layout, k, n_cols, p, "channel") for k in usecols}
                | ({t_idx} if t_idx is not None else set())
            )
        except FileFormatError:
            wanted = None  # an unknown source is reported with the list of channels, later
    sep = layout.delimiter
    try:
        df = pd.read_csv(
            p,
            sep=sep,
            decimal=layout.decimal,
            header=None,
            skiprows=layout.skip,
            usecols=wanted,
            engine="c",
            skip_blank_lines=True,
            comment=None,
            encoding="utf-8-sig",
            encoding_errors="replace",
            skipinitialspace=True,
            quotechar='"',
            on_bad_lines="error",
            low_memory=False,
        )
    except pd.errors.EmptyDataError:
        raise FileFormatError(f"{p}: no numeric rows under the header") from None
    except (pd.errors.ParserError, ValueError) as e:
        raise FileFormatError(f"{p}: cannot parse as delimited text ({str(e).strip()})") from None
    if df.shape[0] == 0:
        raise FileFormatError(f"{p}: no numeric rows under the header")
    cols: dict[int, np.ndarray] = {}
    for c in df.columns:
        j = int(c)
        s = df[c]
        if s.dtype.kind not in "fiub":
            num = pd.to_numeric(
                s.astype(str).str.strip().str.replace(layout.decimal, ".", regex=False) if layout.decimal != "." else s,
                errors="coerce",
            )
            bad = num.isna() & s.notna() & (s.astype(str).str.strip() != "")
            if bad.any():
                r = int(np.flatnonzero(bad.to_numpy())[0])
                if num.notna().sum() == 0:
                    raise FileFormatError(f"{p}: no numeric rows in column {names[j]!r} (first value {s.iloc[r]!r})")
                raise FileFormatError(
                    f"{p}: row {layout.skip + r + 1}, column {names[j]!r}: {str(s.iloc[r])!r} is not a number"
                )
            s = num
        cols[j] = np.ascontiguousarray(s.to_numpy(dtype=np.float64))
    # a trailing delimiter gives an unnamed, empty last column
    for j in list(cols):
        if np.isnan(cols[j]).all() and (layout.names is None or not layout.names[j].strip()):
            del cols[j]

    if sample_rate_hz is not None:
        fs, t0 = nice_rate(float(sample_rate_hz)), 0.0
    else:
        assert t_idx is not None
        tu = layout.units[t_idx] or "s"
        try:
            unit = parse_unit(tu)
        except UnitError:
            unit = parse_unit("s")
        if unit.si != "s":
            raise FileFormatError(f"{p}: time column {names[t_idx]!r} is in {tu!r}, not a unit of time")
        fs, t0 = rate_from_times(cols[t_idx] * unit.factor, f"{p}: time column {names[t_idx]!r}")
    chans = []
    for j, arr in cols.items():
        if j == t_idx:
            continue
        arr.setflags(write=False)
        from slapsig.io.recording import ArraySource

        nm = names[j] if names[j].strip() else str(j + 1)
        aliases = tuple(a for a in {str(j + 1), (layout.raw_header or [""] * n_cols)[j]} if a and a != nm)
        chans.append(
            RawChannel(
                source=nm,
                name=nm if layout.names is not None else f"col{j + 1}",
                unit=layout.units[j],
                fs=fs,
                t0=t0,
                data=ArraySource(arr),
                aliases=aliases,
            )
        )
    props: dict[str, Any] = {"delimiter": "whitespace" if sep == r"\s+" else sep, "decimal": layout.decimal}
    if layout.comments:
        props["comments"] = list(layout.comments)
    if t_idx is not None and sample_rate_hz is None:
        props["time_column"] = names[t_idx]
    return RawFile(p, "csv", chans, props, {})
