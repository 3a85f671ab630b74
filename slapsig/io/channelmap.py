"""Channel maps: which file channel is which transducer, and its calibration.

A channel map is a TOML file (contract in DESIGN.md, "Channel map")::

    [recording]
    engine = "honda-crf450r"
    speed_rpm = 3500
    torque_nm = 40
    time = 1                        # CSV: time column (name or 1-based number)
    # sample_rate_hz = 51200        # ... or the sample rate instead

    [channels.acc_ts]
    source = "Block/Accel TS"       # "group/channel" (TDMS), column (CSV), number (WAV)
    role = "acceleration"
    side = "TS"
    sensitivity = 10.2              # raw unit per measured unit
    sensitivity_unit = "mV/(m/s^2)"
    offset = 0.0                    # in the stored unit, subtracted first

Further channel keys: ``charge_gain`` + ``charge_gain_unit`` (charge
amplifier, with a ``pC/bar`` sensitivity), ``unit`` (unit of the stored
samples when the file gives none, or gives a wrong one), ``full_scale`` (WAV:
volts at digital full scale, default 1 V), ``input_range = [low, high]``
(the acquisition's range in the stored unit, where the file does not say:
samples there count as clipped, :func:`slapsig.io.quality`), and for ``role = "encoder"``
``pulses_per_rev``, ``missing_teeth``, ``tdc_offset_deg``.

Calibration (:func:`calibrate`): with a sensitivity, the stored samples must
be in its raw unit (volts; a file without a unit is taken as the SI raw unit,
V or C); without one, a stored unit of the role's SI dimension (``g``,
``bar``, ``mm/s``) is converted to SI.  Role ``other`` keeps the stored unit.

Without a map, :func:`build_channels` guesses roles and sides
(:mod:`slapsig.io.guess`), says so in ``ChannelInfo.guessed`` and a warning, and
refuses ambiguous guesses with a message that shows how to write the map.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from model.data import read_toml
from model.units import UnitError, parse_unit, sensitivity_scale
from slapsig.errors import ChannelError, ChannelGuessWarning, ChannelMapError
from slapsig.io.guess import SIDED_ROLES, guess_role, name_tokens
from slapsig.io.limits import (
    GENERIC_MAGNITUDE,
    MAX_PULSES_PER_REV,
    SI_MAGNITUDE,
    SPEED_RPM,
    TDC_OFFSET_DEG,
    sensitivity_range,
)
from slapsig.io.raw import RawChannel, RawFile
from slapsig.io.recording import ROLES, SI_UNITS, SIDES, Calibration, ChannelInfo, EncoderInfo

__all__ = [
    "ChannelSpec",
    "ChannelMap",
    "load_channel_map",
    "channel_map_from_dict",
    "as_channel_map",
    "calibrate",
    "build_channels",
    "find_source",
]

_RECORDING_KEYS = ("engine", "speed_rpm", "torque_nm", "time", "sample_rate_hz")
_CHANNEL_KEYS = (
    "source",
    "role",
    "side",
    "sensitivity",
    "sensitivity_unit",
    "charge_gain",
    "charge_gain_unit",
    "offset",
    "unit",
    "full_scale",
    "input_range",
    "pulses_per_rev",
    "missing_teeth",
    "tdc_offset_deg",
)
_ENCODER_KEYS = ("pulses_per_rev", "missing_teeth", "tdc_offset_deg")
#: Column-name unit suffixes to suggest per role (slapsig.io.delimited.UNIT_SUFFIXES).
_EXAMPLE_SUFFIX = {
    "acceleration": "ms2",
    "sound_pressure": "Pa",
    "cylinder_pressure": "bar",
    "force": "N",
    "velocity": "mm_s",
}
_EXAMPLE = (
    '[channels.acc_ts] source = "<file channel>", role = "acceleration", side = "TS", '
    'sensitivity = 10.2, sensitivity_unit = "mV/(m/s^2)"'
)


@dataclass(frozen=True)
class ChannelSpec:
    """One ``[channels.<name>]`` table of a channel map (validated)."""

    name: str
    source: str | int
    role: str
    side: str | None = None
    sensitivity: float | None = None
    sensitivity_unit: str | None = None
    charge_gain: float | None = None
    charge_gain_unit: str | None = None
    offset: float = 0.0
    unit: str | None = None
    full_scale: float | None = None
    pulses_per_rev: int | None = None
    missing_teeth: int = 0
    tdc_offset_deg: float | None = None
    input_range: tuple[float, float] | None = None


@dataclass(frozen=True)
class ChannelMap:
    """A validated channel map.

    Attributes
    ----------
    channels : tuple of ChannelSpec
    engine : str or None
    speed_rpm, torque_nm : float or None
    time : str or int or None
        CSV time column (header name, or 1-based number).
    sample_rate_hz : float or None
        Sample rate for files without a time base (CSV without time column).
    origin : str
        Where the map came from (its path, or ``"<dict>"``), for messages.
    """

    channels: tuple[ChannelSpec, ...]
    engine: str | None = None
    speed_rpm: float | None = None
    torque_nm: float | None = None
    time: str | int | None = None
    sample_rate_hz: float | None = None
    origin: str = "<dict>"

    def __getitem__(self, name: str) -> ChannelSpec:
        for c in self.channels:
            if c.name == name:
                return c
        raise KeyError(name)

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.channels]


# -- loading and validation ----------------------------------------------


def load_channel_map(path: str | os.PathLike[str]) -> ChannelMap:
    """Load and validate a channel map TOML file.

    Raises
    ------
    ChannelMapError
        Missing file, TOML syntax error (with line and column), unknown
        keys, bad roles/sides/units/sensitivities; the message names the
        file and the key.
    """
    p = Path(path)
    if not p.is_file():
        raise ChannelMapError(f"channel map {p} does not exist; check the path given with channels=/--channels")
    return channel_map_from_dict(read_toml(p, ChannelMapError, f"channel map {p}"), origin=str(p))


def as_channel_map(channels: str | os.PathLike[str] | ChannelMap | Mapping[str, Any] | None) -> ChannelMap | None:
    """Accept a path, a :class:`ChannelMap`, a dict of TOML content, or None."""
    if channels is None or isinstance(channels, ChannelMap):
        return channels
    if isinstance(channels, Mapping):
        return channel_map_from_dict(channels)
    if isinstance(channels, (str, os.PathLike)):
        return load_channel_map(channels)
    raise ChannelMapError(f"channels={channels!r} is not a channel map; give a TOML path, a ChannelMap or a dict")


def _number(
    where: str,
    key: str,
    v: Any,
    *,
    positive: bool = False,
    integer: bool = False,
    minimum: float | None = None,
    within: tuple[float, float] | None = None,
    unit: str = "",
) -> float | int:
    kind = "an integer" if integer else "a number"
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (integer and not isinstance(v, int)):
        raise ChannelMapError(f"{where} {key} = {v!r}: expected {kind}")
    if not math.isfinite(v):
        raise ChannelMapError(f"{where} {key} = {v!r}: expected a finite number")
    if positive and v <= 0:
        raise ChannelMapError(f"{where} {key} = {v!r}: must be positive")
    if minimum is not None and v < minimum:
        raise ChannelMapError(f"{where} {key} = {v!r}: must be at least {minimum:g}")
    if within is not None and not within[0] <= v <= within[1]:
        u = f" {unit}" if unit else ""
        raise ChannelMapError(f"{where} {key} = {v!r}: expected {within[0]:g} to {within[1]:g}{u}")
    return v


def _check_sensitivity(where: str, role: str, sens: float, unit: str, s_si: float, raw_si: str, meas_si: str) -> None:
    """Refuse a sensitivity no transducer of ``role`` has (:data:`slapsig.io.limits.SENSITIVITY`)."""
    lo, hi = sensitivity_range(role, raw_si)
    if not lo <= s_si <= hi:
        gain = " with the charge gain" if raw_si == "V" and "C" in unit else ""
        raise ChannelMapError(
            f"{where} sensitivity = {sens!r} {unit}{gain} is {s_si:.3g} {raw_si}/({meas_si}); a {role} transducer has "
            f"{lo:g} to {hi:g} {raw_si}/({meas_si}): check the value and its sensitivity_unit"
        )


def _string(where: str, key: str, v: Any) -> str:
    if not isinstance(v, str) or not v.strip():
        raise ChannelMapError(f"{where} {key} = {v!r}: expected a non-empty string")
    return v


def _unknown(where: str, keys: Mapping[str, Any], accepted: tuple[str, ...]) -> None:
    bad = [k for k in keys if k not in accepted]
    if bad:
        raise ChannelMapError(
            f"{where}: unknown key{'s' if len(bad) > 1 else ''} {', '.join(map(repr, bad))}; "
            f"accepted: {', '.join(accepted)}"
        )


def channel_map_from_dict(data: Mapping[str, Any], origin: str = "<dict>") -> ChannelMap:
    """Validate the content of a channel map (as parsed from TOML).

    Raises
    ------
    ChannelMapError
        Naming ``origin`` and the offending table/key.
    """
    top = f"channel map {origin}"
    if not isinstance(data, Mapping):
        raise ChannelMapError(f"{top}: expected tables [recording] and [channels.<name>]")
    _unknown(top, data, ("recording", "channels"))
    rec = data.get("recording", {})
    if not isinstance(rec, Mapping):
        raise ChannelMapError(f"{top}: [recording] must be a table")
    where = f"{top}: [recording]"
    _unknown(where, rec, _RECORDING_KEYS)
    engine = _string(where, "engine", rec["engine"]) if "engine" in rec else None
    speed = None
    if "speed_rpm" in rec:
        speed = float(_number(where, "speed_rpm", rec["speed_rpm"], within=SPEED_RPM, unit="rpm"))
    torque = float(_number(where, "torque_nm", rec["torque_nm"])) if "torque_nm" in rec else None
    time: str | int | None = None
    if "time" in rec:
        t = rec["time"]
        if isinstance(t, int) and not isinstance(t, bool):
            time = int(_number(where, "time", t, integer=True, minimum=1))
        else:
            time = _string(where, "time", t)
    fs = (
        float(_number(where, "sample_rate_hz", rec["sample_rate_hz"], positive=True))
        if "sample_rate_hz" in rec
        else None
    )
    if time is not None and fs is not None:
        raise ChannelMapError(f"{where}: give either time (a time column) or sample_rate_hz, not both")

    chans = data.get("channels", {})
    if not isinstance(chans, Mapping) or not chans:
        raise ChannelMapError(f"{top}: no [channels.<name>] tables; add one per channel, e.g. {_EXAMPLE}")
    specs = [_channel_spec(top, name, tbl) for name, tbl in chans.items()]
    _check_duplicate_sources(top, specs)
    _check_sides(top, specs)
    return ChannelMap(tuple(specs), engine, speed, torque, time, fs, origin)


def _check_duplicate_sources(top: str, specs: list[ChannelSpec]) -> None:
    """Refuse two map entries that name the same source (each file channel is one transducer)."""
    seen: dict[str, str] = {}
    for sp in specs:
        key = str(sp.source)
        if key in seen:
            raise ChannelMapError(
                f"{top}: [channels.{seen[key]}] and [channels.{sp.name}] both have source = {sp.source!r}; "
                "each file channel is one transducer: map it once"
            )
        seen[key] = sp.name


def _check_sides(top: str, specs: list[ChannelSpec]) -> None:
    """Warn when the sides cannot be what the map means: several transducers
    of a role all on one side (none on the other, so no event can be told
    apart by side), or a side against the channel's own name (``acc_ats`` on
    TS).  Several transducers on one side are allowed: positions along the
    liner are common."""
    from slapsig.errors import DataWarning

    for role in SIDED_ROLES:
        sided = [sp for sp in specs if sp.role == role and sp.side is not None]
        sides = {sp.side for sp in sided}
        if len(sided) >= 2 and len(sides) == 1:
            (side,) = sides
            other = "ATS" if side == "TS" else "TS"
            warnings.warn(
                f"{top}: {', '.join(f'[channels.{sp.name}]' for sp in sided)} ({role}) are all on side {side}, "
                f"none on {other}: events cannot be attributed to a side by comparing them; check the sides",
                DataWarning,
                stacklevel=4,
            )
    for sp in specs:
        if sp.side is None:
            continue
        said = {t.upper() for t in name_tokens(sp.name) if t in ("ts", "ats")}
        named = said.pop() if len(said) == 1 else None
        if named is not None and named != sp.side:
            warnings.warn(
                f"{top}: [channels.{sp.name}] has side = {sp.side!r}, but its name says {named}; check the side",
                DataWarning,
                stacklevel=4,
            )


def _channel_spec(top: str, name: str, tbl: Any) -> ChannelSpec:
    where = f"{top}: [channels.{name}]"
    if not isinstance(tbl, Mapping):
        raise ChannelMapError(f"{where} must be a table with source and role")
    _unknown(where, tbl, _CHANNEL_KEYS)
    if "source" not in tbl:
        raise ChannelMapError(f"{where}: missing source (the file's channel name, or column number)")
    src = tbl["source"]
    if isinstance(src, int) and not isinstance(src, bool):
        source: str | int = int(_number(where, "source", src, integer=True, minimum=1))
    else:
        source = _string(where, "source", src)
    if "role" not in tbl:
        raise ChannelMapError(f"{where}: missing role; expected one of {', '.join(ROLES)}")
    role = tbl["role"]
    if role not in ROLES:
        raise ChannelMapError(f"{where} role = {role!r}: expected one of {', '.join(ROLES)}")
    side = tbl.get("side")
    if side is not None:
        if not isinstance(side, str) or side.upper() not in SIDES:
            raise ChannelMapError(f'{where} side = {side!r}: expected "TS" or "ATS" (or leave it out)')
        side = side.upper()
    sens = tbl.get("sensitivity")
    sens_unit = tbl.get("sensitivity_unit")
    if (sens is None) != (sens_unit is None):
        raise ChannelMapError(f'{where}: give sensitivity and sensitivity_unit together (e.g. 10.2 and "mV/(m/s^2)")')
    gain, gain_unit = tbl.get("charge_gain"), tbl.get("charge_gain_unit")
    if sens is not None:
        if role in ("encoder", "encoder_index"):
            raise ChannelMapError(f"{where}: an {role} channel takes no sensitivity (pulses are used as stored)")
        sens = float(_number(where, "sensitivity", sens, positive=True))
        sens_unit = _string(where, "sensitivity_unit", sens_unit)
        if gain is not None:
            gain = float(_number(where, "charge_gain", gain, positive=True))
        if gain_unit is not None:
            gain_unit = _string(where, "charge_gain_unit", gain_unit)
        try:
            scale, raw_si, meas_si = sensitivity_scale(sens, sens_unit, gain, gain_unit)
        except UnitError as e:
            raise ChannelMapError(f"{where}: {e}") from None
        want = SI_UNITS.get(role)
        if want is not None and meas_si != want:
            raise ChannelMapError(
                f"{where}: sensitivity_unit {sens_unit!r} measures {meas_si}, but role {role} is in {want}; "
                f'give it per {want} (e.g. "mV/({want})") or change the role'
            )
        _check_sensitivity(where, role, sens, sens_unit, 1.0 / scale, raw_si, meas_si)
    elif gain is not None or gain_unit is not None:
        raise ChannelMapError(f'{where}: charge_gain needs a charge sensitivity (e.g. sensitivity_unit = "pC/bar")')
    offset = float(_number(where, "offset", tbl["offset"])) if "offset" in tbl else 0.0
    unit = tbl.get("unit")
    if unit is not None:
        unit = _string(where, "unit", unit)
        try:
            parse_unit(unit)
        except UnitError as e:
            raise ChannelMapError(f"{where} unit: {e}") from None
    full_scale = float(_number(where, "full_scale", tbl["full_scale"], positive=True)) if "full_scale" in tbl else None
    input_range = _input_range(where, tbl["input_range"]) if "input_range" in tbl else None
    enc_given = [k for k in _ENCODER_KEYS if k in tbl]
    if role != "encoder" and enc_given:
        raise ChannelMapError(f'{where}: {", ".join(enc_given)} only apply to role = "encoder"')
    ppr = None
    missing = 0
    tdc = None
    if role == "encoder":
        if "pulses_per_rev" not in tbl:
            raise ChannelMapError(
                f"{where}: an encoder needs pulses_per_rev (tooth positions per revolution, missing ones included)"
            )
        ppr = int(_number(where, "pulses_per_rev", tbl["pulses_per_rev"], integer=True, within=(1, MAX_PULSES_PER_REV)))
        missing = int(_number(where, "missing_teeth", tbl.get("missing_teeth", 0), integer=True, minimum=0))
        if missing >= ppr:
            raise ChannelMapError(f"{where} missing_teeth = {missing}: must be less than pulses_per_rev = {ppr}")
        if "tdc_offset_deg" in tbl:
            tdc = float(_number(where, "tdc_offset_deg", tbl["tdc_offset_deg"], within=TDC_OFFSET_DEG, unit="deg"))
    if side is not None and role not in SIDED_ROLES:
        raise ChannelMapError(f"{where}: role {role} has no side; sides apply to {', '.join(SIDED_ROLES)}")
    return ChannelSpec(
        name,
        source,
        role,
        side,
        sens,
        sens_unit,
        gain,
        gain_unit,
        offset,
        unit,
        full_scale,
        ppr,
        missing,
        tdc,
        input_range,
    )


def _input_range(where: str, v: Any) -> tuple[float, float]:
    """``input_range = [low, high]``: the acquisition's range in the stored unit (for clipping)."""
    if not isinstance(v, list) or len(v) != 2:
        raise ChannelMapError(f"{where} input_range = {v!r}: expected [low, high] in the stored unit, e.g. [-10, 10]")
    lo, hi = (float(_number(where, "input_range", x)) for x in v)
    if not lo < hi:
        raise ChannelMapError(f"{where} input_range = {v!r}: low must be below high")
    return lo, hi


