"""ASAM MDF (3 and 4) files, through asammdf (extra ``slapsig[mdf]``).

Each channel group has its own master (time) channel, so channels come at
the rates of their groups (e.g. 1, 10 and 100 ms rasters).  The sample rate
and start time come from the group's master channel, which must be uniform
to within half a sample (a calibration tool's rasters jitter by a few
microseconds); a group that is not is skipped, or resampled linearly when
``resample_hz`` is given.

Conversions are applied by asammdf, so samples are physical values
(linear, rational, tabular...).  Channels whose physical values are text
(value tables, verbal conversions) are skipped with the reason, or read as
their raw integer codes with ``text_channels="raw"``.

Sources are ``"<group>/<channel>"`` with the group's acquisition name (or
its index where names repeat); the bare channel name and
``"<index>/<channel>"`` are accepted where unique.  Samples are read in
slices (``MDF.get(record_offset=, record_count=)``) as they are used.
"""

from __future__ import annotations

import collections
import os
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slapsig.errors import FileFormatError, MissingDependencyError
from slapsig.io.raw import OpenFiles, RawChannel, RawFile, check_file, plain_properties, rate_from_times
from slapsig.io.recording import ArraySource

__all__ = ["read_mdf", "MdfSource"]


def _asammdf(path: Path) -> Any:
    try:
        import asammdf
    except ImportError:
        raise MissingDependencyError(f"reading the MDF file {path} needs asammdf: pip install 'slapsig[mdf]'") from None
    return asammdf


#: What asammdf raises on a corrupt or garbled file besides its own
#: ``MdfException`` (added by :func:`_errors`): truncated or zeroed blocks,
#: bad links and counts, broken compression, garbled text.
_LIB_ERRORS: tuple[type[BaseException], ...] = (
    ValueError,
    KeyError,
    IndexError,
    TypeError,
    AttributeError,
    OverflowError,
    ZeroDivisionError,
    EOFError,
    OSError,
    struct.error,
    zlib.error,
    MemoryError,
    NotImplementedError,
)


def _errors() -> tuple[type[BaseException], ...]:
    """:data:`_LIB_ERRORS` and asammdf's ``MdfException``."""
    try:
        from asammdf.blocks.utils import MdfException
    except ImportError:  # pragma: no cover - asammdf internals moved
        return _LIB_ERRORS
    return (*_LIB_ERRORS, MdfException)


def _open_mdf(path: str) -> Any:
    asammdf = _asammdf(Path(path))
    try:
        return asammdf.MDF(path)
    except _errors() as e:
        raise FileFormatError(f"{path}: not a readable MDF file (asammdf: {str(e).strip() or type(e).__name__})") from e


#: Open ``MDF`` objects shared by the channels reading them.
_files = OpenFiles(_open_mdf, limit=4)


@dataclass(frozen=True, eq=False)
class MdfSource:
    """Samples of one MDF channel, read in record slices (picklable)."""

    path: str
    group: int
    index: int
    n: int
    raw: bool = False

    def read(self, start: int, stop: int) -> np.ndarray:
        start, stop = max(0, start), min(stop, self.n)
        if stop <= start:
            return np.empty(0, dtype=np.float64)
        m = _files.get(self.path)
        try:
            s = m.get(
                group=self.group,
                index=self.index,
                raw=self.raw,
                record_offset=start,
                record_count=stop - start,
                samples_only=True,
            )[0]
        except _errors() as e:
            raise FileFormatError(
                f"{self.path}: samples {start}-{stop} of group {self.group} channel {self.index} cannot be read "
                f"(asammdf: {str(e).strip() or type(e).__name__}); the file is damaged"
            ) from e
        return np.asarray(s)


@dataclass
class _Scan:
    """What :func:`read_mdf` found: channels to make, and those it could not."""

    found: list[dict[str, Any]] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)
    damaged: set[str] = field(default_factory=set)

    def skip(self, sources: list[str], why: str, damaged: bool = False) -> None:
        for s in sources:
            self.skipped[s] = why
            if damaged:
                self.damaged.add(s)


