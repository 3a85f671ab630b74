"""Engine specs: geometry, piston, lubricant, structure, valve timing.

The data contract of an engine (DESIGN.md, "Engine spec").  All attributes
are SI (m, kg, kg m^2, Pa s, kg/m^3, K, N/m, N s/m, Pa); angles in degrees of
crank angle with 0 = firing TDC and the cycle in [0, 720); engine speed in
rpm.  Each value's provenance (paper and table, or "assumed: why") is kept
in ``EngineSpec.provenance`` under its dotted key (``"geometry.bore"``).

Sign convention (the one place it is fixed for the whole project)
-----------------------------------------------------------------
- Lateral quantities (side force, eccentricities e_t/e_b, offsets, block
  displacement) are positive towards the thrust side (TS).  A side force is
  the force the piston exerts on the liner: positive presses the TS wall.
- The crank turns so that in the power stroke the rod pushes the piston
  towards TS: the crank pin lies on the ATS side of the crank centre for
  0 < theta < 180 deg.  With r the crank radius, l the rod length and
  ``offset = pin_offset - crank_offset`` the conrod angle obeys
  ``sin(phi) = (r sin(theta) + offset) / l`` (phi > 0: the rod's compressive
  force pushes the piston towards TS).
- Axial coordinate x: piston (pin) displacement from its top position,
  positive towards the crankshaft; v and a are its time derivatives.  theta
  = 0 is the crank pin on the cylinder axis side (crank "up"); with offsets
  the piston's top position lies arcsin(offset / (l + r)) before it.
- Tilt beta (``tilt_rad``): positive when the skirt top moves towards TS.
  Skirt axial position xi from the skirt top (0) to the bottom (L); the pin
  is at xi = a (``pin_from_skirt_top``), the centre of gravity at xi = b.
  e_t = e_pin + a beta and e_b = e_pin - (L - a) beta.
- Moments about the pin are positive in the sense of beta.
- Accelerometer traces (``block_accel_ts_m_s2`` / ``_ats_``) are positive
  along each sensor's outward normal (away from the bore): TS reads the
  block's lateral acceleration, ATS its negative.
- Events: ``side`` is the wall the piston strikes ("TS" / "ATS").

Files
-----
A spec is a TOML file.  Top-level strings ``name`` and ``description``;
tables ``[geometry] [piston] [lubricant] [structure] [lumped] [valves]
[operating]`` and optionally ``[combustion]``; every value is a table
``{ value = ..., unit = "...", source = "..." }``, e.g.
``bore = { value = 96, unit = "mm", source = "seed 004 Table 1" }`` or
``source = "assumed: typical 450 cc motocross piston"``.  ``skirt_profile``
is ``{ value = [[x/L, drop], ...], unit = "um", source = "..." }`` (x/L
dimensionless, the drop in the given length unit).  Rotational stiffness
and damping of the lumped tilt take units per angle ("N m/rad", "N m s/rad").

Fields added to the original contract (defaults keep old specs valid):
``Piston.conrod_reciprocating_mass`` (small-end mass lumped at the pin),
``Lumped.tilt_stiffness`` / ``tilt_damping``, ``Operating.exhaust_pressure``
/ ``crankcase_pressure`` and the ``Combustion`` table (synthetic pressure).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from model.data import path as data_path
from model.data import read_toml
from model.errors import SpecError

__all__ = [
    "Geometry",
    "Piston",
    "Lubricant",
    "Structure",
    "Lumped",
    "Valves",
    "Operating",
    "Combustion",
    "EngineSpec",
    "load_engine",
    "list_engines",
    "apply_overrides",
    "parse_override",
    "engine_path",
]


@dataclass(frozen=True)
class Geometry:
    """Cranktrain geometry.

    bore, stroke, conrod_length : m
    compression_ratio : -
    pin_offset : m, gudgeon-pin offset from the cylinder axis (+ towards TS)
    crank_offset : m, crankshaft (desaxe) offset from the cylinder axis (+ towards TS)
    cylinders : int
    strokes : int (4; the model's cycle convention is 4-stroke)
    """

    bore: float
    stroke: float
    conrod_length: float
    compression_ratio: float
    pin_offset: float = 0.0
    crank_offset: float = 0.0
    cylinders: int = 1
    strokes: int = 4

    @property
    def crank_radius(self) -> float:
        return self.stroke / 2.0

    @property
    def offset(self) -> float:
        """Net lateral offset ``pin_offset - crank_offset`` entering sin(phi)."""
        return self.pin_offset - self.crank_offset

    @property
    def bore_area(self) -> float:
        return math.pi * self.bore**2 / 4.0

    @property
    def displacement(self) -> float:
        """Swept volume of one cylinder, m^3 (exact with offsets)."""
        r, l, e = self.crank_radius, self.conrod_length, self.offset
        top = math.sqrt((l + r) ** 2 - e**2)
        bottom = math.sqrt((l - r) ** 2 - e**2)
        return self.bore_area * (top - bottom)

    @property
    def clearance_volume(self) -> float:
        return self.displacement / (self.compression_ratio - 1.0)


@dataclass(frozen=True)
class Piston:
    """Piston and pin (seed 004 Fig 3 symbols in brackets).

    mass [m_pis], pin_mass [m_pin] : kg
    inertia [I_pis] : kg m^2, centroidal moment of inertia about the pin axis direction
    skirt_length [L] : m
    pin_from_skirt_top [a] : m, axial distance pin bore - top of skirt
    cog_from_skirt_top [b] : m, axial distance centre of gravity - top of skirt
    cog_offset [d_COG] : m, lateral COG offset from the pin (+ towards TS)
    gas_force_offset [d_p] : m, lateral offset of the gas-force line from the pin
    clearance [C] : m, nominal radial clearance piston skirt - liner (> 0)
    skirt_arc_deg : deg, circumferential extent of each skirt pad (TS and ATS)
    skirt_profile : ((x/L, radial drop in m), ...) barrel profile along the skirt,
        x measured from the skirt top; drop 0 at the crest
    conrod_reciprocating_mass : kg, share of the conrod mass lumped at the pin
        (two-mass rod model); adds to the axial inertia only
    """

    mass: float
    pin_mass: float
    inertia: float
    skirt_length: float
    pin_from_skirt_top: float
    cog_from_skirt_top: float
    clearance: float
    cog_offset: float = 0.0
    gas_force_offset: float = 0.0
    skirt_arc_deg: float = 60.0
    skirt_profile: tuple[tuple[float, float], ...] = ((0.0, 0.0), (1.0, 0.0))
    conrod_reciprocating_mass: float = 0.0

    @property
    def reciprocating_mass(self) -> float:
        """Mass moving with the pin along the axis: piston + pin + rod share."""
        return self.mass + self.pin_mass + self.conrod_reciprocating_mass


@dataclass(frozen=True)
class Lubricant:
    """Lubricant rheology (Roelands viscosity, Dowson-Higginson density).

    eta0 : Pa s at t0 and atmospheric pressure
    rho0 : kg/m^3 at atmospheric pressure
    roelands_z, roelands_s0 : Roelands pressure and temperature indices
    t0 : K, reference temperature of eta0
    """

    eta0: float
    rho0: float
    roelands_z: float
    roelands_s0: float
    t0: float


@dataclass(frozen=True)
class Structure:
    """Liner, block and air for impact energy, impedance and radiation
    (seed 004 eqs 7-17, Table 1).

    liner_density, block_density : kg/m^3
    liner_wave_speed : m/s
    liner_outer_diameter, block_diameter : m
    liner_thickness, block_thickness : m
    radiation_efficiency [sigma] : -
    air_density [rho_a] : kg/m^3
    air_sound_speed [c_a] : m/s
    microphone_distance : m, distance of the microphones from the block surface
    """

    liner_density: float
    block_density: float
    liner_wave_speed: float
    liner_outer_diameter: float
    block_diameter: float
    liner_thickness: float
    block_thickness: float
    radiation_efficiency: float = 1.0
    air_density: float = 1.204
    air_sound_speed: float = 343.2
    microphone_distance: float = 1.0


@dataclass(frozen=True)
class Lumped:
    """Lumped 3-DOF parameters (seed 001 eq 7, seed 002 eqs 1-2).

    skirt_mass : kg, lateral dynamic mass of the piston assembly
    block_mass : kg, lateral dynamic mass of the block
    skirt_stiffness, skirt_damping : N/m, N s/m, permanent piston-block coupling
        (skirt / oil film as linear elements; 0 for a free piston between impacts)
    block_stiffness, block_damping : N/m, N s/m, block to ground
    contact_stiffness, contact_damping : N/m, N s/m, the clearance stop
        (linear spring-dashpot, no tension)
    tilt_stiffness, tilt_damping : N m/rad, N m s/rad, piston tilt to block
    """

    skirt_mass: float
    skirt_stiffness: float
    skirt_damping: float
    block_mass: float
    block_stiffness: float
    block_damping: float
    contact_stiffness: float
    contact_damping: float
    tilt_stiffness: float = 0.0
    tilt_damping: float = 0.0


@dataclass(frozen=True)
class Valves:
    """Valve events in crank degrees, 0 = firing TDC, [0, 720)."""

    ivo: float
    ivc: float
    evo: float
    evc: float

    def as_dict(self) -> dict[str, float]:
        return {"IVO": self.ivo, "IVC": self.ivc, "EVO": self.evo, "EVC": self.evc}


@dataclass(frozen=True)
class Operating:
    """Default operating point of the spec (overridable per run).

    speed_rpm, torque_nm, oil_temperature (K), liner_temperature (K),
    intake_pressure (Pa), peak_pressure (Pa) for a synthetic trace,
    exhaust_pressure (Pa) during the exhaust stroke of a synthetic trace,
    crankcase_pressure (Pa) under the piston (gas force = (p - p_cc) A).
    """

    speed_rpm: float
    torque_nm: float = 0.0
    oil_temperature: float = 363.15
    liner_temperature: float = 373.15
    intake_pressure: float = 101325.0
    peak_pressure: float | None = None
    exhaust_pressure: float = 105000.0
    crankcase_pressure: float = 101325.0


@dataclass(frozen=True)
class Combustion:
    """Synthetic-pressure parameters (Wiebe heat release, polytropic gas).

    start_deg : deg, start of heat release relative to firing TDC (negative = before)
    duration_deg : deg, heat-release duration
    wiebe_a, wiebe_m : Wiebe efficiency and form factors
    polytropic_exponent : - , of compression, expansion and the apparent heat release
    """

    start_deg: float = -20.0
    duration_deg: float = 55.0
    wiebe_a: float = 5.0
    wiebe_m: float = 2.0
    polytropic_exponent: float = 1.32


@dataclass(frozen=True)
class EngineSpec:
    name: str
    description: str
    geometry: Geometry
    piston: Piston
    lubricant: Lubricant
    structure: Structure
    lumped: Lumped
    valves: Valves
    operating: Operating
    provenance: Mapping[str, str] = field(default_factory=dict)
    source: str = ""
    combustion: Combustion = field(default_factory=Combustion)

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["provenance"] = dict(self.provenance)
        return d


# ---------------------------------------------------------------------------
# Field registry: dimension (model.units) and check of every key

_TABLES: dict[str, type] = {
    "geometry": Geometry,
    "piston": Piston,
    "lubricant": Lubricant,
    "structure": Structure,
    "lumped": Lumped,
    "valves": Valves,
    "operating": Operating,
    "combustion": Combustion,
}
_OPTIONAL_TABLES = {"combustion"}

# key -> (dimension for model.units.to_si, rule, SI description for messages)
_POS, _NONNEG, _FINITE = "> 0", ">= 0", "finite"
_RULES: dict[str, tuple[str, str]] = {
    "geometry.bore": ("length", _POS),
    "geometry.stroke": ("length", _POS),
    "geometry.conrod_length": ("length", _POS),
    "geometry.compression_ratio": ("dimensionless", "> 1"),
    "geometry.pin_offset": ("length", _FINITE),
    "geometry.crank_offset": ("length", _FINITE),
    "geometry.cylinders": ("dimensionless", "integer >= 1"),
    "geometry.strokes": ("dimensionless", "4"),
    "piston.mass": ("mass", _POS),
    "piston.pin_mass": ("mass", _POS),
    "piston.inertia": ("inertia", _POS),
    "piston.skirt_length": ("length", _POS),
    "piston.pin_from_skirt_top": ("length", _NONNEG),
    "piston.cog_from_skirt_top": ("length", _FINITE),
    "piston.clearance": ("length", _POS),
    "piston.cog_offset": ("length", _FINITE),
    "piston.gas_force_offset": ("length", _FINITE),
    "piston.skirt_arc_deg": ("angle", "in (0, 180]"),
    "piston.skirt_profile": ("length", "profile"),
    "piston.conrod_reciprocating_mass": ("mass", _NONNEG),
    "lubricant.eta0": ("viscosity", _POS),
    "lubricant.rho0": ("density", _POS),
    "lubricant.roelands_z": ("dimensionless", _POS),
    "lubricant.roelands_s0": ("dimensionless", _NONNEG),
    "lubricant.t0": ("temperature", "> 138 K"),
    "structure.liner_density": ("density", _POS),
    "structure.block_density": ("density", _POS),
    "structure.liner_wave_speed": ("velocity", _POS),
    "structure.liner_outer_diameter": ("length", _POS),
    "structure.block_diameter": ("length", _POS),
    "structure.liner_thickness": ("length", _POS),
    "structure.block_thickness": ("length", _POS),
    "structure.radiation_efficiency": ("dimensionless", "in (0, 1]"),
    "structure.air_density": ("density", _POS),
    "structure.air_sound_speed": ("velocity", _POS),
    "structure.microphone_distance": ("length", _POS),
    "lumped.skirt_mass": ("mass", _POS),
    "lumped.skirt_stiffness": ("stiffness", _NONNEG),
    "lumped.skirt_damping": ("damping", _NONNEG),
    "lumped.block_mass": ("mass", _POS),
    "lumped.block_stiffness": ("stiffness", _NONNEG),
    "lumped.block_damping": ("damping", _NONNEG),
    "lumped.contact_stiffness": ("stiffness", _POS),
    "lumped.contact_damping": ("damping", _NONNEG),
    "lumped.tilt_stiffness": ("per_angle:N m/deg", _NONNEG),
    "lumped.tilt_damping": ("per_angle:N m s/deg", _NONNEG),
    "valves.ivo": ("angle", "in [0, 720)"),
    "valves.ivc": ("angle", "in [0, 720)"),
    "valves.evo": ("angle", "in [0, 720)"),
    "valves.evc": ("angle", "in [0, 720)"),
    "operating.speed_rpm": ("rpm", _POS),
    "operating.torque_nm": ("torque", _FINITE),
    "operating.oil_temperature": ("temperature", _POS),
    "operating.liner_temperature": ("temperature", _POS),
    "operating.intake_pressure": ("pressure", _POS),
    "operating.peak_pressure": ("pressure", _POS),
    "operating.exhaust_pressure": ("pressure", _POS),
    "operating.crankcase_pressure": ("pressure", _NONNEG),
    "combustion.start_deg": ("angle", "in [-90, 90]"),
    "combustion.duration_deg": ("angle", "in (0, 180]"),
    "combustion.wiebe_a": ("dimensionless", _POS),
    "combustion.wiebe_m": ("dimensionless", _NONNEG),
    "combustion.polytropic_exponent": ("dimensionless", "in (1, 1.67]"),
}

# Plausible windows of each valve event (crank deg, 0 = firing TDC).
_VALVE_WINDOWS = {
    "evo": (90.0, 270.0, "in the power stroke, around BDC 180"),
    "ivo": (270.0, 450.0, "around the gas-exchange TDC 360"),
    "evc": (300.0, 480.0, "around the gas-exchange TDC 360"),
    "ivc": (480.0, 720.0, "after intake BDC 540, in the compression stroke"),
}


def _engines_dir() -> Path:
    return data_path("engines")


def list_engines() -> list[str]:
    """Names of the bundled engine specs (``datasets/engines/<name>.toml``)."""
    return sorted(p.stem for p in _engines_dir().glob("*.toml"))


def engine_path(name_or_path: str | Path) -> Path:
    """Resolve a bundled engine name or a path to an engine TOML file.

    Raises
    ------
    SpecError
        If it is neither an existing file nor a bundled name.
    """
    p = Path(name_or_path)
    if p.suffix.lower() == ".toml" or p.exists() or len(p.parts) > 1:
        if not p.is_file():
            raise SpecError(
                f"engine spec file {p} not found; give an existing TOML file or a bundled name "
                f"({', '.join(list_engines())})"
            )
        return p
    cand = _engines_dir() / f"{name_or_path}.toml"
    if cand.is_file():
        return cand
    raise SpecError(
        f"unknown engine {str(name_or_path)!r}: neither a file nor a bundled engine; "
        f"bundled: {', '.join(list_engines())}"
    )


def load_engine(name_or_path: str | Path, overrides: Mapping[str, Any] | None = None) -> EngineSpec:
    """Load and validate an engine spec.

    Parameters
    ----------
    name_or_path : str or Path
        A bundled name (:func:`list_engines`, e.g. ``"honda-crf450r"``) or a
        path to an engine TOML file.
    overrides : mapping, optional
        Dotted keys to replace, for parameter sweeps:
        ``{"piston.clearance": 20e-6}``.  A number is in SI (rpm for
        ``operating.speed_rpm``, deg for angles, K for temperatures); a
        string may carry a unit (``"20 um"``).  The result is validated.

    Returns
    -------
    EngineSpec

    Raises
    ------
    SpecError
        One line naming the file and dotted key, what was found, what is
        expected.
    """
    path = engine_path(name_or_path)
    where = str(path)
    values, prov, name, desc = _parse_file(read_toml(path, SpecError, where), where)
    if overrides:
        _apply(values, prov, overrides)
    return _build(values, prov, name or path.stem, desc, where)


def apply_overrides(spec: EngineSpec, overrides: Mapping[str, Any]) -> EngineSpec:
    """Return a new, validated spec with dotted keys replaced (see :func:`load_engine`)."""
    values: dict[str, dict[str, Any]] = {}
    for tname in _TABLES:
        values[tname] = dataclasses.asdict(getattr(spec, tname))
    prov = dict(spec.provenance)
    _apply(values, prov, overrides)
    return _build(values, prov, spec.name, spec.description, spec.source or spec.name)


def parse_override(text: str) -> tuple[str, Any]:
    """Split ``"piston.clearance=20 um"`` into ``("piston.clearance", "20 um")``.

    Raises
    ------
    SpecError
        If there is no ``=`` or no key.
    """
    if "=" not in text:
        raise SpecError(f"override {text!r} is not key=value; write e.g. piston.clearance=20um")
    key, val = text.split("=", 1)
    key = key.strip()
    if not key:
        raise SpecError(f"override {text!r} has no key; write e.g. piston.clearance=20um")
    return key, val.strip()


# ---------------------------------------------------------------------------


def _parse_file(raw: dict[str, Any], where: str):
    values: dict[str, dict[str, Any]] = {}
    prov: dict[str, str] = {}
    name = raw.get("name", "")
    desc = raw.get("description", "")
    for k in ("name", "description"):
        if k in raw and not isinstance(raw[k], str):
            raise SpecError(f"{where}: {k} = {raw[k]!r} must be a string")
    for tname, tval in raw.items():
        if tname in ("name", "description"):
            continue
        if tname not in _TABLES:
            raise SpecError(
                f"{where}: unknown key {tname!r}; expected name, description and the tables "
                f"{', '.join('[' + t + ']' for t in _TABLES)}"
            )
        if not isinstance(tval, dict):
            raise SpecError(f"{where}: {tname} must be a table [{tname}]")
        allowed = {f.name for f in dataclasses.fields(_TABLES[tname])}
        tab: dict[str, Any] = {}
        for key, entry in tval.items():
            dotted = f"{tname}.{key}"
            if key not in allowed:
                raise SpecError(f"{where}: unknown key {dotted}; expected one of {', '.join(sorted(allowed))}")
            if not isinstance(entry, dict) or "value" not in entry:
                raise SpecError(
                    f'{where}: {dotted} = {entry!r} must be a table {{ value = ..., unit = "...", source = "..." }}'
                )
            extra = set(entry) - {"value", "unit", "source"}
            if extra:
                raise SpecError(f"{where}: {dotted} has unknown entries {sorted(extra)}; expected value, unit, source")
            src = entry.get("source")
            if not isinstance(src, str) or not src.strip():
                raise SpecError(
                    f"{where}: {dotted} has no source; give its provenance, e.g. "
                    'source = "seed 004 Table 1" or source = "assumed: why"'
                )
            unit = entry.get("unit", "")
            if not isinstance(unit, str):
                raise SpecError(f"{where}: {dotted} unit {unit!r} must be a string")
            tab[key] = _convert(dotted, entry["value"], unit, where)
            prov[dotted] = src.strip()
        values[tname] = tab
    for tname in _TABLES:
        if tname not in values:
            if tname in _OPTIONAL_TABLES:
                values[tname] = {}
            else:
                raise SpecError(f"{where}: missing table [{tname}]; every engine spec needs it")
    return values, prov, name, desc


def _convert(dotted: str, value: Any, unit: str, where: str) -> Any:
    """Convert one value (in ``unit``) to the SI the dataclasses hold."""
    from model.units import UnitError, to_si

    dim, rule = _RULES[dotted]
    try:
        if rule == "profile":
            pts = _profile_points(dotted, value, where)
            scale = to_si(1.0, unit, "length")
            return tuple((float(x), float(d) * scale) for x, d in pts)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SpecError(f"{where}: {dotted} value {value!r} is not a number")
        if dim == "rpm":  # kept in rpm; the ratio of factors keeps 2000 rpm exactly 2000.0
            return float(value) * (to_si(1.0, unit, "rotational_speed") / to_si(1.0, "rpm", "rotational_speed"))
        if dim.startswith("per_angle:"):
            # N m per deg from the unit system, stored per rad
            return to_si(float(value), unit, dim.split(":", 1)[1]) * (180.0 / math.pi)
        if dim == "dimensionless":
            v = to_si(float(value), unit or "1", "dimensionless")
            return int(value) if rule in ("integer >= 1", "4") and float(value).is_integer() else v
        return to_si(float(value), unit, dim)
    except UnitError as exc:
        raise SpecError(f"{where}: {dotted} unit {unit!r}: {exc}") from None


def _profile_points(dotted: str, value: Any, where: str) -> list[tuple[float, float]]:
    ok = isinstance(value, (list, tuple)) and len(value) >= 2
    pts: list[tuple[float, float]] = []
    if ok:
        for p in value:
            if (
                not isinstance(p, (list, tuple))
                or len(p) != 2
                or not all(isinstance(q, (int, float)) and not isinstance(q, bool) for q in p)
            ):
                ok = False
                break
            pts.append((float(p[0]), float(p[1])))
    if not ok:
        raise SpecError(
            f"{where}: {dotted} = {value!r} must be a list of at least two [x/L, drop] pairs, "
            "e.g. [[0, 10], [0.4, 0], [1, 25]]"
        )
    return pts


def _apply(values: dict[str, dict[str, Any]], prov: dict[str, str], overrides: Mapping[str, Any]) -> None:
    for key, val in overrides.items():
        tname, _, fname = str(key).partition(".")
        if key not in _RULES:
            raise SpecError(
                f"override {key}: unknown key; expected a dotted key such as piston.clearance "
                f"(tables: {', '.join(_TABLES)})"
            )
        where = f"override {key}={val!r}"
        v: float | tuple[tuple[float, float], ...]
        if isinstance(val, str):
            m = re.fullmatch(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*)", val)
            if m is None:
                raise SpecError(f"{where}: not a number with an optional unit (e.g. '20 um')")
            num = float(m.group(1))
            unit = m.group(2).strip()
            if not unit:
                v = num  # SI
            else:
                v = _convert(key, num, unit, where)
        elif _RULES[key][1] == "profile":
            v = tuple((float(x), float(d)) for x, d in _profile_points(key, val, where))
        elif isinstance(val, (int, float)) and not isinstance(val, bool):
            v = val
        else:
            raise SpecError(f"{where}: not a number")
        values[tname][fname] = v
        prov[key] = f"override: {val}"


def _check(dotted: str, v: Any, where: str) -> None:
    rule = _RULES[dotted][1]
    if v is None:
        return
    if rule == "profile":
        xs = [p[0] for p in v]
        if any(not math.isfinite(x) for p in v for x in p):
            raise SpecError(f"{where}: {dotted} has non-finite points")
        if xs[0] < 0 or xs[-1] > 1 or any(b <= a for a, b in itertools.pairwise(xs)):
            raise SpecError(f"{where}: {dotted} x/L = {xs} must increase strictly within [0, 1]")
        if any(p[1] < 0 for p in v):
            raise SpecError(f"{where}: {dotted} radial drops must be >= 0 (0 at the crest)")
        return
    fv = float(v)
    bad = not math.isfinite(fv)
    if rule == _POS:
        bad |= not fv > 0
    elif rule == _NONNEG:
        bad |= not fv >= 0
    elif rule == "> 1":
        bad |= not fv > 1
    elif rule == "> 138 K":
        bad |= not fv > 138.0
    elif rule == "integer >= 1":
        bad |= not (fv >= 1 and float(fv).is_integer())
    elif rule == "4":
        if fv != 4:
            raise SpecError(
                f"{where}: {dotted} = {v!r}: only 4-stroke engines are supported (the model's "
                "cycle is [0, 720) crank degrees)"
            )
    elif rule.startswith("in "):
        lo_s, hi_s = rule[3:].strip("()[]").split(",")
        lo, hi = float(lo_s), float(hi_s)
        lo_ok = fv >= lo if rule[3] == "[" else fv > lo
        hi_ok = fv <= hi if rule[-1] == "]" else fv < hi
        bad |= not (lo_ok and hi_ok)
    if bad:
        raise SpecError(f"{where}: {dotted} = {v!r} (SI) is invalid; expected {rule}")


def _build(values: dict[str, dict[str, Any]], prov: dict[str, str], name: str, desc: str, where: str) -> EngineSpec:
    parts: dict[str, Any] = {}
    prov = dict(prov)
    for tname, cls in _TABLES.items():
        tab = values.get(tname, {})
        kwargs = {}
        for f in dataclasses.fields(cls):
            dotted = f"{tname}.{f.name}"
            if f.name in tab:
                kwargs[f.name] = tab[f.name]
            elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise SpecError(
                    f"{where}: missing key {dotted} ({_RULES[dotted][0]}); add "
                    f'{f.name} = {{ value = ..., unit = "...", source = "..." }} to [{tname}]'
                )
            else:
                prov.setdefault(dotted, "default of model.spec (not in the spec file)")
            if f.name in kwargs:
                _check(dotted, kwargs[f.name], where)
        parts[tname] = cls(**kwargs)
    spec = EngineSpec(
        name=name,
        description=desc,
        provenance=prov,
        source=where,
        **parts,
    )
    _cross_check(spec, where)
    return spec


def _cross_check(spec: EngineSpec, where: str) -> None:
    g, p, s, v, o = spec.geometry, spec.piston, spec.structure, spec.valves, spec.operating
    if g.conrod_length <= g.crank_radius + abs(g.offset):
        raise SpecError(
            f"{where}: geometry.conrod_length = {g.conrod_length:g} m must exceed crank radius "
            f"{g.crank_radius:g} m + |pin_offset - crank_offset| {abs(g.offset):g} m"
        )
    for k in ("pin_offset", "crank_offset"):
        if abs(getattr(g, k)) >= g.bore / 4:
            raise SpecError(f"{where}: geometry.{k} = {getattr(g, k):g} m is implausible (>= bore/4)")
    if p.pin_from_skirt_top > p.skirt_length:
        raise SpecError(
            f"{where}: piston.pin_from_skirt_top = {p.pin_from_skirt_top:g} m lies below the skirt "
            f"(skirt_length {p.skirt_length:g} m); expected 0 <= a <= L"
        )
    if p.clearance >= g.bore / 20:
        raise SpecError(
            f"{where}: piston.clearance = {p.clearance:g} m is implausible for bore {g.bore:g} m "
            "(radial clearances are tens of micrometres); check its unit"
        )
    if s.liner_outer_diameter <= g.bore:
        raise SpecError(
            f"{where}: structure.liner_outer_diameter = {s.liner_outer_diameter:g} m must exceed the bore {g.bore:g} m"
        )
    if s.block_diameter <= s.liner_outer_diameter:
        raise SpecError(
            f"{where}: structure.block_diameter = {s.block_diameter:g} m must exceed "
            f"liner_outer_diameter {s.liner_outer_diameter:g} m"
        )
    for k, (lo, hi, what) in _VALVE_WINDOWS.items():
        val = getattr(v, k)
        if not lo <= val < hi:
            raise SpecError(
                f"{where}: valves.{k} = {val:g} deg is implausible; expected {lo:g}-{hi:g} deg ({what}; "
                "crank convention 0 = firing TDC)"
            )
    if not v.evo < v.evc:
        raise SpecError(f"{where}: valves.evo = {v.evo:g} must come before valves.evc = {v.evc:g}")
    if not v.ivo < v.ivc:
        raise SpecError(f"{where}: valves.ivo = {v.ivo:g} must come before valves.ivc = {v.ivc:g}")
    if o.peak_pressure is not None and o.peak_pressure <= o.intake_pressure:
        raise SpecError(
            f"{where}: operating.peak_pressure = {o.peak_pressure:g} Pa must exceed intake_pressure "
            f"{o.intake_pressure:g} Pa (absolute pressures)"
        )
