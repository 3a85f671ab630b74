"""Impact energy, impedance, structural attenuation, sound power and SPL
(seed 004 sections 4-5, eqs 7-17), and a predicted microphone signal.

All functions work on arrays (one value per skirt grid element, or a
history) and return new arrays.

Chain of seed 004, per grid element (i, j) of a skirt pad, between two time
steps 1 and 2:

* transferred energy (eq 7): ``W = F_bar (h1 - h2)`` with ``F_bar`` the mean
  local film force ``p dA`` of the two steps; positive when the film is
  squeezed (the paper's "Energy"), otherwise the element contributes
  nothing ("Null").  The printed eq 7 reads ``F (h2 - h1)``; the text says
  W > 0 for a squeezed film (dh < 0), which fixes the sign used here.
* impact velocity ``v_v = (h1 - h2)/dt`` and impact power ``P_v = W/dt``
  (section 5); impedance ``Z = F/v_v`` (eq 14), so ``P_v = Z v_v^2`` (eq 10).
* attenuation (eq 13): ``eta = sigma rho_a c_a (rho_v h_v)/(rho_r h_r) A_v / Z``
  from eqs 8-12 (radiated power ``sigma rho_a c_a A_r v_r^2``, energy
  conservation liner -> block ``rho_v h_v A_v v_v^2 = rho_r h_r A_r v_r^2``).
* acoustic power ``P_a = eta P_v`` (eq 8); it reduces to
  ``sigma rho_a c_a (rho_v h_v)/(rho_r h_r) A_v v_v^2``: the impedance
  cancels, which :func:`acoustic_power` uses and a test checks.  The one
  change to the paper: ``eta <= 1`` per element (:func:`acoustic_power`),
  since eq 13 lets nearly unloaded elements radiate more than they receive.
* sound power level (eq 15) ``Lw = 10 log10(P_a / 1e-12 W)``; SPL at the
  distance ``R_b`` with the field factor ``s0`` (eq 16, 1 free field,
  2 hemispherical as in the paper) ``SPL = Lw + 10 log10(s0 / (4 pi R_b^2))``;
  sides and elements combined energetically (eq 17).

The levels of seed 004 cannot be reached with its own equations
-----------------------------------------------------------------
The chain above is the paper's, checked term by term (tests), with no
per-element/summed, mm/m, area or 10/20 log slip: powers of elements are
summed (eq 17 sums ``10^(SPL/10)``, i.e. powers), areas are the grid
elements' ``dx dy`` in m^2 and the impedance cancels.  What is left,
``P_a = sigma rho_a c_a (rho_v h_v)/(rho_r h_r) A_v v_v^2``, caps the
radiated power by the approach velocity.  With Table 1 (liner 2800 kg/m^3,
5.25 mm; block 2753 kg/m^3, 16 mm; sigma = 1, air 1.204 kg/m^3 at
343.2 m/s) the factor is 137.9 Pa s/m; one 60 deg x 32 mm skirt pad of the
96 mm bore is 1.61e-3 m^2.  Even with the whole pad approaching at
0.2 m/s, the largest velocity of the paper's Fig 10, all the time,
``P_a`` = 8.9e-3 W: Lw = 99.5 dB and 91.5 dB SPL at 1 m (s0 = 2).

* The paper's filtered averages, 104.05 dB (3500 rpm) and 106.59 dB
  (4250 rpm) at 1 m, mean Lw = 112.0 / 114.6 dB, i.e. 0.16 / 0.29 W
  radiated on average: a whole pad approaching at 0.85 / 1.14 m/s
  throughout, four to six times Fig 10's peak.  (0.16 W is 1.1e-5 of the
  14.7 kW brake power, a usual figure for all of an engine's noise, which
  the measured 106.04 dB is.)
* Its Fig 12 peaks near 140 dB = 100 W would need 21 m/s.  They match the
  impact power ``P_v`` itself: the CRF450R run of
  ``benchmarks/bench_transient.py`` (3500 rpm, 40 N m, 68.5 bar) has
  ``P_v`` up to 216 W (143 dB re 1 pW) and 4.6 W on average on TS, while
  its radiated ``P_a`` peaks at 1.1e-3 W (90.4 dB), a mean attenuation
  ``P_a / P_v`` of 3e-6, and the band-passed SPL averages 63.7 dB
  (64.7 dB at 4250 rpm / 42 N m): 40-42 dB below the paper.  Fig 12 thus
  looks like ``10 log10(P_v / 1e-12 W)``, attenuation about 1, which
  would give about 119 dB SPL, above the paper's 104 dB.

Seed 004 states no skirt geometry, clearance or areas, so the gap cannot
be traced to one slip; the model keeps the equations as printed and the
paper's levels are compared qualitatively only (DESIGN.md).  Eq 12 gives
the liner the piston's approach velocity, which if anything overstates
the radiated power.
"""

