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
from dataclasses import dataclass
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


def _open_mdf(path: str) -> Any:
    asammdf = _asammdf(Path(path))
    try:
        return asammdf.MDF(path)
    except Exception as e:  # MdfException, struct errors on truncated files ...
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
        s = m.get(
            group=self.group,
            index=self.index,
            raw=self.raw,
            record_offset=start,
            record_count=stop - start,
            samples_only=True,
        )[0]
        return np.asarray(s)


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
    """
    p = check_file(path)
    if text_channels not in ("skip", "raw"):
        raise FileFormatError(f"text_channels={text_channels!r}: expected 'skip' or 'raw'")
    m = _files.get(p)
    labels = []
    for grp in m.groups:
        acq = getattr(grp.channel_group, "acq_name", "") or ""
        labels.append(acq)
    counts = collections.Counter(labels)
    labels = [lab if lab and counts[lab] == 1 else str(gi) for gi, lab in enumerate(labels)]

    found: list[dict[str, Any]] = []
    skipped: dict[str, str] = {}
    for gi, grp in enumerate(m.groups):
        chs = grp.channels
        master_idx = getattr(m, "masters_db", {}).get(gi)
        n = int(grp.channel_group.cycles_nr)
        names = [
            (ci, c.name) for ci, c in enumerate(chs) if ci != master_idx and c.channel_type != 2 and c.channel_type != 3
        ]
        if not names:
            continue
        try:
            t = np.asarray(m.get_master(gi), dtype=np.float64)
        except Exception as e:
            for _, nm in names:
                skipped[f"{labels[gi]}/{nm}"] = f"its group's time channel cannot be read ({e})"
            continue
        resampled = None
        try:
            fs, t0 = rate_from_times(t, f"{p}: group {labels[gi]!r} time channel")
        except FileFormatError as e:
            if resample_hz is None:
                why = str(e).split(": ", 2)[-1] if t.size >= 2 else f"it has {t.size} sample(s)"
                for _, nm in names:
                    skipped[f"{labels[gi]}/{nm}"] = (
                        f"its group is not uniformly sampled ({why.split(';')[0]}); pass resample_hz= to resample"
                    )
                continue
            if t.size < 2:
                for _, nm in names:
                    skipped[f"{labels[gi]}/{nm}"] = f"its group has {t.size} sample(s)"
                continue
            fs, t0 = float(resample_hz), float(t[0])
            resampled = t0 + np.arange(int(np.floor((t[-1] - t0) * fs)) + 1) / fs
        for ci, nm in names:
            src = f"{labels[gi]}/{nm}"
            try:
                sig = m.get(group=gi, index=ci, record_count=2)
            except Exception as e:
                skipped[src] = f"asammdf cannot read it ({e})"
                continue
            samples = np.asarray(sig.samples)
            raw = False
            if samples.ndim > 1 or samples.dtype.names:
                skipped[src] = "it is an array/structure channel"
                continue
            if samples.dtype.kind not in "fiub":
                if text_channels == "skip":
                    skipped[src] = "its values are text (a value table); pass text_channels='raw' for the integer codes"
                    continue
                raw = True
            found.append(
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
    name_counts = collections.Counter(f["name"] for f in found)
    chans = []
    for f in found:
        if f["resampled"] is not None:
            y = np.asarray(m.get(group=f["gi"], index=f["ci"], raw=f["raw"], samples_only=True)[0], dtype=np.float64)
            arr = np.interp(f["resampled"], f["t"], y)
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
    props: dict[str, Any] = {"version": str(m.version)}
    try:
        props["start_time"] = m.header.start_time.isoformat()
        props.update(plain_properties({"comment": m.header.comment}) if m.header.comment else {})
    except Exception:  # header fields differ between MDF versions
        pass
    return RawFile(p, "mdf", chans, props, skipped)
