"""Recordings: calibrated channels in SI units with their info records.

A :class:`Recording` is an immutable bundle of :class:`Channel` objects plus
recording metadata (:class:`RecordingMeta`) and a processing history.  Every
operation (:meth:`Recording.pick`, :meth:`Recording.crop`, ...) returns a new
object and never changes the original; channel data are read-only arrays.

Channel samples may live on disk: a channel reads them through a
:class:`DataSource` (``read(start, stop)`` of raw samples) and applies its
calibration ``si = (raw - offset) * scale`` on access.  ``Channel.data``
loads (and caches) the whole channel; ``Channel.read`` and
``Channel.iter_blocks`` give parts of it without loading the rest, which is
how long recordings are processed with bounded memory.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from slapsig.errors import ChannelError, SignalError

__all__ = [
    "ROLES",
    "SIDES",
    "SI_UNITS",
    "Calibration",
    "EncoderInfo",
    "ChannelInfo",
    "DataSource",
    "ArraySource",
    "Channel",
    "RecordingMeta",
    "Recording",
]

#: Channel roles (DESIGN.md, Conventions).
ROLES: tuple[str, ...] = (
    "acceleration",
    "sound_pressure",
    "cylinder_pressure",
    "encoder",
    "encoder_index",
    "force",
    "velocity",
    "other",
)

#: Sides of the engine a transducer sits on; ``None`` when it has none.
SIDES: tuple[str, ...] = ("TS", "ATS")

#: SI unit of each role once calibrated.  ``other`` keeps whatever unit it
#: came with; encoder channels are voltages (or logic levels) until decoded.
SI_UNITS: Mapping[str, str] = {
    "acceleration": "m/s^2",
    "sound_pressure": "Pa",
    "cylinder_pressure": "Pa",
    "encoder": "V",
    "encoder_index": "V",
    "force": "N",
    "velocity": "m/s",
}


@dataclass(frozen=True)
class Calibration:
    """Linear calibration from raw samples to SI: ``si = (raw - offset) * scale``.

    Attributes
    ----------
    scale : float
        SI units per raw unit (1 / sensitivity, after unit conversion).
    offset : float
        Raw-unit offset subtracted before scaling.
    raw_unit : str
        Unit of the raw samples as stored in the file (e.g. ``"V"``, ``"g"``).
    description : str
        How the calibration came about, for reports (e.g.
        ``"sensitivity 10.2 mV/(m/s^2)"`` or ``"unit g -> m/s^2"``).
    """

    scale: float = 1.0
    offset: float = 0.0
    raw_unit: str = ""
    description: str = "identity"

    def apply(self, raw: np.ndarray) -> np.ndarray:
        """Return calibrated float64 samples (a new array).

        A raw value whose calibrated value exceeds the float64 range becomes
        +-inf without a numpy warning; it counts as a non-finite sample
        (:func:`slapsig.io.nonfinite.handle_nonfinite`, :func:`slapsig.io.quality`).
        """
        out = np.asarray(raw, dtype=np.float64)
        with np.errstate(over="ignore", invalid="ignore"):
            if self.offset != 0.0:
                out = out - self.offset
            if self.scale != 1.0:
                out = out * self.scale
            elif out is raw:
                out = out.copy()
        return out


@dataclass(frozen=True)
class EncoderInfo:
    """Shaft-encoder properties of an ``encoder`` channel (from the channel map).

    Attributes
    ----------
    pulses_per_rev : int
        Tooth positions per revolution, missing teeth included.
    missing_teeth : int
        Teeth missing from the wheel (e.g. 2 for a 60-2 wheel); the gap is the
        reference mark.  0 when an index channel gives the reference.
    tdc_offset_deg : float or None
        Crank angle of the index pulse (or of the gap) after firing TDC, in
        degrees; ``None`` to have it estimated from the cylinder pressure.
    """

    pulses_per_rev: int
    missing_teeth: int = 0
    tdc_offset_deg: float | None = None


@dataclass(frozen=True)
class ChannelInfo:
    """The validated info record of one channel (cf. MNE's ``info['chs']``).

    Attributes
    ----------
    name : str
        Name inside slapsig (the channel map's key, or the file's name).
    role : str
        One of :data:`ROLES`.
    side : str or None
        ``"TS"``, ``"ATS"`` or ``None``.
    unit : str
        Unit of the calibrated samples; the SI unit of the role
        (:data:`SI_UNITS`) unless the role is ``other``.
    fs : float
        Sample rate in Hz.
    t0 : float
        Time of the first sample in s (``wf_start_offset`` in TDMS).
    source : str
        Where the samples come from in the file (``"group/channel"``, a CSV
        column, a WAV channel number).
    calibration : Calibration
        Raw-to-SI calibration.
    encoder : EncoderInfo or None
        Encoder properties for ``encoder`` channels.
    guessed : str
        Empty when role and side came from a channel map; otherwise how they
        were guessed (reported by ``slapsig info``).
    """

    name: str
    role: str
    side: str | None
    unit: str
    fs: float
    t0: float = 0.0
    source: str = ""
    calibration: Calibration = field(default_factory=Calibration)
    encoder: EncoderInfo | None = None
    guessed: str = ""

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise ChannelError(f"channel {self.name!r}: unknown role {self.role!r}; expected one of {', '.join(ROLES)}")
        if self.side is not None and self.side not in SIDES:
            raise ChannelError(f"channel {self.name!r}: unknown side {self.side!r}; expected 'TS', 'ATS' or none")
        if not (np.isfinite(self.fs) and self.fs > 0):
            raise ChannelError(f"channel {self.name!r}: sample rate {self.fs!r} Hz is not a positive number")


@runtime_checkable
class DataSource(Protocol):
    """Raw samples of one channel, readable in parts.

    ``n`` is the number of samples; ``read(start, stop)`` returns raw samples
    ``[start, stop)`` as a 1-D numpy array (any numeric dtype).
    """

    n: int

    def read(self, start: int, stop: int) -> np.ndarray: ...


@dataclass(frozen=True, eq=False)
class ArraySource:
    """A :class:`DataSource` over an in-memory array."""

    array: np.ndarray

    @property
    def n(self) -> int:
        return int(self.array.shape[0])

    def read(self, start: int, stop: int) -> np.ndarray:
        return self.array[start:stop]


@dataclass(frozen=True, eq=False)
class Channel:
    """One channel: its info record and its samples.

    Build in-memory channels with :meth:`Channel.from_array`.  Samples
    ``[start, stop)`` of ``source`` belong to the channel (cropping moves
    these bounds without reading anything).
    """

    info: ChannelInfo
    source: DataSource
    start: int = 0
    stop: int | None = None

    def __post_init__(self) -> None:
        stop = self.source.n if self.stop is None else self.stop
        if not (0 <= self.start <= stop <= self.source.n):
            raise ChannelError(
                f"channel {self.info.name!r}: sample range [{self.start}, {stop}) outside [0, {self.source.n})"
            )
        object.__setattr__(self, "stop", stop)

    # -- construction -------------------------------------------------
    @classmethod
    def from_array(
        cls,
        data: np.ndarray | Sequence[float],
        fs: float,
        name: str,
        role: str = "other",
        side: str | None = None,
        unit: str | None = None,
        t0: float = 0.0,
        **info: Any,
    ) -> Channel:
        """Make a channel from samples already in SI units.

        ``unit`` defaults to the SI unit of ``role``.  The array is copied
        and made read-only, so later changes to ``data`` do not leak in.
        """
        arr = np.array(data, dtype=np.float64)
        if arr.ndim != 1:
            raise ChannelError(f"channel {name!r}: expected 1-D samples, got shape {arr.shape}")
        arr.setflags(write=False)
        if unit is None:
            unit = SI_UNITS.get(role, "")
        ci = ChannelInfo(name=name, role=role, side=side, unit=unit, fs=float(fs), t0=float(t0), **info)
        return cls(ci, ArraySource(arr))

    def replace(self, data: np.ndarray | None = None, **info: Any) -> Channel:
        """Return a new channel with new samples (SI, same length or not)
        and/or changed info fields; the calibration of new samples is the
        identity because they are already SI."""
        new_info = dataclasses.replace(self.info, **info) if info else self.info
        if data is None:
            return Channel(new_info, self.source, self.start, self.stop)
        arr = np.array(data, dtype=np.float64)
        arr.setflags(write=False)
        new_info = dataclasses.replace(new_info, calibration=Calibration(raw_unit=new_info.unit, description="SI"))
        return Channel(new_info, ArraySource(arr))

    # -- properties ---------------------------------------------------
    @property
    def name(self) -> str:
        return self.info.name

    @property
    def role(self) -> str:
        return self.info.role

    @property
    def side(self) -> str | None:
        return self.info.side

    @property
    def unit(self) -> str:
        return self.info.unit

    @property
    def fs(self) -> float:
        return self.info.fs

    @property
    def t0(self) -> float:
        """Time of this channel's first sample in s."""
        return self.info.t0 + self.start / self.info.fs

    @property
    def n(self) -> int:
        return int(self.stop) - self.start  # type: ignore[operator]

    def __len__(self) -> int:
        return self.n

    @property
    def duration(self) -> float:
        """Duration in s (n / fs)."""
        return self.n / self.fs

    @property
    def t_end(self) -> float:
        """Time just after the last sample in s."""
        return self.t0 + self.duration

    def times(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Sample times in s of samples ``[start, stop)`` of this channel."""
        stop = self.n if stop is None else stop
        return self.t0 + np.arange(start, stop, dtype=np.float64) / self.fs

    # -- samples ------------------------------------------------------
    def read(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Return calibrated samples ``[start, stop)`` (relative to this
        channel) as a new float64 array, reading only those from the source."""
        stop = self.n if stop is None else min(stop, self.n)
        start = max(0, start)
        if stop <= start:
            return np.empty(0, dtype=np.float64)
        raw = self.source.read(self.start + start, self.start + stop)
        return self.info.calibration.apply(raw)

    @functools.cached_property
    def data(self) -> np.ndarray:
        """All calibrated samples (float64, read-only, loaded once)."""
        out = self.read()
        out.setflags(write=False)
        return out

    def iter_blocks(self, block: int, overlap: int = 0) -> Iterator[tuple[int, np.ndarray]]:
        """Yield ``(start, samples)`` blocks of ``block`` samples that overlap
        their predecessor by ``overlap`` samples, reading each from the source."""
        if block <= overlap:
            raise SignalError(f"block length {block} must exceed overlap {overlap}")
        step = block - overlap
        for s in range(0, max(self.n - overlap, 1), step):
            yield s, self.read(s, s + block)

    def crop(self, tmin: float | None = None, tmax: float | None = None) -> Channel:
        """Return the samples with ``tmin <= t < tmax`` (times in s), without
        reading them."""
        i0 = 0 if tmin is None else int(np.ceil((tmin - self.t0) * self.fs - 1e-9))
        i1 = self.n if tmax is None else int(np.ceil((tmax - self.t0) * self.fs - 1e-9))
        i0 = min(max(i0, 0), self.n)
        i1 = min(max(i1, i0), self.n)
        return Channel(self.info, self.source, self.start + i0, self.start + i1)

    def __repr__(self) -> str:
        side = f" {self.side}" if self.side else ""
        return (
            f"<Channel {self.name!r} ({self.role}{side}, {self.unit}) {self.n} samples "
            f"at {self.fs:g} Hz, t0={self.t0:g} s>"
        )


@dataclass(frozen=True)
class RecordingMeta:
    """Recording-level metadata.

    Attributes
    ----------
    engine : str or None
        Bundled engine name or path of an engine TOML (from the channel map).
    speed_rpm, torque_nm : float or None
        Nominal operating point (channel map or file properties).
    source_file : str
        Path of the file read.
    sha256 : str
        SHA-256 of that file, so that a report identifies its input.
    channel_map : str
        Path of the channel map used, or ``""`` when roles were guessed.
    extra : Mapping
        Other file properties worth keeping (author, date, DAQ settings).
    """

    engine: str | None = None
    speed_rpm: float | None = None
    torque_nm: float | None = None
    source_file: str = ""
    sha256: str = ""
    channel_map: str = ""
    extra: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Recording:
    """Calibrated channels of one test-cell recording.

    Channels may have different sample rates and lengths.  Index by name
    (``rec["acc_ts"]``), iterate over channels, select with :meth:`pick`.
    """

    channels: tuple[Channel, ...]
    meta: RecordingMeta = field(default_factory=RecordingMeta)
    history: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "channels", tuple(self.channels))
        names = [c.name for c in self.channels]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ChannelError(f"duplicate channel names in recording: {', '.join(dup)}")

    # -- access -------------------------------------------------------
    @property
    def names(self) -> list[str]:
        return [c.name for c in self.channels]

    def __iter__(self) -> Iterator[Channel]:
        return iter(self.channels)

    def __len__(self) -> int:
        return len(self.channels)

    def __contains__(self, name: object) -> bool:
        return name in self.names

    def __getitem__(self, name: str) -> Channel:
        for c in self.channels:
            if c.name == name:
                return c
        raise ChannelError(
            f"no channel {name!r} in {self.meta.source_file or 'recording'}; channels: {', '.join(self.names)}"
        )

    def pick(
        self,
        names: str | Sequence[str] | None = None,
        role: str | Sequence[str] | None = None,
        side: str | None = None,
    ) -> Recording:
        """Return a recording with the channels selected by name, role and/or side."""
        chans: list[Channel] = list(self.channels)
        if names is not None:
            wanted = [names] if isinstance(names, str) else list(names)
            chans = [self[n] for n in wanted]
        if role is not None:
            roles = {role} if isinstance(role, str) else set(role)
            chans = [c for c in chans if c.role in roles]
        if side is not None:
            chans = [c for c in chans if c.side == side]
        return self._new(chans, f"pick(names={names!r}, role={role!r}, side={side!r})")

    def by_role(self, role: str, side: str | None = None, required: bool = True) -> Channel | None:
        """Return the single channel of ``role`` (and ``side``).

        Raises
        ------
        ChannelError
            If ``required`` and there is none, or if there are several.
        """
        found = [c for c in self.channels if c.role == role and (side is None or c.side == side)]
        what = role + (f" ({side})" if side else "")
        if len(found) > 1:
            raise ChannelError(
                f"{len(found)} channels have role {what}: {', '.join(c.name for c in found)}; "
                "pick one (channels=...) or give roles in a channel map"
            )
        if not found:
            if required:
                raise ChannelError(
                    f"no channel with role {what} in {self.meta.source_file or 'recording'}; "
                    "say which channel it is in a channel map (--channels MAP.toml)"
                )
            return None
        return found[0]

    # -- time ---------------------------------------------------------
    @property
    def t_start(self) -> float:
        return min((c.t0 for c in self.channels), default=0.0)

    @property
    def t_end(self) -> float:
        """Time just after the last sample of any channel (its t0 + n / fs) in s."""
        return max((c.t_end for c in self.channels), default=0.0)

    @property
    def t_last(self) -> float:
        """Time of the last sample of any channel in s."""
        return max((c.t0 + (c.n - 1) / c.fs for c in self.channels if c.n), default=self.t_start)

    @property
    def duration(self) -> float:
        """Span of the sample times in s: from the first sample of any channel to
        the last of any (a channel of two samples 12.4 s apart spans 12.4 s,
        not the 24.8 s of its n / fs)."""
        return self.t_last - self.t_start

    def crop(self, tmin: float | None = None, tmax: float | None = None) -> Recording:
        """Return the part with ``tmin <= t < tmax`` of every channel (no data read)."""
        return self._new([c.crop(tmin, tmax) for c in self.channels], f"crop({tmin!r}, {tmax!r})")

    # -- derived objects ----------------------------------------------
    def with_channels(self, channels: Sequence[Channel], note: str) -> Recording:
        """Return a recording whose channels of the same names are replaced
        by ``channels`` (new names are appended); ``note`` goes into history."""
        new = {c.name: c for c in channels}
        out = [new.pop(c.name, c) for c in self.channels] + list(new.values())
        return self._new(out, note)

    def _new(self, channels: Sequence[Channel], note: str) -> Recording:
        return Recording(tuple(channels), self.meta, self.history + (note,))

    def to_dataframe(self, names: Sequence[str] | None = None) -> Any:
        """Return the channels as a pandas DataFrame indexed by time in s.

        All selected channels must share sample rate and start time; select
        (``pick``) or resample first otherwise.
        """
        import pandas as pd

        chans = self.channels if names is None else tuple(self[n] for n in names)
        if not chans:
            raise ChannelError("no channels to put into a DataFrame")
        fs = {c.fs for c in chans}
        t0 = {round(c.t0 * c.fs, 6) for c in chans}
        n = {c.n for c in chans}
        if len(fs) > 1 or len(t0) > 1 or len(n) > 1:
            raise SignalError(
                "channels differ in sample rate, start time or length "
                f"({', '.join(f'{c.name}: {c.fs:g} Hz, {c.n} samples' for c in chans)}); "
                "pick channels of one rate for a DataFrame"
            )
        c0 = chans[0]
        df = pd.DataFrame({c.name: c.data for c in chans}, index=pd.Index(c0.times(), name="time_s"))
        df.attrs["units"] = {c.name: c.unit for c in chans}
        return df

    def __repr__(self) -> str:
        src = f" from {self.meta.source_file}" if self.meta.source_file else ""
        return f"<Recording{src}: {len(self.channels)} channels, {self.duration:g} s>"