from __future__ import annotations

import numpy as np

from model.errors import ModelInputError

__all__ = [
    "P_REF_W",
    "P_REF_PA",
    "transferred_energy",
    "impact_velocity",
    "impact_impedance",
    "impact_power",
    "attenuation",
    "acoustic_power",
    "sound_power_level",
    "spl_at_distance",
    "combine_levels",
    "mean_square_pressure",
    "spl_from_mean_square",
    "sound_power",
    "predicted_signal",
]

P_REF_W = 1e-12  # W, reference sound power (seed 004 eq 15)
P_REF_PA = 20e-6  # Pa, reference sound pressure


def transferred_energy(force1, force2, h1, h2, *, squeezed_only: bool = True):
    """Energy transferred through the film per grid element (seed 004 eq 7).

    Parameters
    ----------
    force1, force2 : array_like
        Local film force ``p dA`` at the two time steps, N.
    h1, h2 : array_like
        Local film thickness at the two time steps, m.
    squeezed_only : bool
        Keep only the positive part (film squeezed; the paper's "Energy");
        False returns the signed work ``F_bar (h1 - h2)``.

    Returns
    -------
    ndarray
        Energy per element, J.
    """
    w = 0.5 * (np.asarray(force1, float) + np.asarray(force2, float)) * (np.asarray(h1, float) - np.asarray(h2, float))
    return np.maximum(w, 0.0) if squeezed_only else w


def impact_velocity(h1, h2, dt: float):
    """Approach (impact) velocity ``(h1 - h2)/dt`` of each element, m/s."""
    if not dt > 0:
        raise ModelInputError(f"time step dt = {dt!r} s: expected > 0")
    return (np.asarray(h1, float) - np.asarray(h2, float)) / dt


def impact_impedance(force, velocity):
    """Impact impedance ``Z = F / v_v`` (seed 004 eq 14), N s/m; NaN where
    the element does not approach (``v_v <= 0``) or carries no force."""
    force = np.asarray(force, float)
    velocity = np.asarray(velocity, float)
    ok = (velocity > 0) & (force > 0)
    out = np.full(np.broadcast(force, velocity).shape, np.nan)
    np.divide(force, velocity, out=out, where=ok)
    return out


def impact_power(energy, dt: float):
    """Impact power ``P_v = W / dt`` (seed 004 section 5, eq 10), W."""
    if not dt > 0:
        raise ModelInputError(f"time step dt = {dt!r} s: expected > 0")
    return np.asarray(energy, float) / dt


def _structure_ratio(structure) -> float:
    s = structure
    for name in ("liner_density", "liner_thickness", "block_density", "block_thickness"):
        if not getattr(s, name) > 0:
            raise ModelInputError(f"structure.{name} = {getattr(s, name)!r}: expected > 0 for eqs 12-13 of seed 004")
    return (
        s.radiation_efficiency
        * s.air_density
        * s.air_sound_speed
        * (s.liner_density * s.liner_thickness / (s.block_density * s.block_thickness))
    )


