"""Plausibility ranges of what files, channel maps and the command line give.

A value outside its range is refused with the value and the range, not
carried through: a sensitivity of 1e-300 V/(m/s^2) or a sample rate of
4.29e9 Hz is a typing slip or a corrupt header, and silently produces
results near +-1e302.  The ranges are generous (several decades beyond the
transducers and DAQs in use), so that they only catch the impossible.
All in SI.
"""

from __future__ import annotations

import math

__all__ = [
    "SPEED_RPM",
    "SAMPLE_RATE_HZ",
    "MAX_PULSES_PER_REV",
    "TDC_OFFSET_DEG",
    "SENSITIVITY",
    "SI_MAGNITUDE",
    "GENERIC_SENSITIVITY",
    "GENERIC_MAGNITUDE",
    "sensitivity_range",
    "check_range",
]

#: Crank speeds in rpm (assumed: cranking at ~100 rpm to racing engines at
#: ~20000 rpm, with margin).
SPEED_RPM = (10.0, 30000.0)
#: Sample rates in Hz (assumed: a 1000 s raster of a slow logger to a 100 MHz
#: transient recorder).
SAMPLE_RATE_HZ = (1e-3, 1e8)
#: Tooth positions per revolution of a shaft encoder (assumed: optical
#: encoders reach 36000 lines, with interpolation ~1e5).
MAX_PULSES_PER_REV = 100_000
#: Angle of the encoder's reference mark after firing TDC, deg (one cycle either way).
TDC_OFFSET_DEG = (-720.0, 720.0)

#: Sensitivity ranges in SI (raw SI unit per measured SI unit) per role and
#: raw unit, from the transducers' data sheets with about three decades'
#: margin either way (assumed: e.g. accelerometers 0.1 mV/g to 10 V/g,
#: 0.1-1000 pC/g; microphones 0.1 mV/Pa to 1 V/Pa; cylinder pressure
#: 1-100 pC/bar, piezo-resistive 1 mV/bar to 1 V/bar; force 0.1 mV/N to
#: 100 mV/N, 1-100 pC/N; vibrometers 1 mV/(m/s) to 10 V/(mm/s)).
SENSITIVITY: dict[tuple[str, str], tuple[float, float]] = {
    ("acceleration", "V"): (1e-9, 1e3),
    ("acceleration", "C"): (1e-17, 1e-7),
    ("sound_pressure", "V"): (1e-8, 1e3),
    ("sound_pressure", "C"): (1e-17, 1e-7),
    ("cylinder_pressure", "V"): (1e-13, 1e-1),
    ("cylinder_pressure", "C"): (1e-21, 1e-11),
    ("force", "V"): (1e-10, 1e2),
    ("force", "C"): (1e-16, 1e-7),
    ("velocity", "V"): (1e-7, 1e7),
    ("velocity", "C"): (1e-15, 1e-5),
}
#: Any other role or raw unit: only the impossible is refused.
GENERIC_SENSITIVITY = (1e-30, 1e30)

#: Largest magnitude a calibrated value can plausibly have, per role (assumed:
#: shocks of 1e5 g, 194 dB sound, 10 kbar, 100 MN, 10 km/s, with margin).
SI_MAGNITUDE: dict[str, float] = {
    "acceleration": 1e7,
    "sound_pressure": 1e7,
    "cylinder_pressure": 1e10,
    "force": 1e9,
    "velocity": 1e5,
}
GENERIC_MAGNITUDE = 1e30


def sensitivity_range(role: str, raw_si: str) -> tuple[float, float]:
    """The plausible sensitivities (raw SI per measured SI) of ``role`` with raw unit ``raw_si``."""
    return SENSITIVITY.get((role, raw_si), GENERIC_SENSITIVITY)


def check_range(value: float, lo: float, hi: float) -> bool:
    """Whether ``value`` is a finite number within ``[lo, hi]``."""
    return isinstance(value, (int, float)) and math.isfinite(value) and lo <= value <= hi
