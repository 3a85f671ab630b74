"""Guess channel roles and sides from channel names and unit strings.

Used when a recording is read without a channel map.  A guess is only a
guess: :func:`slapsig.read` reports each one (``ChannelInfo.guessed`` and a
warning), and a channel map (DESIGN.md, "Channel map") overrides them all.

Names are split into lower-case tokens at separators, camel case and
letter/digit boundaries (``"AccelTS_2"`` -> ``accel ts 2``); "anti-thrust",
"non-thrust" and "minor thrust" become ``ats``, "thrust" and "major thrust"
``ts``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from model.units import UnitError, parse_unit

__all__ = ["Guess", "guess_role", "name_tokens", "SIDED_ROLES"]

#: Roles for which a side (TS/ATS) is meaningful.
SIDED_ROLES = ("acceleration", "sound_pressure", "force", "velocity")

_ROLE_WORDS: dict[str, frozenset[str]] = {
    "acceleration": frozenset(
        {"acc", "accel", "accl", "acceleration", "accelerometer", "accelerometre", "vib", "vibration"}
    ),
    "sound_pressure": frozenset({"mic", "mics", "microphone", "mike", "spl", "sound", "acoustic"}),
    "cylinder_pressure": frozenset({"cyl", "cylinder", "pcyl", "incyl", "combustion", "indicating", "cp"}),
    "encoder": frozenset({"encoder", "enc", "ttl", "pulse", "pulses", "tacho", "tach"}),
    "encoder_index": frozenset({"index", "idx", "tdc", "trigger", "trig", "marker", "opr", "zero"}),
    "force": frozenset({"force", "hammer", "loadcell"}),
    "velocity": frozenset({"vel", "velocity", "ldv", "vibrometer", "laser"}),
}
_PRESSURE_WORDS = frozenset({"pressure", "press", "p"})
# pressures that are not the cylinder's
_NOT_CYLINDER = frozenset(
    {
        "ambient",
        "amb",
        "baro",
        "barometric",
        "atm",
        "air",
        "oil",
        "intake",
        "manifold",
        "boost",
        "exhaust",
        "fuel",
        "rail",
        "coolant",
        "water",
        "inlet",
        "map",
    }
)
_SIDES = {"ts": "TS", "ats": "ATS"}


@dataclass(frozen=True)
class Guess:
    """A guessed role and side with the reason, for reports."""

    role: str
    side: str | None
    reason: str


def name_tokens(name: str) -> list[str]:
    """Lower-case tokens of a channel name (see the module docstring)."""
    s = re.sub(r"([a-z])([A-Z])", r"\1 \2", name)
    s = re.sub(r"([A-Z]+)([A-Z][a-z])", r"\1 \2", s)
    s = re.sub(r"([A-Za-z])(\d)", r"\1 \2", s)
    s = re.sub(r"(\d)([A-Za-z])", r"\1 \2", s)
    s = s.lower()
    s = re.sub(r"(anti|non|minor)[\s_\-]*thrust", " ats ", s)
    s = re.sub(r"(major[\s_\-]*)?thrust", " ts ", s)
    s = re.sub(r"load[\s_\-]*cell", " loadcell ", s)
    return [t for t in re.split(r"[^a-z0-9]+", s) if t]


def _unit_role(unit: str) -> tuple[str | None, str]:
    """Role suggested by a unit string, and what it converts to."""
    if not unit.strip():
        return None, ""
    try:
        u = parse_unit(unit)
    except UnitError:
        return None, ""
    if u.si == "m/s^2":
        return "acceleration", u.si
    if u.si == "Pa":
        if u.factor <= 1.0:  # Pa, mPa: acoustic
            return "sound_pressure", u.si
        if u.factor >= 1e3 and u.factor != 101325.0:  # kPa, bar, MPa, psi: combustion
            return "cylinder_pressure", u.si
        return None, u.si  # hPa, mbar, atm: weather and manifold
    if u.si == "N":
        return "force", u.si
    if u.si == "m/s":
        return "velocity", u.si
    return None, u.si


def guess_role(name: str, unit: str = "") -> Guess:
    """Guess the role and side of a channel from its name and unit string.

    Parameters
    ----------
    name : str
        Channel name as in the file (``"Accel TS"``, ``"acc_ats"``, ``"Mic"``).
    unit : str
        The file's unit string (``"g"``, ``"Pa"``, ``"bar"``, ``"Volts"``).

    Returns
    -------
    Guess
        Role ``"other"`` when nothing fits.
    """
    toks = name_tokens(name)
    tokset = set(toks)
    hits = {role: sorted(tokset & words) for role, words in _ROLE_WORDS.items()}
    name_role: str | None = None
    why = ""
    if hits["encoder_index"] and not (hits["acceleration"] or hits["sound_pressure"] or hits["force"]):
        name_role, why = "encoder_index", hits["encoder_index"][0]
    elif hits["encoder"] and "z" in tokset:  # "Encoder Z": the once-per-rev track
        name_role, why = "encoder_index", "z"
    else:
        for role in ("acceleration", "sound_pressure", "cylinder_pressure", "encoder", "force", "velocity"):
            if hits[role]:
                name_role, why = role, hits[role][0]
                break
    u_role, u_si = _unit_role(unit)
    if name_role is None and tokset & _PRESSURE_WORDS:
        if tokset & _NOT_CYLINDER:
            return Guess(
                "other",
                None,
                f"role other: a pressure that is not the cylinder's (name token {sorted(tokset & _NOT_CYLINDER)[0]!r})",
            )
        if u_role == "cylinder_pressure" or (u_role is None and u_si != "Pa"):
            name_role, why = "cylinder_pressure", sorted(tokset & _PRESSURE_WORDS)[0]

    role: str
    if name_role is not None and (
        u_role is None
        or u_role == name_role
        or name_role.startswith("encoder")
        or {name_role, u_role} == {"sound_pressure", "cylinder_pressure"}
    ):
        role = name_role
        reason = f"role {role} from name token {why!r}"
    elif u_role is not None:
        role = u_role
        reason = f"role {role} from unit {unit!r}"
        if name_role is not None:
            reason += f" (the name suggests {name_role})"
    else:
        role = "other"
        reason = "role other: neither name nor unit suggests a role"
    side = None
    if role in SIDED_ROLES:
        found = [t for t in toks if t in _SIDES]
        sides = {_SIDES[t] for t in found}
        if len(sides) == 1:
            side = sides.pop()
            reason += f"; side {side} from name token {found[0]!r}"
    return Guess(role, side, reason)