# -- matching map entries to file channels -------------------------------


def _available(raw: RawFile, limit: int = 40) -> str:
    names = [c.source for c in raw.channels]
    more = f" ... and {len(names) - limit} more" if len(names) > limit else ""
    return ", ".join(repr(n) for n in names[:limit]) + more


def find_source(raw: RawFile, source: str | int, where: str) -> RawChannel:
    """The raw channel a map's ``source`` names (exact source, alias, or
    1-based column number).

    Raises
    ------
    ChannelMapError
        When no channel (or more than one) matches; lists the available ones.
    ChannelError
        When the named channel exists but could not be read (e.g. one sample).
    """
    key = str(source)
    exact = [c for c in raw.channels if c.source == key]
    if exact:
        return exact[0]
    alias = [c for c in raw.channels if key in c.aliases]
    if len(alias) == 1:
        return alias[0]
    if len(alias) > 1:
        raise ChannelMapError(
            f"{where} source = {source!r} matches several channels of {raw.path} "
            f"({', '.join(repr(c.source) for c in alias)}); give the full source"
        )
    for s, why in raw.skipped.items():
        if key == s or key == s.rsplit("/", 1)[-1]:
            raise ChannelError(f"{where} source {source!r} in {raw.path} cannot be used: {why}")
    raise ChannelMapError(f"{where} source = {source!r} is not a channel of {raw.path}; available: {_available(raw)}")


