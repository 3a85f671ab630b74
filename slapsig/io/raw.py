"""What a format reader hands to :func:`slapsig.read`: uncalibrated channels.

A reader returns a :class:`RawFile`: its :class:`RawChannel` objects (samples
behind a :class:`~slapsig.io.recording.DataSource`, the file's unit string, the
sample rate and start time) and the file's properties.  The channel map
(:mod:`slapsig.io.channelmap`) turns them into calibrated
:class:`~slapsig.io.recording.Channel` objects.
"""

from __future__ import annotations

import atexit
import collections
import contextlib
import hashlib
import os
import threading
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slapsig.errors import FileFormatError
from slapsig.io.recording import DataSource

__all__ = [
    "RawChannel",
    "RawFile",
    "RangedSource",
    "PatchedSource",
    "nice_rate",
    "rate_from_times",
    "check_file",
    "sha256_of",
    "plain_properties",
    "BLOCK",
    "OpenFiles",
]

#: Samples read at a time by passes over a whole channel (NaN check,
#: quality), so that memory stays bounded for long recordings.
BLOCK = 1 << 20


@dataclass(frozen=True, eq=False)
class RawChannel:
    """One channel as stored in a file, before calibration.

    Attributes
    ----------
    source : str
        Canonical address in the file (``"group/channel"`` in TDMS, the
        column header in CSV, the 1-based channel number in WAV).
    name : str
        Name to use when no channel map names it.
    unit : str
        Unit string of the stored samples (``""`` when the file gives none).
    fs : float
        Sample rate in Hz.
    t0 : float
        Time of the first sample in s.
    data : DataSource
        The stored samples (already scaled where the format defines a
        scaling, e.g. DAQmx raw data or MDF conversions).
    aliases : tuple of str
        Other spellings a channel map may use for ``source`` (the bare
        channel name, the column number, ...).
    properties : Mapping
        Channel properties from the file worth keeping.
    daq_range : tuple of float or None
        Input range of the acquisition in stored units, when the file says.
    note : str
        How the samples were derived (e.g. ``"int16 normalised to full scale"``).
    stored_scale, stored_offset : float
        Value in ``unit`` = ``(stored - stored_offset) * stored_scale``, for
        formats whose samples are integer codes (WAV); 1 and 0 otherwise.
    """

    source: str
    name: str
    unit: str
    fs: float
    t0: float
    data: DataSource
    aliases: tuple[str, ...] = ()
    properties: Mapping[str, Any] = field(default_factory=dict)
    daq_range: tuple[float, float] | None = None
    note: str = ""
    stored_scale: float = 1.0
    stored_offset: float = 0.0

    @property
    def n(self) -> int:
        return int(self.data.n)


@dataclass(frozen=True, eq=False)
class RawFile:
    """The channels of one file (a list-like of :class:`RawChannel`) and its properties.

    ``skipped`` maps a source that could not become a channel (one sample,
    no sample rate, text values) to the reason; a channel map that asks for
    one of them gets that reason as its error.  ``damaged`` names those of
    them that were lost to a damaged file (corrupt time stamps, an
    unreadable data block), which is said even when a channel map does not
    ask for them.
    """

    path: Path
    format: str
    channels: list[RawChannel]
    properties: Mapping[str, Any] = field(default_factory=dict)
    skipped: Mapping[str, str] = field(default_factory=dict)
    damaged: frozenset[str] = frozenset()

    def __iter__(self) -> Iterator[RawChannel]:
        return iter(self.channels)

    def __len__(self) -> int:
        return len(self.channels)

    def __getitem__(self, i: int) -> RawChannel:
        return self.channels[i]

    def sources(self) -> list[str]:
        return [c.source for c in self.channels]


@dataclass(frozen=True, eq=False)
class RangedSource:
    """A :class:`DataSource` that also knows the acquisition's input range
    (stored units), for clipping checks (:func:`slapsig.io.quality`)."""

    base: DataSource
    daq_range: tuple[float, float]

    @property
    def n(self) -> int:
        return int(self.base.n)

    def read(self, start: int, stop: int) -> np.ndarray:
        return self.base.read(start, stop)


@dataclass(frozen=True, eq=False)
class PatchedSource:
    """A :class:`DataSource` with some samples replaced (interpolated gaps).

    ``index`` (sorted) and ``values`` are in stored units; memory grows with
    the number of replaced samples only.
    """

    base: DataSource
    index: np.ndarray
    values: np.ndarray

    @property
    def n(self) -> int:
        return int(self.base.n)

    @property
    def daq_range(self) -> tuple[float, float] | None:
        return getattr(self.base, "daq_range", None)

    def read(self, start: int, stop: int) -> np.ndarray:
        out = np.array(self.base.read(start, stop), dtype=np.float64)
        i0, i1 = np.searchsorted(self.index, [start, stop])
        if i1 > i0:
            out[self.index[i0:i1] - start] = self.values[i0:i1]
        return out


