"""Quasi-static (kinematic) piston side force.

Axial equilibrium of piston, pin and the rod share lumped at the pin (mass
m, x positive towards the crank), with the rod compression C along the rod:

    F_G - C cos(phi) + F_f = m a      =>  C = (F_G - m a + F_f) / cos(phi)

and the lateral force the piston exerts on the liner (positive towards TS,
:mod:`model.spec`) is the rod's lateral push ``C sin(phi)``:

    F_t = (F_G - m a + F_f) tan(phi)                         (seed 004 eq 1)

which is seed 004 eq 1 with its d'Alembert inertia sign written out, and
seeds 001/002 eq 2 with the slider-crank rod angle in place of their garbled
lambda (DESIGN errata).  The tilting moment about the pin from the gas-force
line offset and the COG offset is ``M_s = F_G d_p - m_pis a d_COG``
(seed 004 eq 2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from model.kinematics import Kinematics
from model.spec import EngineSpec, Geometry

__all__ = ["QuasiStatic", "gas_force", "quasi_static"]


@dataclass(frozen=True)
class QuasiStatic:
    """Forces of the quasi-static analysis, arrays of the crank-angle shape.

    gas_force : N, (p - p_crankcase) times the bore area, + towards the crank
    inertia_force : N, -m a of the reciprocating mass (d'Alembert), + towards the crank
    rod_force : N, + compression
    side_force : N, on the liner, + towards TS
    tilt_moment : N m about the pin, + tilting the skirt top towards TS
    """

    gas_force: np.ndarray
    inertia_force: np.ndarray
    rod_force: np.ndarray
    side_force: np.ndarray
    tilt_moment: np.ndarray


def gas_force(pressure_pa, geometry: Geometry, crankcase_pressure: float = 101325.0) -> np.ndarray:
    """Gas force on the crown, N: ``(p - p_cc) pi B^2 / 4`` (seed 000 eq 4.21)."""
    return (np.asarray(pressure_pa, dtype=float) - crankcase_pressure) * geometry.bore_area


def quasi_static(spec: EngineSpec, kin: Kinematics, pressure_pa, *, friction_n=0.0) -> QuasiStatic:
    """Side force, rod force and tilting moment from pressure and kinematics.

    Parameters
    ----------
    spec : EngineSpec
    kin : Kinematics
        From :func:`model.kinematics.slider_crank` at the pressure's angles.
    pressure_pa : array_like
        Absolute cylinder pressure, Pa.
    friction_n : float or array_like
        Axial friction force on the piston, N, + towards the crank (seed 004
        eq 1's F_f; 0 by default as in seed 004 section 2).

    Returns
    -------
    QuasiStatic
    """
    pis = spec.piston
    fg = gas_force(pressure_pa, spec.geometry, spec.operating.crankcase_pressure)
    fi = -pis.reciprocating_mass * kin.a
    axial = fg + fi + np.asarray(friction_n, dtype=float)
    rod = axial / np.cos(kin.phi)
    side = axial * np.tan(kin.phi)  # seed 004 eq 1
    moment = fg * pis.gas_force_offset - pis.mass * kin.a * pis.cog_offset  # seed 004 eq 2, M_s
    return QuasiStatic(gas_force=fg, inertia_force=fi, rod_force=rod, side_force=side, tilt_moment=moment)
