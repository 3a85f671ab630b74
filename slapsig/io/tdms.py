"""LabVIEW TDMS files, through npTDMS.

Every group's numeric channels become raw channels with source
``"group/channel"`` (the bare channel name is accepted where it is unique).
The sample interval comes from ``wf_increment``; the start time is
``wf_start_offset`` plus the channel's ``wf_start_time`` relative to the
earliest one in the file.  npTDMS applies DAQmx raw scaling, so DAQmx
channels come out in their scaled unit (``unit_string``).

Channels that cannot be a sampled signal are skipped with the reason
(``RawFile.skipped``): fewer than two samples, no ``wf_increment``, text or
timestamp values.

Files larger than :data:`LAZY_BYTES` (or any with ``lazy=True``) are not
loaded: their channels read slices on demand, so a long recording is
processed block by block with bounded memory.  npTDMS reads whole chunks
(``TdmsChannel.read_data(offset, length)`` reads every chunk the slice
touches, and a file written in one piece is one chunk), so for plain
numeric data in contiguous segments the slices are read from the file
directly at their byte offsets (:class:`_Layout`); DAQmx raw data,
interleaved or truncated segments and scaled channels go through npTDMS.
"""

from __future__ import annotations

import collections
import contextlib
import logging
import os
import re
import struct
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slapsig.errors import DataWarning, FileFormatError
from slapsig.io.raw import OpenFiles, RawChannel, RawFile, check_file, nice_rate, plain_properties
from slapsig.io.recording import ArraySource

__all__ = ["read_tdms", "TdmsSource", "LAZY_BYTES"]

#: Files at least this big are read lazily by default.
LAZY_BYTES = 64 * 2**20

#: What npTDMS raises on a corrupt or garbled file (besides its own
#: ``ValueError``s): truncated structures, bad offsets and counts, garbled
#: property values and scalings, and allocations that a corrupt count asks for.
NPTDMS_ERRORS: tuple[type[BaseException], ...] = (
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
    MemoryError,
    NotImplementedError,  # a garbled table of contents that claims DAQmx raw data of an unknown type
)


def _tdms_error(path: Path, e: BaseException) -> FileFormatError:
    reason = str(e).strip() or type(e).__name__
    return FileFormatError(
        f"{path}: not a readable TDMS file (npTDMS: {reason}); the file is corrupt, truncated or not TDMS"
    )