# -- calibration ----------------------------------------------------------


def calibrate(raw: RawChannel, role: str, spec: ChannelSpec | None, where: str) -> tuple[Calibration, str]:
    """Calibration and SI unit of a raw channel for ``role``.

    Raises
    ------
    ChannelMapError
        When the stored unit cannot be turned into the role's SI unit (the
        message says which key to give), or the map's offset is, in SI, far
        beyond any value of the role (:data:`slapsig.io.limits.SI_MAGNITUDE`).
    """
    cal, unit = _calibration(raw, role, spec, where)
    if spec is not None and spec.offset:
        si = abs(spec.offset / raw.stored_scale * cal.scale)
        limit = SI_MAGNITUDE.get(role, GENERIC_MAGNITUDE)
        if not si <= limit:
            raise ChannelMapError(
                f"{where} offset = {spec.offset!r} {cal.raw_unit or 'raw'} is {si:.3g} {unit} once calibrated; "
                f"values of a {role} channel stay within +-{limit:g} {unit}: check the offset (it is in the stored "
                "unit, subtracted before the sensitivity)"
            )
    return cal, unit


def _calibration(raw: RawChannel, role: str, spec: ChannelSpec | None, where: str) -> tuple[Calibration, str]:
    """:func:`calibrate` before the offset's check."""
    stored_unit = spec.unit if spec is not None and spec.unit else raw.unit
    # stored -> file unit: si = ((stored - off0) * s0 - map_offset) * rest
    s0, off0 = raw.stored_scale, raw.stored_offset
    map_offset = spec.offset if spec is not None else 0.0
    offset = off0 + map_offset / s0
    desc_off = f", offset {map_offset:g} {stored_unit or 'raw'}" if map_offset else ""
    full_scale_note = ""
    if stored_unit == "FS" and spec is not None and (spec.full_scale or spec.sensitivity is not None):
        # WAV: normalised to digital full scale; full_scale says how many volts that is
        fsv = spec.full_scale or 1.0
        s0 *= fsv
        offset = off0 + map_offset / s0
        full_scale_note = f"full scale = {fsv:g} V{'' if spec.full_scale else ' (assumed; give full_scale)'}; "
        stored_unit = "V"

    if spec is not None and spec.sensitivity is not None:
        scale, raw_si, meas_si = sensitivity_scale(
            spec.sensitivity, spec.sensitivity_unit or "", spec.charge_gain, spec.charge_gain_unit
        )
        gain = f" with charge gain {spec.charge_gain:g} {spec.charge_gain_unit}" if spec.charge_gain else ""
        desc = f"{full_scale_note}sensitivity {spec.sensitivity:g} {spec.sensitivity_unit}{gain}{desc_off}"
        if not stored_unit:
            factor = 1.0
            desc += f"; the file gives no unit: stored samples taken as {raw_si}"
        else:
            try:
                u = parse_unit(stored_unit)
            except UnitError:
                raise ChannelMapError(
                    f"{where}: the stored unit {stored_unit!r} of {raw.source!r} is unknown; "
                    f'say what it is with unit = "{raw_si}" (or "m{raw_si}")'
                ) from None
            if u.si == raw_si:
                factor = u.factor
            elif u.si == meas_si:
                raise ChannelMapError(
                    f"{where}: {raw.source!r} is stored in {stored_unit!r}, already {meas_si}; "
                    "drop sensitivity and sensitivity_unit (the file is calibrated)"
                )
            else:
                need = (
                    " (a charge amplifier: add charge_gain and charge_gain_unit)"
                    if raw_si == "C" and u.si == "V"
                    else ""
                )
                raise ChannelMapError(
                    f"{where}: {raw.source!r} is stored in {stored_unit!r} ({u.si}) but sensitivity_unit "
                    f"{spec.sensitivity_unit!r} expects {raw_si}{need}"
                )
        unit = meas_si if role == "other" else SI_UNITS[role]
        return Calibration(
            scale=s0 * factor * scale, offset=offset, raw_unit=stored_unit or raw_si, description=desc
        ), unit

    if role == "other":
        return Calibration(
            scale=s0, offset=offset, raw_unit=stored_unit, description=f"{full_scale_note}as stored{desc_off}".strip()
        ), stored_unit
    want = SI_UNITS[role]
    try:
        u = parse_unit(stored_unit) if stored_unit else None
    except UnitError:
        u = None
    if role in ("encoder", "encoder_index"):
        if u is not None and u.si == "V":
            return Calibration(
                scale=s0 * u.factor,
                offset=offset,
                raw_unit=stored_unit,
                description=f"{full_scale_note}unit {stored_unit} -> V{desc_off}",
            ), "V"
        return Calibration(
            scale=s0,
            offset=offset,
            raw_unit=stored_unit,
            description=f"{full_scale_note}levels as stored{f' ({stored_unit})' if stored_unit else ''}{desc_off}",
        ), "V"
    if u is not None and u.si == want:
        text = f"unit {stored_unit} -> {want}" if u.factor != 1.0 else f"unit {stored_unit}"
        return Calibration(
            scale=s0 * u.factor, offset=offset, raw_unit=stored_unit, description=f"{full_scale_note}{text}{desc_off}"
        ), want
    if stored_unit == "FS":
        problem = "WAV samples are fractions of digital full scale"
    elif not stored_unit:
        problem = "the file gives no unit"
    elif u is None:
        problem = f"its unit {stored_unit!r} is unknown"
    else:
        problem = f"it is stored in {stored_unit!r} ({u.si})"
    example = {
        "acceleration": "mV/(m/s^2)",
        "sound_pressure": "mV/Pa",
        "cylinder_pressure": "pC/bar",
        "force": "mV/N",
        "velocity": "mV/(mm/s)",
    }[role]
    raise ChannelMapError(
        f"{where}: {raw.source!r} cannot be calibrated to {want} for role {role}: {problem}; "
        f'give sensitivity and sensitivity_unit (e.g. "{example}"), or unit = "..." if it is already '
        f"{want} in another unit"
    )