def attenuation(impedance, area, structure):
    """Structural attenuation ``eta_a/v`` per element (seed 004 eq 13).

    Parameters
    ----------
    impedance : array_like
        ``Z`` of each element (eq 14), N s/m.
    area : array_like
        Element area ``A_v`` on the liner, m^2.
    structure : model.spec.Structure
        ``radiation_efficiency`` (sigma), ``air_density``, ``air_sound_speed``,
        liner/block densities and thicknesses.
    """
    return _structure_ratio(structure) * np.asarray(area, float) / np.asarray(impedance, float)


def acoustic_power(velocity, area, structure, *, impact_power=None):
    """Radiated acoustic power per element, ``P_a = eta_a/v P_v`` (seed 004
    eqs 8-13), W: ``sigma rho_a c_a (rho_v h_v)/(rho_r h_r) A_v v_v^2`` for
    approaching elements (``v_v > 0``), 0 elsewhere.

    With ``impact_power`` (each element's ``P_v``, W) the attenuation is
    capped at 1: an element cannot radiate more than the film delivers to
    it.  Eq 13 alone exceeds 1 where the impedance ``Z = F/v_v`` falls below
    ``sigma rho_a c_a (rho_v h_v)/(rho_r h_r) A_v`` (a few mN s/m for a
    millimetre-sized element): nearly unloaded elements at the edge of the
    pressurised film, whose radiation eq 13 makes independent of their
    vanishing force.
    """
    v = np.asarray(velocity, float)
    pa = _structure_ratio(structure) * np.asarray(area, float) * np.where(v > 0, v * v, 0.0)
    if impact_power is None:
        return pa
    return np.minimum(pa, np.maximum(np.asarray(impact_power, float), 0.0))  # eq 8 with eta_a/v <= 1


def sound_power_level(power):
    """Sound power level ``Lw = 10 log10(P / 1e-12 W)`` (seed 004 eq 15), dB;
    NaN where no power is radiated (the gaps of the paper's Fig 12)."""
    pw = np.asarray(power, float)
    out = np.full(pw.shape, np.nan)
    np.log10(pw / P_REF_W, out=out, where=pw > 0)
    out = np.where(pw > 0, 10.0 * out, np.nan)
    return out[()] if out.ndim == 0 else out


def spl_at_distance(lw, distance: float, field_factor: float = 2.0):
    """SPL at ``distance`` from a source of level ``lw`` (seed 004 eq 16):
    ``Lw + 10 log10(s0 / (4 pi R_b^2))``; ``s0 = 1`` free field, 2
    hemispherical (the paper's choice)."""
    if not (distance > 0 and field_factor > 0):
        raise ModelInputError(f"distance {distance!r} m and field factor {field_factor!r}: expected both > 0")
    return np.asarray(lw, float) + 10.0 * np.log10(field_factor / (4.0 * np.pi * distance**2))


def combine_levels(*levels, axis=None):
    """Energetic sum ``10 log10(sum 10^(L/10))`` of levels in dB (seed 004
    eq 17); NaN entries (no sound) are skipped, all-NaN gives NaN."""
    stacked = np.stack([np.asarray(x, float) for x in levels]) if len(levels) > 1 else np.asarray(levels[0], float)
    lin = np.where(np.isfinite(stacked), 10.0 ** (np.nan_to_num(stacked, nan=-np.inf) / 10.0), 0.0)
    ax = 0 if (len(levels) > 1 and axis is None) else axis
    total = lin.sum(axis=ax)
    return np.where(total > 0, 10.0 * np.log10(np.where(total > 0, total, 1.0)), np.nan)


def mean_square_pressure(spl_db):
    """Mean-square sound pressure ``p_ref^2 10^(SPL/10)``, Pa^2 (0 for NaN)."""
    s = np.asarray(spl_db, float)
    return np.where(np.isfinite(s), P_REF_PA**2 * 10.0 ** (np.nan_to_num(s, nan=0.0) / 10.0), 0.0)