def read_mdf(path: str | os.PathLike[str], *, resample_hz: float | None = None, text_channels: str = "skip") -> RawFile:
    """Read the channels of an MDF file.

    Parameters
    ----------
    path : path-like
    resample_hz : float, optional
        Resample groups whose time stamps are not uniform to this rate
        (linear interpolation); without it they are skipped.
    text_channels : {"skip", "raw"}
        What channels with text (value-table) values become.

    Raises
    ------
    MissingDependencyError
        asammdf is not installed.
    FileFormatError
        Unreadable file.

    Notes
    -----
    A group whose time stamps are not finite and increasing (a zeroed or
    overwritten data block) is lost, not resampled; its channels are named
    in ``RawFile.damaged``, which :func:`slapsig.read` always reports.
    """
    p = check_file(path)
    if text_channels not in ("skip", "raw"):
        raise FileFormatError(f"text_channels={text_channels!r}: expected 'skip' or 'raw'")
    m = _files.get(p)
    try:
        groups = list(m.groups)
        labels = _group_labels(groups)
        masters = getattr(m, "masters_db", {})
        scan = _Scan()
        for gi, grp in enumerate(groups):
            _scan_group(m, p, gi, grp, labels[gi], masters.get(gi), resample_hz, text_channels, scan)
    except FileFormatError:
        raise
    except _errors() as e:  # a block that asammdf trips over past opening
        raise FileFormatError(f"{p}: not a readable MDF file (asammdf: {str(e).strip() or type(e).__name__})") from e
    chans = _raw_channels(m, p, labels, scan.found)
    return RawFile(p, "mdf", chans, _file_properties(m), scan.skipped, frozenset(scan.damaged))


def _group_labels(groups: list[Any]) -> list[str]:
    """Each group's acquisition name, or its index where names repeat or are empty."""
    labels = [getattr(grp.channel_group, "acq_name", "") or "" for grp in groups]
    counts = collections.Counter(labels)
    return [lab if lab and counts[lab] == 1 else str(gi) for gi, lab in enumerate(labels)]


class _Unusable(Exception):
    """A group's time base cannot be used: ``why``, and whether the file is damaged."""

    def __init__(self, why: str, damaged: bool = False) -> None:
        super().__init__(why)
        self.why, self.damaged = why, damaged


def _time_base(
    m: Any, p: Path, gi: int, label: str, resample_hz: float | None, n_records: int
) -> tuple[float, float, np.ndarray, np.ndarray | None]:
    """Rate, start, time stamps and the resampling times (or None) of a group.

    Raises
    ------
    _Unusable
        Unreadable or corrupt time stamps (damaged), or non-uniform ones without ``resample_hz``.
    """
    try:
        t = np.asarray(m.get_master(gi), dtype=np.float64)
    except _errors() as e:
        raise _Unusable(f"its group's time channel cannot be read ({type(e).__name__}: {e})", True) from None
    if t.size != n_records:
        raise _Unusable(
            f"its group declares {n_records} records but {t.size} time stamps can be read: the file's data block is "
            "damaged",
            True,
        )
    if t.size >= 2 and not (np.isfinite(t).all() and (np.diff(t) > 0).all()):
        k = int(np.flatnonzero(~np.isfinite(t[1:]) | ~(np.diff(t) > 0))[0])
        raise _Unusable(
            f"its group's time stamps are corrupt (sample {k + 2} at {t[k + 1]:.6g} s after {t[k]:.6g} s): "
            "the file's data block is damaged",
            True,
        )
    try:
        fs, t0 = rate_from_times(t, f"{p}: group {label!r} time channel")
        return fs, t0, t, None
    except FileFormatError as e:
        if resample_hz is None:
            why = str(e).split(": ", 2)[-1] if t.size >= 2 else f"it has {t.size} sample(s)"
            raise _Unusable(
                f"its group is not uniformly sampled ({why.split(';')[0]}); pass resample_hz= to resample"
            ) from None
        if t.size < 2:
            raise _Unusable(f"its group has {t.size} sample(s)") from None
        fs, t0 = float(resample_hz), float(t[0])
        return fs, t0, t, t0 + np.arange(int(np.floor((t[-1] - t0) * fs)) + 1) / fs