# -- building channels -----------------------------------------------------


def _encoder_from_properties(raw: RawChannel) -> EncoderInfo | None:
    norm = {re.sub(r"[^a-z]", "", str(k).lower()): v for k, v in raw.properties.items()}
    for key in ("pulsesperrev", "pulsesperrevolution", "ppr", "linesperrev", "teeth"):
        v = norm.get(key)
        if isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0 and float(v).is_integer():
            missing = norm.get("missingteeth", 0)
            missing = int(missing) if isinstance(missing, (int, float)) and 0 <= missing < v else 0
            tdc = norm.get("tdcoffsetdeg")
            tdc = float(tdc) if isinstance(tdc, (int, float)) and not isinstance(tdc, bool) else None
            return EncoderInfo(int(v), missing, tdc)
    return None


def build_channels(raw: RawFile, cmap: ChannelMap | None) -> list[tuple[ChannelInfo, RawChannel]]:
    """Info records (role, side, SI calibration) for the channels of a file.

    With a map, only its channels, in its order; without one, every channel
    of the file with a guessed role (a warning per guess).

    Raises
    ------
    ChannelMapError
        Unknown sources, uncalibratable units, ambiguous guesses.
    """
    if cmap is not None:
        out = []
        used: dict[str, str] = {}
        for spec in cmap.channels:
            where = f"channel map {cmap.origin}: [channels.{spec.name}]"
            rc = find_source(raw, spec.source, where)
            if rc.source in used:
                raise ChannelMapError(
                    f"{where} source = {spec.source!r} is {rc.source!r} of {raw.path}, which [channels."
                    f"{used[rc.source]}] maps already; each file channel is one transducer: map it once"
                )
            used[rc.source] = spec.name
            if spec.input_range is not None:
                if rc.stored_scale != 1.0 or rc.stored_offset != 0.0:
                    raise ChannelMapError(
                        f"{where} input_range: {raw.path.name} stores integer codes whose range the file gives "
                        "(digital full scale); leave input_range out"
                    )
                rc = dataclasses.replace(rc, daq_range=spec.input_range)
            cal, unit = calibrate(rc, spec.role, spec, where)
            enc = (
                EncoderInfo(spec.pulses_per_rev, spec.missing_teeth, spec.tdc_offset_deg)
                if spec.role == "encoder" and spec.pulses_per_rev
                else None
            )
            info = ChannelInfo(
                name=spec.name,
                role=spec.role,
                side=spec.side,
                unit=unit,
                fs=rc.fs,
                t0=rc.t0,
                source=rc.source,
                calibration=cal,
                encoder=enc,
            )
            out.append((info, rc))
        return out
    return _guess_channels(raw)


