"""Units: parse engineering unit strings and convert to SI.

``parse_unit("mV/(m/s^2)")`` gives a :class:`Unit` with the factor that takes
a value in that unit to SI (``value_si = value * factor + offset``, the offset
only for a plain temperature such as ``degC``) and the canonical SI unit
string.  Compound units use ``*``, ``.``, ``·``, spaces, ``/``, ``^`` or
``**``, parentheses and unicode superscripts (``m/s²``).  ``/`` binds to the
next factor only, so ``N s/m`` is N*s/m and ``J/kg/K`` is J/(kg K).

Conventions where engineering practice is ambiguous:

- ``g`` alone is standard gravity (9.80665 m/s^2), as on accelerometer data
  sheets (``mV/g``); ``kg`` is always the kilogram.  Where a quantity is
  declared (``to_si(..., dimension="mass")``) and the gravity reading does
  not fit it, every ``g`` is read as gram instead; ``gram`` is always gram.
- Angles have their own dimension with base unit ``deg`` (the project's
  crank-angle convention); ``rad`` converts to degrees.
- ``rpm`` is revolutions per minute = 1/60 Hz (revolutions counted as
  dimensionless cycles, like ``rev`` and ``cycle``).
- Temperature units inside a compound (``W/(m degC)``) are differences
  (factor only, no offset).
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass
from fractions import Fraction
from typing import overload

import numpy as np

from model.errors import SlapsigError

__all__ = [
    "Unit",
    "UnitError",
    "parse_unit",
    "to_si",
    "sensitivity_scale",
    "dimension_of",
    "accepted_units",
    "STANDARD_GRAVITY",
]

STANDARD_GRAVITY = 9.80665  # m/s^2, CGPM 1901


class UnitError(SlapsigError, ValueError):
    """A unit string cannot be parsed, or does not fit the quantity asked for."""


@dataclass(frozen=True)
class Unit:
    """A parsed unit: ``value_si = value * factor + offset`` in unit ``si``.

    Attributes
    ----------
    text : str
        The unit as written.
    factor : float
        SI value of one of this unit.
    offset : float
        Added after scaling (only for a plain temperature, e.g. 273.15 for degC).
    si : str
        Canonical SI unit (``"m/s^2"``, ``"Pa"``, ``"V"``, ``"1"`` ...).
    """

    text: str
    factor: float
    offset: float
    si: str


# Dimension vectors: exponents of (m, kg, s, A, K, deg).
_BASES = ("m", "kg", "s", "A", "K", "deg")
Dims = tuple[Fraction, ...]
_ZERO: Dims = (Fraction(0),) * 6


def _d(m: int = 0, kg: int = 0, s: int = 0, A: int = 0, K: int = 0, deg: int = 0) -> Dims:
    return tuple(Fraction(v) for v in (m, kg, s, A, K, deg))


_ACC = _d(m=1, s=-2)
_FORCE = _d(m=1, kg=1, s=-2)
_PRESSURE = _d(m=-1, kg=1, s=-2)
_ENERGY = _d(m=2, kg=1, s=-2)
_POWER = _d(m=2, kg=1, s=-3)
_VOLT = _d(m=2, kg=1, s=-3, A=-1)
_CHARGE = _d(s=1, A=1)
_TEMP = _d(K=1)

# symbol -> (factor to SI, dims, prefixable)
_ATOMS: dict[str, tuple[float, Dims, bool]] = {
    "m": (1.0, _d(m=1), True),
    "s": (1.0, _d(s=1), True),
    "A": (1.0, _d(A=1), True),
    "K": (1.0, _TEMP, True),
    "N": (1.0, _FORCE, True),
    "Pa": (1.0, _PRESSURE, True),
    "J": (1.0, _ENERGY, True),
    "W": (1.0, _POWER, True),
    "V": (1.0, _VOLT, True),
    "C": (1.0, _CHARGE, True),
    "Hz": (1.0, _d(s=-1), True),
    "Ohm": (1.0, _d(m=2, kg=1, s=-3, A=-2), True),
    "Ω": (1.0, _d(m=2, kg=1, s=-3, A=-2), True),
    "F": (1.0, _d(m=-2, kg=-1, s=4, A=2), True),
    "bar": (1e5, _PRESSURE, True),
    "L": (1e-3, _d(m=3), True),
    "l": (1e-3, _d(m=3), True),
    "P": (0.1, _d(m=-1, kg=1, s=-1), True),  # poise (cP = mPa s)
    "rad": (180.0 / math.pi, _d(deg=1), True),
    "deg": (1.0, _d(deg=1), False),
    "°": (1.0, _d(deg=1), False),
    "min": (60.0, _d(s=1), False),
    "h": (3600.0, _d(s=1), False),
    "hr": (3600.0, _d(s=1), False),
    "sec": (1.0, _d(s=1), False),
    "in": (0.0254, _d(m=1), False),
    "ft": (0.3048, _d(m=1), False),
    "lbf": (4.4482216152605, _FORCE, False),
    "lb": (0.45359237, _d(kg=1), False),
    "lbm": (0.45359237, _d(kg=1), False),
    "psi": (6894.757293168361, _PRESSURE, False),
    "atm": (101325.0, _PRESSURE, False),
    "Torr": (101325.0 / 760.0, _PRESSURE, False),
    "mmHg": (133.322387415, _PRESSURE, False),
    "rpm": (1.0 / 60.0, _d(s=-1), False),
    "rev": (1.0, _ZERO, False),
    "cycle": (1.0, _ZERO, False),
    "%": (0.01, _ZERO, False),
    "gram": (1e-3, _d(kg=1), False),
    "gn": (STANDARD_GRAVITY, _ACC, False),
    "g0": (STANDARD_GRAVITY, _ACC, False),
    "Nm": (1.0, _ENERGY, False),  # newton metre, as torque is usually written
}

# Case-insensitive spellings of whole words -> symbol.
_WORDS = {
    "volt": "V",
    "volts": "V",
    "millivolt": "mV",
    "millivolts": "mV",
    "pascal": "Pa",
    "pascals": "Pa",
    "newton": "N",
    "newtons": "N",
    "meter": "m",
    "meters": "m",
    "metre": "m",
    "metres": "m",
    "second": "s",
    "seconds": "s",
    "secs": "s",
    "hertz": "Hz",
    "kelvin": "K",
    "coulomb": "C",
    "coulombs": "C",
    "grams": "gram",
    "gramme": "gram",
    "grammes": "gram",
    "kilogram": "kg",
    "kilograms": "kg",
    "ohm": "Ohm",
    "ohms": "Ohm",
    "degree": "deg",
    "degrees": "deg",
    "radian": "rad",
    "radians": "rad",
    "percent": "%",
    "minute": "min",
    "minutes": "min",
    "hour": "h",
    "hours": "h",
    "inch": "in",
    "inches": "in",
    "rev/min": "rpm",
    "r/min": "rpm",
    "revs": "rev",
    "cycles": "cycle",
    "amp": "A",
    "amps": "A",
    "ampere": "A",
    "amperes": "A",
    "watt": "W",
    "watts": "W",
    "joule": "J",
    "joules": "J",
    "degc": "degC",
    "degf": "degF",
    "celsius": "degC",
    "fahrenheit": "degF",
    "g's": "g",
    "gs": "g",
    "newton-metre": "Nm",
    "newton-meter": "Nm",
}

# Temperatures with an offset: symbol -> (factor, offset) to K.
_TEMPS = {
    "degC": (1.0, 273.15),
    "°C": (1.0, 273.15),
    "℃": (1.0, 273.15),
    "degF": (5.0 / 9.0, 273.15 - 32.0 * 5.0 / 9.0),
    "°F": (5.0 / 9.0, 273.15 - 32.0 * 5.0 / 9.0),
    "℉": (5.0 / 9.0, 273.15 - 32.0 * 5.0 / 9.0),
}

_PREFIXES = {
    "Y": 1e24,
    "Z": 1e21,
    "E": 1e18,
    "P": 1e15,
    "T": 1e12,
    "G": 1e9,
    "M": 1e6,
    "k": 1e3,
    "h": 1e2,
    "da": 1e1,
    "d": 1e-1,
    "c": 1e-2,
    "m": 1e-3,
    "u": 1e-6,
    "µ": 1e-6,
    "μ": 1e-6,
    "n": 1e-9,
    "p": 1e-12,
    "f": 1e-15,
    "a": 1e-18,
}

# Canonical SI names of the dimensions the project uses, in preference order.
_CANONICAL: dict[Dims, str] = {
    _ZERO: "1",
    _d(m=1): "m",
    _d(kg=1): "kg",
    _d(s=1): "s",
    _d(A=1): "A",
    _TEMP: "K",
    _d(deg=1): "deg",
    _ACC: "m/s^2",
    _d(m=1, s=-1): "m/s",
    _d(m=1, s=-3): "m/s^3",
    _FORCE: "N",
    _PRESSURE: "Pa",
    _ENERGY: "N m",
    _POWER: "W",
    _VOLT: "V",
    _CHARGE: "C",
    _d(s=-1): "Hz",
    _d(m=-1, kg=1, s=-1): "Pa s",
    _d(m=-3, kg=1): "kg/m^3",
    _d(m=2, kg=1): "kg m^2",
    _d(kg=1, s=-2): "N/m",
    _d(kg=1, s=-1): "N s/m",
    _d(m=2): "m^2",
    _d(m=3): "m^3",
    _d(m=2, kg=1, s=-3, A=-2): "Ohm",
    _d(m=-2, kg=-1, s=4, A=2): "F",
    _d(deg=1, s=-1): "deg/s",
    _d(deg=1, s=-2): "deg/s^2",
    _d(m=-1, s=2): "s^2/m",
    _d(K=-1): "1/K",
    _d(m=-1, kg=-1, s=2): "1/Pa",
    _d(m=1, kg=1, s=-1, A=-1): "V/(m/s^2)",
    _d(m=3, s=-1, A=-1): "V/Pa",
    _d(m=1, s=-1, A=-1): "V/N",
    _d(m=1, s=1, A=1, kg=-1): "C/N",
    _d(m=2, s=1, A=1, kg=-1): "C/Pa",
    _d(m=1, kg=1, s=-3, K=-1): "W/(m K)",
    _d(kg=1, s=-3, K=-1): "W/(m^2 K)",
    _d(m=2, s=-2, K=-1): "J/(kg K)",
}

#: Named dimensions for :func:`to_si` ``dimension=``.
DIMENSIONS: dict[str, Dims] = {
    "dimensionless": _ZERO,
    "ratio": _ZERO,
    "length": _d(m=1),
    "displacement": _d(m=1),
    "mass": _d(kg=1),
    "time": _d(s=1),
    "current": _d(A=1),
    "temperature": _TEMP,
    "angle": _d(deg=1),
    "acceleration": _ACC,
    "velocity": _d(m=1, s=-1),
    "speed": _d(m=1, s=-1),
    "force": _FORCE,
    "pressure": _PRESSURE,
    "sound_pressure": _PRESSURE,
    "cylinder_pressure": _PRESSURE,
    "stress": _PRESSURE,
    "energy": _ENERGY,
    "torque": _ENERGY,
    "power": _POWER,
    "voltage": _VOLT,
    "charge": _CHARGE,
    "frequency": _d(s=-1),
    "rotational_speed": _d(s=-1),
    "viscosity": _d(m=-1, kg=1, s=-1),
    "density": _d(m=-3, kg=1),
    "inertia": _d(m=2, kg=1),
    "stiffness": _d(kg=1, s=-2),
    "damping": _d(kg=1, s=-1),
    "area": _d(m=2),
    "volume": _d(m=3),
}

_SUPERSCRIPTS = str.maketrans("⁰¹²³⁴⁵⁶⁷⁸⁹⁻⁺", "0123456789-+")
_TOKEN = re.compile(
    r"\s*(?:(?P<num>\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)|(?P<pow>\*\*|\^)|(?P<op>[*/·⋅×()])"
    r"|(?P<sup>[⁰¹²³⁴⁵⁶⁷⁸⁹⁻⁺]+)|(?P<name>[^\s*/·⋅×()^⁰¹²³⁴⁵⁶⁷⁸⁹⁻⁺]+))"
)


_TRAILING_POWER = re.compile(r"([A-Za-zµμΩ]+)(-?[1-9])")


def accepted_units() -> list[str]:
    """Return the unit symbols the parser knows (prefixable ones take SI prefixes)."""
    return sorted(set(_ATOMS) | set(_TEMPS) | {"g", "kg"}, key=str.lower)


def _accepted_text() -> str:
    pref = sorted(k for k, v in _ATOMS.items() if v[2])
    plain = sorted(k for k, v in _ATOMS.items() if not v[2])
    return (
        f"SI-prefixable (k, m, u/µ, n, p, M, ...): {', '.join(pref + ['g'])}; "
        f"others: {', '.join(plain + list(_TEMPS))}; combined with * / ^ ( )"
    )


def _err(text: str, why: str) -> UnitError:
    return UnitError(f"unknown unit {text!r} ({why}); accepted units: {_accepted_text()}")


def _atom(name: str, text: str, gram: bool) -> tuple[float, Dims, float | None]:
    """Factor, dims and (for a plain temperature) offset of one unit symbol."""
    name = _WORDS.get(name.lower(), name) if name not in _ATOMS else name
    if name in _TEMPS:
        f, off = _TEMPS[name]
        return f, _TEMP, off
    if name == "kg":
        return 1.0, _d(kg=1), None
    if name in _ATOMS:
        f, dims, _ = _ATOMS[name]
        return f, dims, None
    # prefixed symbol: longest matching unit after a known prefix
    for plen in (2, 1):
        pre, rest = name[:plen], name[plen:]
        if pre in _PREFIXES and rest:
            if rest == "g":
                if gram:
                    return _PREFIXES[pre] * 1e-3, _d(kg=1), None
                return _PREFIXES[pre] * STANDARD_GRAVITY, _ACC, None
            if rest in _ATOMS and _ATOMS[rest][2]:
                f, dims, _ = _ATOMS[rest]
                return _PREFIXES[pre] * f, dims, None
    if name == "g":
        return (1e-3, _d(kg=1), None) if gram else (STANDARD_GRAVITY, _ACC, None)
    raise _err(text, f"{name!r} is not a unit symbol")


class _Parser:
    """Recursive-descent parser: expr := term ((*|/|space) term)*;
    term := factor [^ number]; factor := name | number | ( expr )."""

    def __init__(self, text: str, gram: bool):
        self.text = text
        self.gram = gram
        # UTF-8 read as Latin-1 ("Â°", "m/sÂ²"), as some DAQs store units
        src = re.sub("Â(?=[°²³¹µ])", "", text)
        # superscript exponents directly after a name (m/s⁻²) -> ^-2
        src = re.sub(r"([⁰¹²³⁴⁵⁶⁷⁸⁹⁻⁺]+)", lambda m: "^" + m.group(1).translate(_SUPERSCRIPTS), src)
        # "N.m" / "Pa.s": a dot between letters is a product
        src = re.sub(r"(?<=[A-Za-zµμΩ°])\.(?=[A-Za-zµμΩ°])", "*", src)
        self.tokens: list[tuple[str, str]] = []
        pos = 0
        while pos < len(src):
            m = _TOKEN.match(src, pos)
            if m is None or m.end() == pos:
                if src[pos:].strip() == "":
                    break
                raise _err(text, f"cannot read {src[pos:]!r}")
            pos = m.end()
            kind = m.lastgroup
            assert kind is not None
            self.tokens.append((kind, m.group(kind)))
        self.i = 0
        self.offset: float | None = None
        self.n_atoms = 0

    def peek(self) -> tuple[str, str] | None:
        return self.tokens[self.i] if self.i < len(self.tokens) else None

    def take(self) -> tuple[str, str]:
        tok = self.tokens[self.i]
        self.i += 1
        return tok

    def parse(self) -> tuple[float, Dims]:
        if not self.tokens:
            return 1.0, _ZERO
        f, d = self.expr()
        tok = self.peek()
        if tok is not None:
            raise _err(self.text, f"unexpected {tok[1]!r}")
        return f, d

    def expr(self) -> tuple[float, Dims]:
        f, d = self.term()
        while True:
            tok = self.peek()
            if tok is None or tok == ("op", ")"):
                return f, d
            if tok[0] == "op" and tok[1] == "/":
                self.take()
                f2, d2 = self.term()
                f, d = f / f2, tuple(a - b for a, b in zip(d, d2, strict=True))
            else:
                if tok[0] == "op" and tok[1] in "*·⋅×":
                    self.take()
                f2, d2 = self.term()
                f, d = f * f2, tuple(a + b for a, b in zip(d, d2, strict=True))

    def term(self) -> tuple[float, Dims]:
        f, d = self.factor()
        tok = self.peek()
        if tok is not None and tok[0] == "pow":
            self.take()
            sign = 1
            nxt = self.peek()
            if nxt is not None and nxt[0] == "name" and nxt[1] in ("-", "+"):
                self.take()
                sign = -1 if nxt[1] == "-" else 1
            if nxt is not None and nxt[0] == "name" and re.fullmatch(r"[-+]\d+(\.\d*)?", nxt[1]):
                self.take()
                e = Fraction(nxt[1]).limit_denominator(100)
            else:
                num = self.peek()
                if num is None or num[0] != "num":
                    raise _err(self.text, "an exponent must be a number")
                self.take()
                e = sign * Fraction(num[1]).limit_denominator(100)
            f, d = f ** float(e), tuple(a * e for a in d)
        return f, d

    def factor(self) -> tuple[float, Dims]:
        if self.peek() is None:
            raise _err(self.text, "it ends where a unit is expected")
        kind, val = self.take()
        if kind == "num":
            return float(val), _ZERO
        if kind == "op" and val == "(":
            f, d = self.expr()
            if self.peek() != ("op", ")"):
                raise _err(self.text, "unbalanced parentheses")
            self.take()
            return f, d
        if kind == "name":
            m = _TRAILING_POWER.fullmatch(val)
            if m and val not in _ATOMS and m.group(1) not in ("mmHg",):
                # "m/s2", "mm2": a trailing digit is an exponent
                f, d, off = _atom(m.group(1), self.text, self.gram)
                e = Fraction(int(m.group(2)))
                self.n_atoms += 1
                return f ** float(e), tuple(a * e for a in d)
            f, d, off = _atom(val, self.text, self.gram)
            self.n_atoms += 1
            if off is not None:
                self.offset = off
            return f, d
        raise _err(self.text, f"unexpected {val!r}")


def _canonical(dims: Dims) -> str:
    if dims in _CANONICAL:
        return _CANONICAL[dims]
    num = [(b, e) for b, e in zip(_BASES, dims, strict=True) if e > 0]
    den = [(b, -e) for b, e in zip(_BASES, dims, strict=True) if e < 0]

    def fmt(parts: list[tuple[str, Fraction]]) -> str:
        return " ".join(b if e == 1 else f"{b}^{e}" for b, e in parts)

    top = fmt(num) or "1"
    if not den:
        return top
    bottom = fmt(den)
    return f"{top}/{bottom}" if len(den) == 1 else f"{top}/({bottom})"


@functools.lru_cache(maxsize=512)
def _parse(text: str, gram: bool) -> tuple[Unit, Dims]:
    stripped = re.sub(r"^U\s*/\s*min$", "rpm", text.strip())  # German "U/min"
    if stripped in ("", "-", "1"):
        return Unit(text, 1.0, 0.0, "1"), _ZERO
    p = _Parser(stripped, gram)
    factor, dims = p.parse()
    # an offset applies only to a lone temperature ("degC"), not to "W/degC"
    offset = p.offset if (p.offset is not None and p.n_atoms == 1 and dims == _TEMP and len(p.tokens) == 1) else 0.0
    si = _canonical(dims)
    if si == "N m" and re.search(r"(?<![A-Za-z])(k|M|m)?(J|Wh)(?![A-Za-z])", stripped):
        si = "J"
    return Unit(text, float(factor), float(offset), si), dims


def parse_unit(text: str) -> Unit:
    """Parse a unit string.

    Parameters
    ----------
    text : str
        E.g. ``"mV/g"``, ``"m/s²"``, ``"kg mm^2"``, ``"degC"``, ``"Volts"``.
        An empty string (or ``"-"``, ``"1"``) is dimensionless.

    Returns
    -------
    Unit

    Raises
    ------
    UnitError
        Naming the unit and listing the accepted ones.
    """
    if not isinstance(text, str):
        raise UnitError(f"unit {text!r} is not a string; write it like 'mV/g' or 'm/s^2'")
    return _parse(text, False)[0]


def _dims_for(dimension: str) -> Dims:
    if dimension in DIMENSIONS:
        return DIMENSIONS[dimension]
    try:
        return _parse(dimension, False)[1]  # an SI unit string names its dimension too
    except UnitError:
        raise UnitError(
            f"unknown dimension {dimension!r}; expected one of {', '.join(sorted(DIMENSIONS))} "
            "or an SI unit such as 'm/s^2'"
        ) from None


def dimension_of(unit: str, dimension: str | None = None) -> Unit:
    """Parse ``unit`` as a quantity of ``dimension`` (reading ``g`` as gram
    where gravity does not fit it).

    Raises
    ------
    UnitError
        If the unit is unknown or is not of that dimension.
    """
    u, dims = _parse(unit, False) if isinstance(unit, str) else (parse_unit(unit), _ZERO)
    if dimension is None:
        return u
    want = _dims_for(dimension)
    if dims == want:
        return u
    if re.search(r"g", unit):
        try:
            ug, dg = _parse(unit, True)
        except UnitError:
            ug, dg = None, None
        if ug is not None and dg == want:
            return ug
    raise UnitError(f"unit {unit!r} is {u.si}, not {dimension} ({_canonical(want)}); give a unit of {dimension}")


@overload
def to_si(value: float, unit: str, dimension: str | None = None) -> float: ...
@overload
def to_si(value: np.ndarray, unit: str, dimension: str | None = None) -> np.ndarray: ...
def to_si(value: float | np.ndarray, unit: str, dimension: str | None = None) -> float | np.ndarray:
    """Convert ``value`` in ``unit`` to SI.

    Parameters
    ----------
    value : float or ndarray
    unit : str
    dimension : str, optional
        The quantity expected (``"mass"``, ``"length"``, ``"acceleration"``,
        ... or an SI unit string); checks the unit and disambiguates ``g``.

    Returns
    -------
    float or ndarray
        A new value; arrays are not modified.
    """
    u = dimension_of(unit, dimension)
    if isinstance(value, np.ndarray):
        out = value * u.factor
        return out + u.offset if u.offset else out
    return float(value) * u.factor + u.offset


def _split_top(text: str) -> tuple[str, str] | None:
    """Split ``"mV/(m/s^2)"`` at its first top-level ``/`` into raw and measured parts."""
    depth = 0
    for i, ch in enumerate(text):
        if ch == "(":
            depth += 1
        elif ch == ")":
            depth -= 1
        elif ch == "/" and depth == 0:
            num, den = text[:i].strip(), text[i + 1 :].strip()
            if den.startswith("(") and den.endswith(")") and _balanced(den[1:-1]):
                den = den[1:-1]
            return num, den
    return None


def _balanced(s: str) -> bool:
    depth = 0
    for ch in s:
        depth += ch == "("
        depth -= ch == ")"
        if depth < 0:
            return False
    return depth == 0


def sensitivity_scale(
    sensitivity: float,
    unit: str,
    charge_gain: float | None = None,
    charge_gain_unit: str | None = None,
) -> tuple[float, str, str]:
    """Turn a transducer sensitivity into a raw-to-SI scale.

    Parameters
    ----------
    sensitivity : float
        Raw units per measured unit (> 0), e.g. 10.2 for ``"mV/(m/s^2)"``.
    unit : str
        ``"<raw>/<measured>"``: ``mV/g``, ``mV/(m/s^2)``, ``V/(m/s^2)``,
        ``mV/Pa``, ``V/Pa``, ``mV/bar``, ``V/bar``, ``pC/bar``, ``mV/N`` ...
    charge_gain, charge_gain_unit : float, str, optional
        Charge-amplifier gain (e.g. 10, ``"mV/pC"``) for a charge sensitivity
        (``pC/bar``): the recorded voltage is charge times gain.

    Returns
    -------
    scale : float
        SI measured units per SI raw unit: ``si = raw_si * scale``.
    raw_si : str
        SI unit of the raw samples (``"V"``, or ``"C"`` for a charge
        sensitivity without an amplifier gain).
    measured_si : str
        SI unit of the measured quantity (``"m/s^2"``, ``"Pa"``, ``"N"`` ...).

    Raises
    ------
    UnitError
        For a unit that is not ``raw/measured``, an unknown unit, a
        sensitivity that is not positive and finite, or a gain that does not
        turn charge into voltage.
    """
    try:
        s = float(sensitivity)
    except (TypeError, ValueError):
        raise UnitError(f"sensitivity {sensitivity!r} {unit} is not a number") from None
    if not (math.isfinite(s) and s > 0):
        raise UnitError(f"sensitivity {sensitivity!r} {unit} must be a positive number")
    parts = _split_top(unit) if isinstance(unit, str) else None
    if parts is None or not parts[0] or not parts[1]:
        raise UnitError(
            f"sensitivity unit {unit!r} is not '<raw unit>/<measured unit>'; write e.g. "
            "'mV/g', 'mV/(m/s^2)', 'mV/Pa', 'pC/bar' or 'mV/N'"
        )
    try:
        raw, raw_dims = _parse(parts[0], False)
        meas, meas_dims = _parse(parts[1], False)
    except UnitError as e:
        raise UnitError(f"sensitivity unit {unit!r}: {e}") from None
    s_si = s * raw.factor / meas.factor  # raw SI per measured SI
    raw_si = raw.si
    if charge_gain is not None or charge_gain_unit is not None:
        if charge_gain is None or charge_gain_unit is None:
            raise UnitError(f"sensitivity {s:g} {unit}: give both charge_gain and charge_gain_unit (e.g. 10, 'mV/pC')")
        if raw_dims != _CHARGE:
            raise UnitError(
                f"charge_gain {charge_gain:g} {charge_gain_unit} given, but sensitivity unit {unit!r} "
                "is not a charge per quantity (e.g. 'pC/bar'); drop the gain or give the charge sensitivity"
            )
        try:
            g = float(charge_gain)
        except (TypeError, ValueError):
            raise UnitError(f"charge_gain {charge_gain!r} is not a number") from None
        if not (math.isfinite(g) and g > 0):
            raise UnitError(f"charge_gain {charge_gain!r} {charge_gain_unit} must be a positive number")
        gparts = _split_top(charge_gain_unit)
        if gparts is None:
            raise UnitError(f"charge_gain_unit {charge_gain_unit!r} is not '<voltage>/<charge>', e.g. 'mV/pC'")
        gnum, gnum_dims = _parse(gparts[0], False)
        gden, gden_dims = _parse(gparts[1], False)
        if gnum_dims != _VOLT or gden_dims != _CHARGE:
            raise UnitError(
                f"charge_gain_unit {charge_gain_unit!r} does not turn charge into voltage; write e.g. 'mV/pC'"
            )
        s_si *= g * gnum.factor / gden.factor  # V per measured SI
        raw_si = "V"
    if not (math.isfinite(s_si) and s_si > 0 and math.isfinite(1.0 / s_si)):
        raise UnitError(f"sensitivity {s:g} {unit} is {s_si:g} {raw_si} per {meas.si}: outside what a float can scale")
    return 1.0 / s_si, raw_si, meas.si
