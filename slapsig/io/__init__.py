"""Read recordings: one :func:`read` for every file format.

``slapsig.read(path, channels=None)`` picks the reader from the file
extension (one module per format), applies the channel map (or guesses
roles), checks for NaN/inf samples and returns a calibrated
:class:`~slapsig.io.recording.Recording`:

=================  =====================================  ============
extension          reader                                 needs
=================  =====================================  ============
.tdms              :func:`slapsig.io.tdms.read_tdms`      npTDMS
.csv .tsv .txt     :func:`slapsig.io.delimited.read_delimited`
.wav               :func:`slapsig.io.wav.read_wav`        scipy
.mf4 .mdf .dat     :func:`slapsig.io.mdf.read_mdf`        ``slapsig[mdf]``
.uff .unv          :func:`slapsig.io.uff.read_uff`        ``slapsig[uff]``
=================  =====================================  ============
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import os
import warnings
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from slapsig.errors import DataWarning, FileFormatError
from slapsig.io.nonfinite import handle_nonfinite
from slapsig.io.quality import ChannelQuality, quality
from slapsig.io.raw import RangedSource, RawChannel, RawFile, check_file, sha256_of
from slapsig.io.recording import Channel, Recording, RecordingMeta

if TYPE_CHECKING:  # slapsig.io.channelmap imports slapsig.io.raw: import it where used
    from slapsig.io.channelmap import ChannelMap

__all__ = ["read", "read_raw", "quality", "ChannelQuality", "RawChannel", "RawFile", "READERS"]

#: extension -> (module, function, format name)
READERS: dict[str, tuple[str, str, str]] = {
    ".tdms": ("slapsig.io.tdms", "read_tdms", "tdms"),
    ".csv": ("slapsig.io.delimited", "read_delimited", "csv"),
    ".tsv": ("slapsig.io.delimited", "read_delimited", "csv"),
    ".txt": ("slapsig.io.delimited", "read_delimited", "csv"),
    ".wav": ("slapsig.io.wav", "read_wav", "wav"),
    ".mf4": ("slapsig.io.mdf", "read_mdf", "mdf"),
    ".mdf": ("slapsig.io.mdf", "read_mdf", "mdf"),
    ".dat": ("slapsig.io.mdf", "read_mdf", "mdf"),
    ".uff": ("slapsig.io.uff", "read_uff", "uff"),
    ".unv": ("slapsig.io.uff", "read_uff", "uff"),
}


def read_raw(path: str | os.PathLike[str], cmap: ChannelMap | None = None, **options: Any) -> RawFile:
    """Read a file's uncalibrated channels with the reader its extension names.

    ``cmap`` passes the map's CSV settings ([recording] time /
    sample_rate_hz, and the sources it needs) to the CSV reader.

    Raises
    ------
    FileFormatError
        Missing or empty file, unknown extension, unreadable content.
    """
    p = check_file(path)
    ext = p.suffix.lower()
    if ext not in READERS:
        raise FileFormatError(
            f"{p}: unknown file type {ext or '(no extension)'!r}; slapsig reads {', '.join(sorted(READERS))}"
        )
    mod, fn, fmt = READERS[ext]
    reader = getattr(importlib.import_module(mod), fn)
    if fmt == "csv" and cmap is not None:
        options.setdefault("time", cmap.time)
        options.setdefault("sample_rate_hz", cmap.sample_rate_hz)
        options.setdefault("usecols", [c.source for c in cmap.channels])
    if options.get("allow_truncated") is not None and "allow_truncated" not in inspect.signature(reader).parameters:
        options.pop("allow_truncated")  # only TDMS tells a truncated file from a damaged one
    return _plausible_rates(reader(p, **options))


def _plausible_rates(raw: RawFile) -> RawFile:
    """The file with channels at an impossible sample rate (a corrupt header:
    a WAV at 4.29e9 Hz) moved to ``skipped``, as damaged."""
    from slapsig.io.limits import SAMPLE_RATE_HZ, check_range

    bad = [c for c in raw.channels if not check_range(c.fs, *SAMPLE_RATE_HZ)]
    if not bad:
        return raw
    lo, hi = SAMPLE_RATE_HZ
    why = {
        c.source: f"its sample rate {c.fs:.4g} Hz is not a rate a DAQ records at ({lo:g} Hz to {hi:g} Hz): the "
        "file's header is corrupt"
        for c in bad
    }
    keep = [c for c in raw.channels if c.source not in why]
    return dataclasses.replace(raw, channels=keep, skipped={**raw.skipped, **why}, damaged=raw.damaged | frozenset(why))


def _warn_skipped(raw: RawFile, mapped: bool) -> None:
    """Say which channels could not be read: those of a damaged file always,
    one warning per reason naming them; the others (text channels, single
    samples...) when no map chose the channels."""
    by_reason: dict[str, list[str]] = {}
    for src, why in raw.skipped.items():
        if src in raw.damaged:
            by_reason.setdefault(why, []).append(src)
        elif not mapped:
            warnings.warn(f"{raw.path.name}: channel {src!r} skipped: {why}", DataWarning, stacklevel=3)
    for why, srcs in by_reason.items():
        shown = ", ".join(repr(s) for s in srcs[:5]) + (f" and {len(srcs) - 5} more" if len(srcs) > 5 else "")
        n = len(srcs)
        warnings.warn(
            f"{raw.path.name}: {n} channel{'s' if n > 1 else ''} lost to a damaged file ({shown}): {why}",
            DataWarning,
            stacklevel=3,
        )


def read(
    path: str | os.PathLike[str],
    channels: str | os.PathLike[str] | ChannelMap | Mapping[str, Any] | None = None,
    *,
    nonfinite: str = "raise",
    max_gap: int = 0,
    **options: Any,
) -> Recording:
    """Read a recording and calibrate it to SI units.

    Parameters
    ----------
    path : path-like
        A TDMS, CSV/TSV, WAV, MDF or UFF file.
    channels : path, ChannelMap or dict, optional
        Channel map (TOML path, :class:`~slapsig.io.channelmap.ChannelMap`, or
        the TOML content as a dict).  Without one, roles and sides are
        guessed from channel names and units, with a warning for each guess.
    nonfinite : {"raise", "interpolate", "keep"}
        What NaN/inf samples do: an error naming the channel (default),
        linear interpolation of runs up to ``max_gap`` samples, or nothing.
    max_gap : int
        Longest run of NaN/inf samples that ``interpolate`` fills.
    **options
        Passed to the format's reader (e.g. ``lazy=True`` for TDMS,
        ``sample_rate_hz=`` for CSV without a time column, ``resample_hz=``
        for non-uniform MDF channels).

    Returns
    -------
    Recording
        Channels in SI units; ``meta`` holds the source file, its sha256,
        the map, engine/speed/torque and the file's properties.

    Raises
    ------
    FileFormatError, ChannelMapError, ChannelError, MissingDependencyError
    """
    from slapsig.io.channelmap import as_channel_map, build_channels

    cmap = as_channel_map(channels)
    raw = read_raw(path, cmap, **options)
    _warn_skipped(raw, mapped=cmap is not None)
    if cmap is None:
        if raw.format == "wav":
            warnings.warn(
                f"{raw.path.name}: WAV samples carry no units; read as fractions of full scale (unit FS, role "
                "other): give a channel map with sensitivity (and full_scale in V) to calibrate them",
                DataWarning,
                stacklevel=2,
            )
        if not raw.channels:
            why = "; ".join(f"{s}: {w}" for s, w in list(raw.skipped.items())[:5])
            raise FileFormatError(f"{raw.path}: no channel with samples to read{f' ({why})' if why else ''}")
    if cmap is not None and raw.format != "csv" and (cmap.time is not None or cmap.sample_rate_hz is not None):
        warnings.warn(
            f"channel map {cmap.origin}: [recording] time / sample_rate_hz apply to CSV files only; "
            f"{raw.path.name} has its own time base",
            DataWarning,
            stacklevel=2,
        )
    pairs = build_channels(raw, cmap)
    chans = []
    for info, rc in pairs:
        src = rc.data if rc.daq_range is None else RangedSource(rc.data, rc.daq_range)
        ch = Channel(info, src)
        chans.append(handle_nonfinite(ch, nonfinite, max_gap, where=str(raw.path)))
    props = dict(raw.properties)
    meta = RecordingMeta(
        engine=(cmap.engine if cmap and cmap.engine else _prop(props, "engine", str)),
        speed_rpm=(cmap.speed_rpm if cmap and cmap.speed_rpm is not None else _speed_property(props, raw.path.name)),
        torque_nm=(cmap.torque_nm if cmap and cmap.torque_nm is not None else _prop(props, "torque_nm", float)),
        source_file=str(raw.path),
        sha256=sha256_of(raw.path),
        channel_map=cmap.origin if cmap else "",
        extra={
            "format": raw.format,
            "file_properties": props,
            "channel_properties": {info.name: dict(rc.properties) for info, rc in pairs if rc.properties},
            "skipped": dict(raw.skipped),
            "unmapped": [s for s in raw.sources() if s not in {rc.source for _, rc in pairs}],
        },
    )
    how = f"with channel map {cmap.origin}" if cmap else "roles guessed"
    return Recording(tuple(chans), meta, (f"read {raw.path.name} ({raw.format}, {how})",))


def _speed_property(props: Mapping[str, Any], name: str) -> float | None:
    """The file's ``speed_rpm`` property, when it is a plausible crank speed (else warned and left out)."""
    from slapsig.io.limits import SPEED_RPM, check_range

    v = _prop(props, "speed_rpm", float)
    if v is not None and not check_range(v, *SPEED_RPM):
        warnings.warn(
            f"{name}: its speed_rpm property {v!r} is not a crank speed ({SPEED_RPM[0]:g}-{SPEED_RPM[1]:g} rpm); "
            "ignored (give the speed with --rpm or speed_rpm in a channel map)",
            DataWarning,
            stacklevel=3,
        )
        return None
    return v


def _prop(props: Mapping[str, Any], key: str, kind: type) -> Any:
    v = props.get(key)
    if v is None:
        return None
    try:
        return kind(v)
    except (TypeError, ValueError):
        return None