def _guess_channels(raw: RawFile) -> list[tuple[ChannelInfo, RawChannel]]:
    out = []
    for rc in raw.channels:
        g = guess_role(rc.name, rc.unit)
        role, side, reason = g.role, g.side, g.reason
        where = f"{raw.path}: channel {rc.source!r}"
        enc = None
        if role == "encoder":
            enc = _encoder_from_properties(rc)
            if enc is None:
                raise ChannelMapError(
                    f"{where} looks like a shaft encoder ({reason}) but the file does not give its pulses per "
                    f'revolution; write a channel map with [channels.encoder] source = "{rc.source}", '
                    'role = "encoder", pulses_per_rev = <N> and pass it with channels=/--channels'
                )
            reason += f"; pulses_per_rev {enc.pulses_per_rev} from file properties"
        try:
            cal, unit = calibrate(rc, role, None, where)
        except ChannelMapError:
            was = role + (f" {side}" if side else "")
            how = (
                f" or write its unit into the column name ('{rc.name} [unit]', or a suffix such as "
                f"{rc.name}_{_EXAMPLE_SUFFIX.get(role, 'V')})"
                if raw.format == "csv" and not rc.unit
                else ""
            )
            reason = (
                f"looks like {was} ({reason}) but unit {rc.unit or '(none)'!r} needs a sensitivity: "
                f"kept as role other; calibrate it in a channel map{how}"
            )
            role, side, enc = "other", None, None
            cal, unit = calibrate(rc, "other", None, where)
        else:
            if cal.scale != 1.0 or cal.offset != 0.0:
                reason += f"; {cal.description}"
        info = ChannelInfo(
            name=rc.name,
            role=role,
            side=side,
            unit=unit,
            fs=rc.fs,
            t0=rc.t0,
            source=rc.source,
            calibration=cal,
            encoder=enc,
            guessed=reason,
        )
        out.append((info, rc))
    _check_ambiguous(raw, out)
    for info, _ in out:
        if info.role == "other" and info.guessed.startswith("role other: neither"):
            continue  # nothing was guessed; ChannelInfo.guessed still says so
        warnings.warn(
            f"{raw.path.name}: channel {info.name!r} guessed: {info.guessed}", ChannelGuessWarning, stacklevel=4
        )
    return out