class OpenFiles:
    """Open handles of recently read files, shared by the channels reading
    them: an LRU cache of ``limit`` files, keyed by path, modification time
    and size, so that a file changed on disk is opened afresh.

    ``memo(path)`` is a dict for what is derived from a handle (e.g. where
    each TDMS channel's samples lie); it is dropped with the handle.

    Parameters
    ----------
    opener : callable
        ``opener(path) -> handle`` (raising the format's ``FileFormatError``);
        handles have a ``close()`` method.
    limit : int
        Files kept open at most.
    """

    def __init__(self, opener: Callable[[str], Any], limit: int = 8) -> None:
        self._opener = opener
        self._limit = limit
        self._files: collections.OrderedDict[tuple[str, int, int], tuple[Any, dict]] = collections.OrderedDict()
        self._lock = threading.RLock()
        atexit.register(self.close_all)

    def get(self, path: str | os.PathLike[str]) -> Any:
        """The open handle of ``path`` (opened now if it is not open)."""
        return self._entry(str(path))[0]

    def memo(self, path: str | os.PathLike[str]) -> dict:
        """The dict of things derived from the handle of ``path``."""
        return self._entry(str(path))[1]

    def drop(self, path: str | os.PathLike[str]) -> None:
        """Close ``path``'s handle so that the next use opens it again."""
        with self._lock:
            for key in [k for k in self._files if k[0] == str(path)]:
                self._close(self._files.pop(key))

    def close_all(self) -> None:
        with self._lock:
            while self._files:
                self._close(self._files.popitem()[1])

    def _entry(self, path: str) -> tuple[Any, dict]:
        st = os.stat(path)
        key = (path, st.st_mtime_ns, st.st_size)
        with self._lock:
            entry = self._files.get(key)
            if entry is not None:
                self._files.move_to_end(key)
                return entry
            self.drop(path)  # an older version of the file
            entry = (self._opener(path), {})
            self._files[key] = entry
            while len(self._files) > self._limit:
                self._close(self._files.popitem(last=False)[1])
            return entry

    @staticmethod
    def _close(entry: tuple[Any, dict]) -> None:
        with contextlib.suppress(Exception):  # closing must not hide the error being handled
            entry[0].close()


def nice_rate(fs: float) -> float:
    """Snap a rate computed from a rounded increment (``1/1.52588e-05``) to
    the integer rate the DAQ used, when it lies within 1e-5 relative."""
    r = round(fs)
    if r > 0 and abs(fs - r) <= 1e-5 * fs:
        return float(r)
    return float(fs)


def rate_from_times(t: np.ndarray, what: str) -> tuple[float, float]:
    """Sample rate and start time of a uniformly sampled time vector.

    Parameters
    ----------
    t : ndarray
        Time stamps in s.
    what : str
        Names the file and column for messages.

    Raises
    ------
    FileFormatError
        If there are fewer than two times, they do not increase strictly, or
        they deviate from a uniform grid by more than half a sample.
    """
    t = np.asarray(t, dtype=np.float64)
    if t.size < 2:
        raise FileFormatError(f"{what}: needs at least two time stamps to give a sample rate, found {t.size}")
    bad = ~np.isfinite(t)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise FileFormatError(f"{what}: time stamp {i + 1} is {float(t[i])}; times must be finite numbers")
    d = np.diff(t)
    nonpos = np.flatnonzero(d <= 0)
    if nonpos.size:
        i = int(nonpos[0])
        raise FileFormatError(
            f"{what}: time is not increasing at sample {i + 2} ({t[i]:.9g} s then {t[i + 1]:.9g} s); "
            "sort the file or give the sample rate instead of a time column"
        )
    fs = (t.size - 1) / (t[-1] - t[0])
    resid = t - (t[0] + np.arange(t.size) / fs)
    worst = int(np.argmax(np.abs(resid)))
    if abs(resid[worst]) > 0.5 / fs:
        # name the interval that breaks the grid most, against the typical one
        step = float(np.median(d))
        j = int(np.argmax(np.abs(d - step)))
        raise FileFormatError(
            f"{what}: sampling is not uniform: {d[j]:.6g} s from sample {j + 1} ({t[j]:.9g} s) to {j + 2} "
            f"({t[j + 1]:.9g} s), the typical interval is {step:.6g} s ({1 / step:.6g} Hz); "
            "resample it, or give sample_rate_hz in the channel map if the time column is wrong"
        )
    return nice_rate(fs), float(t[0])


def check_file(path: str | os.PathLike[str]) -> Path:
    """Return the path of an existing, non-empty file or raise FileFormatError."""
    p = Path(path)
    if not p.exists():
        raise FileFormatError(f"file {p} does not exist; check the path")
    if p.is_dir():
        raise FileFormatError(f"{p} is a folder, not a recording file")
    if p.stat().st_size == 0:
        raise FileFormatError(f"file {p} is empty (0 bytes); it holds no recording")
    return p


def sha256_of(path: Path, chunk: int = 1 << 20) -> str:
    """SHA-256 of a file, read in chunks so that big files stay out of memory."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


def plain_properties(props: Mapping[str, Any]) -> dict[str, Any]:
    """Properties as JSON-friendly scalars (datetimes as ISO strings)."""
    out: dict[str, Any] = {}
    for k, v in props.items():
        if isinstance(v, np.datetime64):
            out[str(k)] = str(v)
        elif isinstance(v, np.generic):
            out[str(k)] = v.item()
        elif isinstance(v, (str, int, float, bool)) or v is None:
            out[str(k)] = v
        elif hasattr(v, "isoformat"):
            out[str(k)] = v.isoformat()
        else:
            out[str(k)] = str(v)
    return out