class _Collect(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


@contextlib.contextmanager
def _nptdms_warnings() -> Iterator[list[str]]:
    """Collect what npTDMS logs (it reports truncation as log warnings)."""
    h = _Collect()
    log = logging.getLogger("nptdms")
    log.addHandler(h)
    try:  # npTDMS prints its warnings itself; slapsig reports them as an error or warning instead
        from nptdms.log import log_manager

        console = log_manager.console_handler
    except (ImportError, AttributeError):  # pragma: no cover - npTDMS internals changed
        console = None
    level = console.level if console is not None else None
    if console is not None:
        console.setLevel(logging.CRITICAL)
    try:
        yield h.messages
    finally:
        log.removeHandler(h)
        if console is not None:
            console.setLevel(level)


_TRUNCATED = ("less data than expected", "metadata is incomplete", "not a multiple of the chunk size", "unknown size")


def _check_truncation(path: Path, messages: list[str], allow: bool) -> None:
    hits = [m for m in messages if any(t in m for t in _TRUNCATED)]
    if not hits:
        return
    if not allow:
        raise FileFormatError(
            f"{path}: truncated TDMS file (npTDMS: {hits[0].rstrip('.')}); "
            "pass --allow-truncated (allow_truncated=True in Python) to read the samples that are there"
        )
    warnings.warn(
        f"{path.name}: truncated TDMS file, reading what is there (npTDMS: {hits[0]})", DataWarning, stacklevel=4
    )


def _open_tdms(path: str) -> Any:
    from nptdms import TdmsFile

    try:
        return TdmsFile.open(path)
    except NPTDMS_ERRORS as e:
        raise _tdms_error(Path(path), e) from e


#: Open ``TdmsFile`` handles shared by the channels reading them.
_files = OpenFiles(_open_tdms, limit=8)


#: Channels stored in more runs than this are read through npTDMS (their
#: chunks are small, so npTDMS's chunk-wise reading is bounded anyway).
_MAX_RUNS = 200_000


@dataclass(frozen=True, eq=False)
class _Layout:
    """Where the samples of one channel lie in a TDMS file: runs of
    contiguous values (one per chunk of each segment, merged where they
    touch), so that a slice is read without reading the rest of its chunk."""

    first: np.ndarray  # index of the first value of each run
    offset: np.ndarray  # byte offset of that value in the file
    dtype: np.dtype  # stored type, with its byte order
    n: int

    def read(self, path: str, start: int, stop: int) -> np.ndarray:
        """Values ``[start, stop)`` (``0 <= start < stop <= n``) in native byte order."""
        size = self.dtype.itemsize
        i = int(np.searchsorted(self.first, start, side="right")) - 1
        parts = []
        pos = start
        with open(path, "rb") as f:
            while pos < stop:
                end = int(self.first[i + 1]) if i + 1 < self.first.size else self.n
                take = min(stop, end) - pos
                f.seek(int(self.offset[i]) + (pos - int(self.first[i])) * size)
                part = np.fromfile(f, dtype=self.dtype, count=take)
                if part.size != take:
                    raise EOFError(f"{take} values expected at byte {f.tell()}, {part.size} read")
                parts.append(part)
                pos += take
                i += 1
        out = parts[0] if len(parts) == 1 else np.concatenate(parts)
        return out.astype(self.dtype.newbyteorder("="), copy=False)


def _layout(tf: Any, group: str, channel: str) -> _Layout | None:
    """The file layout of a channel's samples, or None where npTDMS must read
    them (DAQmx raw data, interleaved or truncated segments, scaled or
    non-numeric channels, very many runs).  Uses npTDMS's segment index."""
    try:
        from nptdms import scaling
        from nptdms.common import toc_properties

        g = tf[group]
        ch = g[channel]
        if scaling.get_scaling(ch.properties, g.properties, tf.properties) is not None:
            return None
        segments = tf._reader._segments
        path = ch.path
        has_raw = toc_properties["kTocRawData"]
        odd = toc_properties["kTocInterleavedData"]
        big = toc_properties["kTocBigEndian"]
        firsts: list[np.ndarray] = []
        offsets: list[np.ndarray] = []
        dtype: np.dtype | None = None
        count = runs = 0
        for seg in segments:
            k = seg.object_index.get(path) if seg.object_index is not None else None
            if k is None or not seg.toc_mask & has_raw:
                continue
            obj = seg.ordered_objects[k]
            if not obj.has_data or obj.number_values == 0 or seg.num_chunks == 0:
                continue
            if seg.toc_mask & odd or seg.final_chunk_lengths_override is not None or seg._have_daqmx_objects():
                return None
            nt = obj.data_type.nptype
            if nt is None or np.dtype(nt).kind not in "biuf":
                return None
            dt = np.dtype(nt).newbyteorder(">" if seg.toc_mask & big else "<")
            if dtype is None:
                dtype = dt
            elif dt != dtype:
                return None
            within = 0
            for o in seg.ordered_objects:
                if o is obj:
                    break
                if o.has_data:
                    within += int(o.data_size)
            c = np.arange(seg.num_chunks, dtype=np.int64)
            firsts.append(count + c * int(obj.number_values))
            offsets.append(int(seg.data_position) + within + c * int(seg._get_chunk_size()))
            count += seg.num_chunks * int(obj.number_values)
            runs += seg.num_chunks
            if runs > _MAX_RUNS:
                return None
        if dtype is None or count != len(ch):
            return None
    except (ImportError, AttributeError, KeyError, TypeError, ValueError, IndexError):
        return None  # npTDMS internals differ, or a garbled file: read through npTDMS
    first = np.concatenate(firsts)
    offset = np.concatenate(offsets)
    # runs that continue where the previous one ends are one run
    keep = np.ones(first.size, dtype=bool)
    keep[1:] = offset[1:] != offset[:-1] + (first[1:] - first[:-1]) * dtype.itemsize
    return _Layout(first[keep], offset[keep], dtype, count)


def _layout_of(path: str, group: str, channel: str) -> _Layout | None:
    """The layout of a channel, worked out once per open file."""
    memo = _files.memo(path)
    if (group, channel) not in memo:
        memo[(group, channel)] = _layout(_files.get(path), group, channel)
    return memo[(group, channel)]


@dataclass(frozen=True, eq=False)
class TdmsSource:
    """Samples of one TDMS channel, read on demand (picklable: it holds the
    path, not the open file)."""

    path: str
    group: str
    channel: str
    n: int

    def read(self, start: int, stop: int) -> np.ndarray:
        start = max(0, start)
        stop = min(stop, self.n)
        if stop <= start:
            return np.empty(0, dtype=np.float64)
        try:
            lay = _layout_of(self.path, self.group, self.channel)
            if lay is not None:
                return lay.read(self.path, start, stop)
            ch = _files.get(self.path)[self.group][self.channel]
            return np.asarray(ch.read_data(offset=start, length=stop - start))
        except FileFormatError:
            raise
        except NPTDMS_ERRORS as e:
            raise _tdms_error(Path(self.path), e) from e


def _demangle(text: str) -> str:
    """Undo UTF-8 text that was stored after being misread as Latin-1
    ("Â°" for "°", as in some DAQ exports); other text is returned as is."""
    if not any("\u00c2" <= ch <= "\u00f4" for ch in text):
        return text
    try:
        return text.encode("latin-1").decode("utf-8")
    except (UnicodeEncodeError, UnicodeDecodeError):
        return text


_RANGE_KEYS = (
    ("daqrangemin", "daqrangemax"),
    ("rangemin", "rangemax"),
    ("nirangemin", "nirangemax"),
    ("inputrangemin", "inputrangemax"),
)


def _daq_range(props: dict[str, Any]) -> tuple[float, float] | None:
    norm = {"".join(ch for ch in str(k).lower() if ch.isalnum()): v for k, v in props.items()}
    for lo_k, hi_k in _RANGE_KEYS:
        lo, hi = norm.get(lo_k), norm.get(hi_k)
        if isinstance(lo, (int, float, np.number)) and isinstance(hi, (int, float, np.number)) and hi > lo:
            return float(lo), float(hi)
    return None


def read_tdms(path: str | os.PathLike[str], *, lazy: bool | None = None, allow_truncated: bool = False) -> RawFile:
    """Read the channels of a TDMS file.

    Parameters
    ----------
    path : path-like
    lazy : bool, optional
        Read samples on demand instead of loading them; default: for files of
        at least :data:`LAZY_BYTES`.
    allow_truncated : bool
        Read the samples of a truncated file (a crashed acquisition) instead
        of refusing it.

    Returns
    -------
    RawFile

    Raises
    ------
    FileFormatError
        Missing, empty, corrupt, truncated or non-TDMS file (with npTDMS's
        reason).
    """
    p = check_file(path)
    if lazy is None:
        lazy = p.stat().st_size >= LAZY_BYTES
    tf = _open_checked(p, lazy, allow_truncated)
    found, skipped = _scan(p, tf, load=not lazy)
    starts = [p_["wf_start_time"] for *_, p_ in found if isinstance(p_.get("wf_start_time"), np.datetime64)]
    t_ref = min(starts) if starts else None
    counts = collections.Counter(name for _, name, _, _ in found)
    chans = [_raw_channel(p, g, c, data, props, t_ref, counts[c] == 1) for g, c, data, props in found]
    _warn_unequal_lengths(p, chans)
    damaged = frozenset(src for src, why in skipped.items() if why.startswith(_DAMAGED))
    return RawFile(p, "tdms", chans, _file_properties(tf, t_ref), skipped, damaged)


def _open_checked(p: Path, lazy: bool, allow_truncated: bool) -> Any:
    """The open (lazy) or read TDMS file, refused when truncated (unless allowed) or without channels."""
    from nptdms import TdmsFile

    with _nptdms_warnings() as logged:
        try:
            if lazy:
                _files.drop(p)  # a cached handle must not hide the truncation check
                tf = _files.get(p)
            else:
                tf = TdmsFile.read(p)
        except FileFormatError:
            raise
        except NPTDMS_ERRORS as e:
            raise _tdms_error(p, e) from e
    _check_truncation(p, logged, allow_truncated)
    try:
        empty = not any(g.channels() for g in tf.groups())
    except NPTDMS_ERRORS as e:
        raise _tdms_error(p, e) from e
    if empty:
        raise FileFormatError(f"{p}: the TDMS file holds no channels (it is empty, truncated, or only has properties)")
    return tf


#: Skip reasons (their start) that mean a damaged file rather than a channel that is no signal.
_DAMAGED = ("npTDMS cannot", "its NI_Number_Of_Scales", "its scaling property NI_Scale")

_SCALE_KEY = re.compile(r"NI_Scale\[(\d+)\]")
#: More scalings than this in one object's properties is a corrupt count
#: (DAQmx uses a few; npTDMS would loop over and allocate them all).
_MAX_SCALES = 64


def _scaling_trouble(*props: Mapping[str, Any]) -> str | None:
    """Why the scaling properties of a channel (or its group, or the file)
    cannot be right, or None: npTDMS trusts them and may hang or fail on them."""
    for pr in props:
        n = pr.get("NI_Number_Of_Scales")
        idx = [int(m.group(1)) for k in pr if isinstance(k, str) and (m := _SCALE_KEY.match(k))]
        if n is not None and (isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 0 <= n <= _MAX_SCALES):
            return f"its NI_Number_Of_Scales property {n!r} is not a count of scalings (0-{_MAX_SCALES})"
        if idx and max(idx) >= _MAX_SCALES:
            return f"its scaling property NI_Scale[{max(idx)}] is beyond any scaling count"
    return None


def _scan(p: Path, tf: Any, load: bool) -> tuple[list[tuple[str, str, Any, dict[str, Any]]], dict[str, str]]:
    """The channels that can be a sampled signal, with their samples (a
    :class:`TdmsSource`, or loaded), and the reason for each that cannot be
    one (module notes)."""
    found: list[tuple[str, str, Any, dict[str, Any]]] = []
    skipped: dict[str, str] = {}
    try:
        groups = [(g, list(g.channels())) for g in tf.groups()]
        file_props = dict(tf.properties)
    except NPTDMS_ERRORS as e:
        raise _tdms_error(p, e) from e
    for g, chs in groups:
        gprops = dict(g.properties)
        for ch in chs:
            src = f"{g.name}/{ch.name}"
            props = dict(ch.properties)
            why = _scaling_trouble(props, gprops, file_props)
            if why is None:
                with _nptdms_warnings() as logged:
                    try:
                        n, dt = len(ch), ch.dtype
                    except NPTDMS_ERRORS as e:  # a garbled scaling or data type
                        why = f"npTDMS cannot tell its values ({type(e).__name__}: {str(e).strip() or 'corrupt'})"
                unsupported = [m for m in logged if "scale type" in m.lower()]
                if unsupported and why is None:  # npTDMS would return the unscaled values without a word
                    why = f"its scaling cannot be applied (npTDMS: {unsupported[0]}); its values would be unscaled"
            inc = props.get("wf_increment")
            if why is not None:
                skipped[src] = why
            elif dt is None or not (np.issubdtype(dt, np.number) or np.issubdtype(dt, np.bool_)):
                skipped[src] = f"its values are {dt} (not numbers)"
            elif n < 2:
                skipped[src] = f"it holds {n} sample{'s' if n != 1 else ''}; a signal needs at least 2"
            elif not isinstance(inc, (int, float, np.number)) or not np.isfinite(inc) or inc <= 0:
                skipped[src] = "it has no valid wf_increment (sample interval) property"
            elif not load:
                found.append((g.name, ch.name, TdmsSource(str(p), g.name, ch.name, n), props))
            else:
                try:
                    arr = np.asarray(ch[:])
                except NPTDMS_ERRORS as e:
                    skipped[src] = f"npTDMS cannot read its values ({type(e).__name__}: {str(e).strip() or 'corrupt'})"
                    continue
                arr.setflags(write=False)
                found.append((g.name, ch.name, ArraySource(arr), props))
    return found, skipped


def _raw_channel(
    p: Path, gname: str, cname: str, data: Any, props: dict[str, Any], t_ref: Any, unique: bool
) -> RawChannel:
    """One channel, its start time relative to the file's earliest."""
    t0 = props.get("wf_start_offset", 0.0) or 0.0
    t0 = float(t0) if isinstance(t0, (int, float, np.number)) and np.isfinite(t0) else 0.0
    st = props.get("wf_start_time")
    if t_ref is not None and isinstance(st, np.datetime64):
        t0 += float((st - t_ref) / np.timedelta64(1, "ns")) * 1e-9
    unit = _demangle(str(props.get("unit_string", "") or props.get("NI_UnitDescription", "") or ""))
    return RawChannel(
        source=f"{gname}/{cname}",
        name=cname if unique else f"{gname}/{cname}",
        unit=unit,
        fs=nice_rate(1.0 / float(props["wf_increment"])),
        t0=t0,
        data=data,
        aliases=(cname,),
        properties=plain_properties(props),
        daq_range=_daq_range(props),
    )


def _warn_unequal_lengths(p: Path, chans: list[RawChannel]) -> None:
    """Warn when channels of one group that share rate and start have fewer
    samples than the others: the file may have been cut at a segment
    boundary, which leaves a valid TDMS file (channels written in segments of
    their own may be lost without trace; a ``.tdms_index`` beside the file
    tells npTDMS, which then reports the truncation)."""
    by: dict[tuple[str, float, float], list[RawChannel]] = {}
    for c in chans:
        by.setdefault((c.source.rsplit("/", 1)[0], c.fs, c.t0), []).append(c)
    for (group, _, _), cs in by.items():
        most = max(c.n for c in cs)
        short = [c for c in cs if c.n < most]
        if short:
            shown = ", ".join(f"{c.source!r} ({c.n})" for c in short[:5]) + (" ..." if len(short) > 5 else "")
            warnings.warn(
                f"{p.name}: in group {group!r}, {shown} hold fewer samples than the other channels at the same rate "
                f"and start ({most}); the file may be truncated (cut at a segment boundary)",
                DataWarning,
                stacklevel=3,
            )


def _file_properties(tf: Any, t_ref: Any) -> dict[str, Any]:
    fprops = plain_properties(dict(tf.properties))
    for g in tf.groups():
        gp = plain_properties(dict(g.properties))
        if gp:
            fprops[f"group {g.name}"] = gp
    if t_ref is not None:
        fprops.setdefault("wf_start_time", str(t_ref))
    return fprops