def _check_ambiguous(raw: RawFile, chans: list[tuple[ChannelInfo, RawChannel]]) -> None:
    groups: dict[tuple[str, str | None], list[str]] = {}
    for info, _ in chans:
        if info.role in ("cylinder_pressure", "encoder", "encoder_index") or (
            info.role in SIDED_ROLES and info.side is not None
        ):
            groups.setdefault((info.role, info.side), []).append(info.source)
    for (role, side), srcs in groups.items():
        if len(srcs) > 1:
            what = role + (f" {side}" if side else "")
            key = {
                "acceleration": "acc",
                "sound_pressure": "mic",
                "cylinder_pressure": "pressure",
                "encoder": "encoder",
                "encoder_index": "index",
                "force": "force",
                "velocity": "vel",
            }[role] + (f"_{side.lower()}" if side else "")
            extra = ", pulses_per_rev = <N>" if role == "encoder" else (f', side = "{side}"' if side else "")
            raise ChannelMapError(
                f"{raw.path}: cannot tell {len(srcs)} channels apart without a channel map: "
                f"{', '.join(repr(s) for s in srcs)} all look like {what}; write a channel map TOML naming the "
                f'one to use, e.g. [channels.{key}] source = "{srcs[0]}", role = "{role}"{extra} '
                "(see DESIGN.md, Channel map), and pass it with channels=/--channels"
            )
