"""FRF files and impact-hit arrays for mobility work.

- UFF 58 FRF records (function type 4) via pyuff (extra ``uff``); the
  ordinate type (8 displacement, 11 velocity, 12 acceleration over 13 force)
  gives the kind; values are taken as SI (UFF files carry their units in a
  type-164 record, which pyuff does not apply).
- Text FRFs: one complex value per line in Python notation (``(a+bj)``, as
  the pyuff examples' ``meas_point_*.txt``; the frequency step must be
  given), or three columns ``freq_hz, re, im`` (comma, semicolon, tab or
  space separated, ``#`` comments).
- Impact-hit arrays (``.npy`` of shape (3, N): time in s, force in N,
  response in SI, as pyFRF's example measurements), loaded as a Recording
  with channels ``force`` and ``acceleration`` (or ``velocity``).  Other
  time-record formats go through ``slapsig.read``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from slapsig.errors import FileFormatError, MissingDependencyError
from slapsig.io.raw import sha256_of
from slapsig.io.recording import Channel, Recording, RecordingMeta
from slapsig.mobility.conversions import KINDS
from slapsig.mobility.frequency import Frequency
from slapsig.mobility.frf import FRF

__all__ = ["read_frf_file", "is_frf_file", "load_hit_array", "UFF_KINDS"]

#: UFF 58 ordinate specific data types -> FRF kind (denominator 13 = force).
UFF_KINDS = {8: "receptance", 11: "mobility", 12: "accelerance"}
_UFF_SUFFIXES = (".uff", ".unv", ".uf")
_TEXT_SUFFIXES = (".txt", ".csv", ".tsv", ".dat", ".frf")


def _pyuff():
    try:
        import pyuff
    except ImportError:
        raise MissingDependencyError("reading UFF files needs pyuff: pip install 'slapsig[uff]'") from None
    return pyuff


def _uff_sets(path: Path) -> list[dict]:
    pyuff = _pyuff()
    try:
        uff = pyuff.UFF(str(path))
        types = list(uff.get_set_types())
        if 58 not in types:
            return []
        sets = uff.read_sets([i for i, t in enumerate(types) if t == 58])
    except (ValueError, IndexError, KeyError, OSError, TypeError) as exc:
        raise FileFormatError(f"{path}: not a readable universal file ({type(exc).__name__}: {exc})") from None
    return [sets] if isinstance(sets, dict) else list(sets)


def is_frf_file(path: str | os.PathLike[str]) -> bool:
    """True for an FRF file (UFF with FRF records, or a text FRF); False for
    time records (read those with ``slapsig.read``)."""
    p = Path(path)
    suf = p.suffix.lower()
    if suf in _UFF_SUFFIXES:
        return any(int(s.get("func_type", 0)) == 4 for s in _uff_sets(p))
    return suf in _TEXT_SUFFIXES and _looks_like_text_frf(p)


def _looks_like_text_frf(p: Path) -> bool:
    """Complex values in Python notation, or a first (header) line naming a
    frequency column (freq_hz, re, im); a numeric CSV without either is a
    time record."""
    try:
        with open(p, encoding="utf-8", errors="replace") as fh:
            for line in fh:
                s = line.strip()
                if not s:
                    continue
                low = s.lstrip("#").strip().lower()
                if low.startswith(("freq", "f_hz", "frequency")):
                    return True
                if s.startswith("#"):
                    continue
                return "j" in s and _parse_complex(s) is not None
    except OSError:
        return False
    return False


def _parse_complex(token: str) -> complex | None:
    try:
        return complex(token.replace(" ", ""))
    except ValueError:
        return None


def read_frf_file(
    path: str | os.PathLike[str], *, df_hz: float | None = None, f0_hz: float = 0.0, kind: str | None = None
) -> list[FRF]:
    """Read the FRFs of a UFF 58 or text file.

    Parameters
    ----------
    path : path
    df_hz, f0_hz : float
        Frequency step and first frequency in Hz for text files holding only
        complex values (required there: the file does not say).
    kind : str, optional
        ``"receptance"``, ``"mobility"`` or ``"accelerance"``; required for
        text files and for UFF records without an ordinate type.

    Raises
    ------
    FileFormatError
        Missing, empty or unparseable file; no FRF records.
    MissingDependencyError
        pyuff not installed, for UFF files.
    """
    p = Path(path)
    if not p.is_file():
        raise FileFormatError(f"{p}: no such file")
    if p.stat().st_size == 0:
        raise FileFormatError(f"{p}: the file is empty")
    if kind is not None and kind not in KINDS:
        raise FileFormatError(f"FRF kind {kind!r}: expected one of {', '.join(KINDS)}")
    if p.suffix.lower() in _UFF_SUFFIXES:
        return _read_uff_frf(p, kind)
    return [_read_text_frf(p, df_hz=df_hz, f0_hz=f0_hz, kind=kind)]


def _read_uff_frf(p: Path, kind: str | None) -> list[FRF]:
    out = []
    for s in _uff_sets(p):
        if int(s.get("func_type", 0)) != 4:
            continue
        k = UFF_KINDS.get(int(s.get("ordinate_spec_data_type", 0)), kind)
        den = int(s.get("orddenom_spec_data_type", 13))
        if k is None:
            raise FileFormatError(
                f"{p}: FRF record {s.get('id1', '')!r} has ordinate type "
                f"{s.get('ordinate_spec_data_type')}; give the kind (--kind accelerance|mobility|"
                "receptance)"
            )
        if den not in (0, 13):
            raise FileFormatError(f"{p}: FRF record {s.get('id1', '')!r} is not over force (denominator type {den})")
        x = np.asarray(s["x"], dtype=np.float64)
        y = np.asarray(s["data"], dtype=np.complex128)
        ok = np.isfinite(x) & np.isfinite(y)
        out.append(
            FRF(
                Frequency.from_hz(x[ok]),
                y[ok],
                k,
                estimator="file",
                label=f"{p.name}: {s.get('id1', '')} (response node {s.get('rsp_node')}, "
                f"reference node {s.get('ref_node')})",
            )
        )
    if not out:
        raise FileFormatError(
            f"{p}: no FRF records (UFF 58 with function type 4); for time records use --force/--response"
        )
    return out


def _read_text_frf(p: Path, *, df_hz: float | None, f0_hz: float, kind: str | None) -> FRF:
    if kind is None:
        raise FileFormatError(
            f"{p}: a text FRF does not say what it is; give its kind (--kind accelerance, mobility or receptance)"
        )
    rows = []
    with open(p, encoding="utf-8", errors="replace") as fh:
        for n, line in enumerate(fh, 1):
            s = line.split("#", 1)[0].strip()
            if not s:
                continue
            rows.append((n, s))
    if not rows:
        raise FileFormatError(f"{p}: no data lines")
    first = rows[0][1]
    if "j" in first and _parse_complex(first) is not None:
        vals = []
        for n, s in rows:
            v = _parse_complex(s)
            if v is None:
                raise FileFormatError(f"{p}, line {n}: {s[:40]!r} is not a complex number like (1.0-2.0j)")
            vals.append(v)
        if df_hz is None or not df_hz > 0:
            raise FileFormatError(
                f"{p}: one complex value per line and no frequencies; give the frequency step "
                "(--df-hz, and --f0-hz if the first line is not 0 Hz)"
            )
        y = np.array(vals, dtype=np.complex128)
        f = f0_hz + df_hz * np.arange(y.size)
    else:
        data = []
        for n, s in rows:
            toks = s.replace(",", " ").replace(";", " ").split()
            try:
                data.append([float(t) for t in toks])
            except ValueError:
                if not data:  # a header line
                    continue
                raise FileFormatError(f"{p}, line {n}: {s[:40]!r} is not numeric") from None
            if len(toks) != 3:
                raise FileFormatError(f"{p}, line {n}: expected 3 columns freq_hz, re, im; got {len(toks)}")
        if not data:
            raise FileFormatError(f"{p}: no numeric rows")
        arr = np.array(data)
        f, y = arr[:, 0], arr[:, 1] + 1j * arr[:, 2]
        if np.any(np.diff(f) <= 0):
            raise FileFormatError(f"{p}: the frequency column must increase")
    ok = np.isfinite(y)
    return FRF(Frequency.from_hz(f[ok]), y[ok], kind, estimator="file", label=p.name)


def load_hit_array(path: str | os.PathLike[str], *, response_role: str = "acceleration") -> Recording:
    """Load an impact-test array (``.npy``, shape (3, N): time [s], force [N],
    response [SI]) as a Recording with channels ``force`` and the response
    role's name."""
    p = Path(path)
    if not p.is_file():
        raise FileFormatError(f"{p}: no such file")
    try:
        arr = np.load(p, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise FileFormatError(f"{p}: not a readable .npy array ({exc})") from None
    if arr.ndim != 2 or arr.shape[0] != 3 or arr.shape[1] < 16 or not np.issubdtype(arr.dtype, np.number):
        raise FileFormatError(
            f"{p}: expected a numeric array of shape (3, N): time [s], force [N], response; got {arr.dtype} {arr.shape}"
        )
    if np.iscomplexobj(arr):
        imag = np.abs(arr.imag)
        if np.any(imag > 0):
            row = int(np.argmax(imag.max(axis=1)))
            raise FileFormatError(
                f"{p}: complex values ({arr.dtype}; row {row} has imaginary parts up to {imag[row].max():.3g}): a hit "
                "array holds real time samples (time [s], force [N], response); converting would drop the imaginary "
                "part.  A complex FRF goes in a text file (one complex value per line, with --df-hz, or columns "
                "freq_hz, re, im) or a UFF 58 file"
            )
        arr = arr.real  # complex storage of real samples: nothing is lost
    t = arr[0].astype(np.float64)
    dt = np.diff(t)
    if np.any(dt <= 0) or np.ptp(dt) > 1e-6 * np.mean(dt):
        raise FileFormatError(f"{p}: the time row is not uniformly increasing")
    fs = float(f"{(t.size - 1) / (t[-1] - t[0]):.9g}")  # a time row in float32/64 carries rounding noise
    if response_role not in ("acceleration", "velocity"):
        raise FileFormatError(f"response role {response_role!r}: expected 'acceleration' or 'velocity'")
    chans = (
        Channel.from_array(arr[1], fs, "force", role="force", t0=float(t[0]), source="row 1"),
        Channel.from_array(arr[2], fs, response_role, role=response_role, t0=float(t[0]), source="row 2"),
    )
    return Recording(chans, RecordingMeta(source_file=str(p), sha256=sha256_of(p)))