def _scan_group(
    m: Any,
    p: Path,
    gi: int,
    grp: Any,
    label: str,
    master_idx: int | None,
    resample_hz: float | None,
    text_channels: str,
    scan: _Scan,
) -> None:
    """The channels of one group (all but its master and virtual channels)."""
    names = [(ci, c.name) for ci, c in enumerate(grp.channels) if ci != master_idx and c.channel_type not in (2, 3)]
    if not names:
        return
    n = int(grp.channel_group.cycles_nr)
    try:
        fs, t0, t, resampled = _time_base(m, p, gi, label, resample_hz, n)
    except _Unusable as u:
        scan.skip([f"{label}/{nm}" for _, nm in names], u.why, u.damaged)
        return
    for ci, nm in names:
        src = f"{label}/{nm}"
        try:
            sig = m.get(group=gi, index=ci, record_count=2)
        except _errors() as e:
            scan.skip([src], f"asammdf cannot read it ({type(e).__name__}: {e})", damaged=True)
            continue
        samples = np.asarray(sig.samples)
        raw = False
        if samples.ndim > 1 or samples.dtype.names:
            scan.skip([src], "it is an array/structure channel")
            continue
        if samples.dtype.kind not in "fiub":
            if text_channels == "skip":
                scan.skip([src], "its values are text (a value table); pass text_channels='raw' for the integer codes")
                continue
            raw = True
        scan.found.append(
            dict(
                gi=gi,
                ci=ci,
                name=nm,
                src=src,
                unit=str(sig.unit or ""),
                fs=fs,
                t0=t0,
                n=n,
                raw=raw,
                t=t,
                resampled=resampled,
                comment=str(getattr(sig, "comment", "") or ""),
            )
        )


def _raw_channels(m: Any, p: Path, labels: list[str], found: list[dict[str, Any]]) -> list[RawChannel]:
    """Raw channels of what :func:`_scan_group` found (resampled groups read now, others on demand)."""
    name_counts = collections.Counter(f["name"] for f in found)
    chans = []
    for f in found:
        if f["resampled"] is not None:
            try:
                y = m.get(group=f["gi"], index=f["ci"], raw=f["raw"], samples_only=True)[0]
            except _errors() as e:
                raise FileFormatError(f"{p}: channel {f['src']!r} cannot be read (asammdf: {e})") from e
            arr = np.interp(f["resampled"], f["t"], np.asarray(y, dtype=np.float64))
            arr.setflags(write=False)
            data: Any = ArraySource(arr)
            note = f"resampled linearly to {f['fs']:g} Hz from non-uniform time stamps"
        else:
            data = MdfSource(str(p), f["gi"], f["ci"], f["n"], f["raw"])
            note = "raw integer codes of a value table" if f["raw"] else ""
        aliases = tuple(
            a
            for a in (f["name"] if name_counts[f["name"]] == 1 else "", f"{f['gi']}/{f['name']}")
            if a and a != f["src"]
        )
        props = {"group": labels[f["gi"]], "group_index": f["gi"]}
        if f["comment"]:
            props["comment"] = f["comment"]
        chans.append(
            RawChannel(
                source=f["src"],
                name=f["name"] if name_counts[f["name"]] == 1 else f["src"],
                unit=f["unit"],
                fs=f["fs"],
                t0=f["t0"],
                data=data,
                aliases=aliases,
                properties=props,
                note=note,
            )
        )
    return chans


def _file_properties(m: Any) -> dict[str, Any]:
    props: dict[str, Any] = {"version": str(m.version)}
    try:
        props["start_time"] = m.header.start_time.isoformat()
        props.update(plain_properties({"comment": m.header.comment}) if m.header.comment else {})
    except (AttributeError, TypeError, ValueError):  # header fields differ between MDF versions
        pass
    return props
