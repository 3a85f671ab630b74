"""Lubricant rheology: Roelands viscosity and Dowson-Higginson density.

Pressures are gauge pressures in Pa (0 = ambient), temperatures in K,
viscosities in Pa s, densities in kg/m^3.

Roelands (seed 004 eq 5; the printed form is garbled, DESIGN.md errata
gives the standard one)::

    eta = eta0 exp{(ln eta0 + 9.67) [-1 + (1 + 5.1e-9 p)^Z ((T - 138)/(T0 - 138))^-S0]}

with eta0 the viscosity at ``T0`` and ambient pressure; the constant 9.67
is -ln(6.31e-5 Pa s), so ``eta0`` must be in Pa s.  At ``p = 0`` this
reduces to the temperature law alone; writing ``eta_T`` for that value,

    eta(p, T) = eta_T exp{k [(1 + 5.1e-9 p)^Z - 1]},
    k = (ln eta0 + 9.67) ((T - 138)/(T0 - 138))^-S0,

which is the form the Reynolds kernels evaluate (:class:`Rheology`).

Dowson-Higginson (seed 004 eq 4)::

    rho = rho0 (1 + 0.6e-9 p / (1 + 1.7e-9 p))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from model.errors import ModelInputError
from model.spec import Lubricant

__all__ = [
    "ROELANDS_P0",
    "roelands_viscosity",
    "pressure_viscosity_coefficient",
    "dowson_higginson_density",
    "Rheology",
    "rheology",
]

#: Roelands pressure constant 1/5.1e-9 = 1.96e8 Pa (standard form; the paper
#: prints 1.98e8, DESIGN.md errata).
ROELANDS_P0 = 1.0 / 5.1e-9
_ROELANDS_C = 9.67  # -ln(6.31e-5 Pa s), Roelands' universal viscosity
_ROELANDS_T = 138.0  # K, Roelands' temperature pole
_DH_A = 0.6e-9  # 1/Pa, seed 004 eq 4
_DH_B = 1.7e-9  # 1/Pa, seed 004 eq 4


def _check(lub: Lubricant, temperature: float) -> None:
    if not (lub.eta0 > 0.0):
        raise ModelInputError(f"lubricant.eta0 = {lub.eta0!r} Pa s: expected a viscosity > 0")
    if not (lub.rho0 > 0.0):
        raise ModelInputError(f"lubricant.rho0 = {lub.rho0!r} kg/m^3: expected a density > 0")
    for name, t in (("temperature", temperature), ("lubricant.t0", lub.t0)):
        if not (np.all(np.asarray(t) > _ROELANDS_T)):
            raise ModelInputError(
                f"{name} = {t!r} K: Roelands' law needs temperatures above {_ROELANDS_T} K (give kelvin, not degC)"
            )


def _temperature_factor(temperature, lub: Lubricant):
    return ((np.asarray(temperature, dtype=float) - _ROELANDS_T) / (lub.t0 - _ROELANDS_T)) ** (-lub.roelands_s0)


def roelands_viscosity(p, temperature, lub: Lubricant):
    """Dynamic viscosity by Roelands' law (seed 004 eq 5, standard form).

    Parameters
    ----------
    p : float or ndarray
        Gauge pressure, Pa (> -1.96e8).
    temperature : float or ndarray
        Lubricant temperature, K (> 138 K).
    lub : Lubricant
        ``eta0`` (Pa s at ``t0`` and ambient pressure), ``roelands_z``,
        ``roelands_s0``, ``t0``.

    Returns
    -------
    float or ndarray
        Viscosity in Pa s, broadcast over ``p`` and ``temperature``.
    """
    _check(lub, temperature)
    p = np.asarray(p, dtype=float)
    if np.any(p <= -ROELANDS_P0):
        raise ModelInputError(f"pressure {p.min()!r} Pa: Roelands' law needs p > {-ROELANDS_P0:.3g} Pa")
    tfac = _temperature_factor(temperature, lub)
    ln_eta0 = np.log(lub.eta0)
    # seed 004 eq 5 (standard form, DESIGN.md errata)
    out = lub.eta0 * np.exp((ln_eta0 + _ROELANDS_C) * (-1.0 + (1.0 + p / ROELANDS_P0) ** lub.roelands_z * tfac))
    return out[()] if out.ndim == 0 else out


def pressure_viscosity_coefficient(temperature, lub: Lubricant):
    """Initial pressure-viscosity coefficient d ln(eta)/dp at p = 0, 1/Pa.

    ``alpha = (ln eta0 + 9.67) Z ((T-138)/(T0-138))^-S0 / 1.96e8``; for
    mineral oils it is of order 1e-8 1/Pa.
    """
    _check(lub, temperature)
    out = (np.log(lub.eta0) + _ROELANDS_C) * lub.roelands_z * _temperature_factor(temperature, lub) / ROELANDS_P0
    return out[()] if np.ndim(out) == 0 else out


def dowson_higginson_density(p, lub: Lubricant):
    """Lubricant density by Dowson and Higginson (seed 004 eq 4).

    Parameters
    ----------
    p : float or ndarray
        Gauge pressure, Pa (> -1/1.7e-9 Pa).
    lub : Lubricant
        ``rho0``, the density at ambient pressure.

    Returns
    -------
    float or ndarray
        Density in kg/m^3.
    """
    if not (lub.rho0 > 0.0):
        raise ModelInputError(f"lubricant.rho0 = {lub.rho0!r} kg/m^3: expected a density > 0")
    p = np.asarray(p, dtype=float)
    if np.any(1.0 + _DH_B * p <= 0.0):
        raise ModelInputError(f"pressure {p.min()!r} Pa: Dowson-Higginson needs p > {-1.0 / _DH_B:.3g} Pa")
    out = lub.rho0 * (1.0 + _DH_A * p / (1.0 + _DH_B * p))  # seed 004 eq 4
    return out[()] if out.ndim == 0 else out


@dataclass(frozen=True)
class Rheology:
    """Lubricant laws reduced to the constants the Reynolds kernels use.

    ``eta(p) = eta_t exp(k ((1 + p / p_r)^z - 1))`` and
    ``rho(p) = rho0 (1 + a p / (1 + b p))``.  ``k = 0`` is an iso-viscous
    and ``a = 0`` an incompressible lubricant.
    """

    eta_t: float
    k: float
    z: float
    rho0: float
    a: float = _DH_A
    b: float = _DH_B
    p_r: float = ROELANDS_P0

    @classmethod
    def constant(cls, eta: float, rho: float = 1.0) -> Rheology:
        """Iso-viscous, incompressible lubricant (for closed-form checks)."""
        if not (eta > 0.0 and rho > 0.0):
            raise ModelInputError(f"viscosity {eta!r} Pa s and density {rho!r} kg/m^3 must be > 0")
        return cls(eta_t=float(eta), k=0.0, z=1.0, rho0=float(rho), a=0.0, b=0.0)

    def viscosity(self, p):
        """Viscosity at gauge pressure ``p`` (Pa s); same law as the kernels."""
        return _eta(np.asarray(p, dtype=float), self.eta_t, self.k, self.z, self.p_r)

    def density(self, p):
        """Density at gauge pressure ``p`` (kg/m^3); same law as the kernels."""
        return _rho(np.asarray(p, dtype=float), self.rho0, self.a, self.b)

    def density_excess(self, p):
        """``rho(p) - rho0`` (kg/m^3) without the cancellation of the difference."""
        p = np.asarray(p, dtype=float)
        return self.rho0 * self.a * p / (1.0 + self.b * p)

    def as_tuple(self) -> tuple[float, float, float, float, float, float, float]:
        return (self.eta_t, self.k, self.z, self.p_r, self.rho0, self.a, self.b)


def rheology(lub: Lubricant, temperature: float, *, piezoviscous: bool = True, compressible: bool = True) -> Rheology:
    """Reduce a :class:`~model.spec.Lubricant` at a film temperature to a
    :class:`Rheology` (Roelands and Dowson-Higginson, or either switched off).
    """
    _check(lub, temperature)
    eta_t = float(roelands_viscosity(0.0, temperature, lub))
    k = float((np.log(lub.eta0) + _ROELANDS_C) * _temperature_factor(temperature, lub)) if piezoviscous else 0.0
    return Rheology(
        eta_t=eta_t,
        k=k,
        z=float(lub.roelands_z) if piezoviscous else 1.0,
        rho0=float(lub.rho0),
        a=_DH_A if compressible else 0.0,
        b=_DH_B if compressible else 0.0,
    )


@njit(cache=True)
def _eta(p, eta_t, k, z, p_r):
    """Reduced Roelands law (module docstring); scalars or arrays."""
    return eta_t * np.exp(k * ((1.0 + p / p_r) ** z - 1.0))


@njit(cache=True)
def _rho(p, rho0, a, b):
    """Dowson-Higginson (seed 004 eq 4); scalars or arrays."""
    return rho0 * (1.0 + a * p / (1.0 + b * p))


@njit(cache=True)
def _drho_dp(p, rho0, a, b):
    """d rho / d p of Dowson-Higginson."""
    d = 1.0 + b * p
    return rho0 * a / (d * d)