def spl_from_mean_square(mean_square):
    """SPL ``10 log10(p^2 / p_ref^2)``, dB re 20 uPa, of a mean-square
    pressure in Pa^2 (NaN where it is 0): the inverse of :func:`mean_square_pressure`."""
    ms = np.asarray(mean_square, float)
    out = np.full(ms.shape, np.nan)
    np.log10(ms / P_REF_PA**2, out=out, where=ms > 0)
    out = np.where(ms > 0, 10.0 * out, np.nan)
    return out[()] if out.ndim == 0 else out


def sound_power(lw_db):
    """Sound power ``P_ref 10^(Lw/10)``, W (0 for NaN, no sound): the
    inverse of :func:`sound_power_level` (seed 004 eq 15)."""
    lw = np.asarray(lw_db, float)
    return np.where(np.isfinite(lw), P_REF_W * 10.0 ** (np.nan_to_num(lw, nan=0.0) / 10.0), 0.0)


def _unit_energy_response(fs: float, modes_hz, damping: float, duration: float) -> np.ndarray:
    t = np.arange(int(round(duration * fs))) / fs
    g = np.zeros_like(t)
    for f in modes_hz:
        wn = 2.0 * np.pi * f
        g += np.exp(-damping * wn * t) * np.sin(wn * np.sqrt(1.0 - damping**2) * t)
    energy = np.sum(g * g) / fs
    return g / np.sqrt(energy)


def predicted_signal(
    mean_square,
    fs: float,
    *,
    modes_hz=(700.0, 1300.0, 2100.0, 3000.0),
    damping: float = 0.08,
    seed: int = 0,
) -> np.ndarray:
    """Microphone pressure signal with a predicted mean-square envelope.

    An impulse train, one impulse per sample of amplitude
    ``sqrt(p_ms dt)`` and random sign (radiation of random phase), convolved
    with a unit-energy response of damped modes: its short-time mean square
    follows ``mean_square`` (energies of incoherent impulses add), so that the
    filtered level and the CWT of the signal can be set beside measurements.

    Parameters
    ----------
    mean_square : array_like
        Predicted mean-square pressure at the microphone (Pa^2), uniformly
        sampled at ``fs``.
    fs : float
        Sample rate, Hz.
    modes_hz, damping : assumed structural response
        Frequencies (Hz) and damping ratio of the block/air response; the
        default spreads four modes over the 450-3500 Hz analysis band
        (assumed: seed 004 gives no modal data).
    seed : int
        Seed of the random signs (the signal is reproducible).

    Returns
    -------
    ndarray
        Sound pressure, Pa, same length as ``mean_square``.
    """
    ms = np.asarray(mean_square, float)
    if ms.ndim != 1:
        raise ModelInputError(f"mean_square has shape {ms.shape}: expected a 1-D history")
    if not fs > 0:
        raise ModelInputError(f"sample rate fs = {fs!r} Hz: expected > 0")
    if np.any(ms < 0) or not np.all(np.isfinite(ms)):
        raise ModelInputError("mean_square must be finite and >= 0 (Pa^2)")
    if not (0 < damping < 1):
        raise ModelInputError(f"damping = {damping!r}: expected a ratio in (0, 1)")
    if any(not (0 < f < fs / 2) for f in modes_hz):
        raise ModelInputError(f"modes {modes_hz!r} Hz: expected frequencies between 0 and fs/2 = {fs / 2:g} Hz")
    from scipy.signal import fftconvolve

    rng = np.random.default_rng(seed)
    impulses = rng.choice((-1.0, 1.0), size=ms.size) * np.sqrt(ms / fs)
    g = _unit_energy_response(fs, modes_hz, damping, duration=8.0 / (damping * 2 * np.pi * min(modes_hz)))
    return fftconvolve(impulses, g)[: ms.size]
