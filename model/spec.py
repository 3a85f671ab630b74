"""Engine specs: geometry, piston, lubricant, structure, valve timing.

The data contract of an engine (DESIGN.md, "Engine spec").  All attributes
are SI (m, kg, kg m^2, Pa s, kg/m^3, K, N/m, N s/m); angles in degrees of
crank angle with 0 = firing TDC and the cycle in [0, 720).  Each value's
provenance (paper and table, or "assumed: why") is kept in
``EngineSpec.provenance`` under its dotted key (``"geometry.bore"``).

Sign convention (the one place it is fixed for the whole project):
lateral quantities (side force, eccentricity, offsets) are positive towards
the thrust side (TS).  The crank turns so that in the power stroke the rod
pushes the piston towards TS.

THIS FILE IS A SKELETON: field names are the contract; loading and
validation (:func:`load_engine`) are being written.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "Geometry",
    "Piston",
    "Lubricant",
    "Structure",
    "Lumped",
    "Valves",
    "Operating",
    "EngineSpec",
]


@dataclass(frozen=True)
class Geometry:
    """Cranktrain geometry.

    bore, stroke, conrod_length : m
    compression_ratio : -
    pin_offset : m, gudgeon-pin offset from the cylinder axis (+ towards TS)
    crank_offset : m, crankshaft (desaxe) offset from the cylinder axis (+ towards TS)
    cylinders : int
    strokes : int (4 or 2)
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

    skirt_mass, block_mass : kg (dynamic masses)
    skirt_stiffness, block_stiffness, contact_stiffness : N/m
    skirt_damping, block_damping, contact_damping : N s/m
    """

    skirt_mass: float
    skirt_stiffness: float
    skirt_damping: float
    block_mass: float
    block_stiffness: float
    block_damping: float
    contact_stiffness: float
    contact_damping: float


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
    intake_pressure (Pa), peak_pressure (Pa) for a synthetic trace.
    """

    speed_rpm: float
    torque_nm: float = 0.0
    oil_temperature: float = 363.15
    liner_temperature: float = 373.15
    intake_pressure: float = 101325.0
    peak_pressure: float | None = None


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

    def to_dict(self) -> dict[str, Any]:
        import dataclasses

        return dataclasses.asdict(self)
