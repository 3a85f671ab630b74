"""Lubricant laws against their formulas written independently."""

from __future__ import annotations

import numpy as np
import pytest

from model.errors import ModelInputError
from model.lubricant import (
    dowson_higginson_density,
    pressure_viscosity_coefficient,
    rheology,
    roelands_viscosity,
)
from model.spec import Lubricant

LUB = Lubricant(eta0=0.0105, rho0=852.0, roelands_z=0.62, roelands_s0=1.15, t0=373.15)


def roelands_centipoise_form(p, t, lub):
    """Roelands' original statement (his thesis): log10(eta/cP) + 1.200 =
    (log10(eta0/cP) + 1.200) ((T-138)/(T0-138))^-S0 (1 + p/1.96e8 Pa)^Z
    (1.96e8 written as 1/5.1e-9, as in DESIGN.md)."""
    g0 = np.log10(lub.eta0 * 1e3) + 1.200
    log_eta = g0 * ((t - 138.0) / (lub.t0 - 138.0)) ** (-lub.roelands_s0) * (1.0 + 5.1e-9 * p) ** lub.roelands_z - 1.200
    return 10.0**log_eta * 1e-3


@pytest.mark.parametrize("t", [323.15, 353.15, 373.15, 393.15])
def test_roelands_matches_centipoise_statement(t):
    p = np.array([0.0, 1e6, 1e7, 5e7, 2e8, 4e8])
    got = roelands_viscosity(p, t, LUB)
    # 9.67 = -ln(6.31e-5 Pa s) and 1.200 = -log10(0.0631 cP) agree to 1e-4
    np.testing.assert_allclose(got, roelands_centipoise_form(p, t, LUB), rtol=2e-3)


def test_roelands_reference_point_and_monotone():
    assert roelands_viscosity(0.0, LUB.t0, LUB) == pytest.approx(LUB.eta0, rel=1e-14)
    p = np.linspace(0, 3e8, 50)
    eta = roelands_viscosity(p, 363.15, LUB)
    assert np.all(np.diff(eta) > 0)  # thickens with pressure
    t = np.linspace(300, 420, 30)
    assert np.all(np.diff(roelands_viscosity(0.0, t, LUB)) < 0)  # thins with temperature


def test_pressure_viscosity_coefficient_is_initial_slope():
    t = 358.0
    dp = 1e3
    slope = (np.log(roelands_viscosity(dp, t, LUB)) - np.log(roelands_viscosity(-dp, t, LUB))) / (2 * dp)
    assert pressure_viscosity_coefficient(t, LUB) == pytest.approx(slope, rel=1e-6)
    # mineral-oil order of magnitude (1-2e-8 1/Pa)
    assert 0.8e-8 < pressure_viscosity_coefficient(LUB.t0, LUB) < 3e-8


def test_dowson_higginson_values():
    assert dowson_higginson_density(0.0, LUB) == pytest.approx(852.0)
    # 1 GPa: 1 + 0.6/2.7
    assert dowson_higginson_density(1e9, LUB) == pytest.approx(852.0 * (1 + 0.6 / 2.7), rel=1e-14)
    # asymptote rho0 (1 + 0.6/1.7) = 1.3529 rho0
    assert dowson_higginson_density(1e14, LUB) == pytest.approx(852.0 * (1 + 0.6 / 1.7), rel=1e-4)
    p = np.linspace(0, 1e9, 21)
    np.testing.assert_allclose(
        dowson_higginson_density(p, LUB), 852.0 * (1 + 0.6e-9 * p / (1 + 1.7e-9 * p)), rtol=1e-14
    )


@pytest.mark.parametrize("t", [330.0, 373.15, 400.0])
def test_reduced_rheology_equals_full_laws(t):
    r = rheology(LUB, t)
    p = np.array([0.0, 3e5, 2e7, 1.5e8])
    np.testing.assert_allclose(r.viscosity(p), roelands_viscosity(p, t, LUB), rtol=1e-12)
    np.testing.assert_allclose(r.density(p), dowson_higginson_density(p, LUB), rtol=1e-14)
    iso = rheology(LUB, t, piezoviscous=False, compressible=False)
    np.testing.assert_allclose(iso.viscosity(p), roelands_viscosity(0.0, t, LUB), rtol=1e-12)
    np.testing.assert_allclose(iso.density(p), LUB.rho0, rtol=0)


def test_bad_inputs_raise():
    with pytest.raises(ModelInputError, match="kelvin"):
        roelands_viscosity(0.0, 90.0, LUB)  # degC given by mistake
    with pytest.raises(ModelInputError, match="eta0"):
        roelands_viscosity(0.0, 350.0, Lubricant(eta0=-1.0, rho0=850, roelands_z=0.6, roelands_s0=1.1, t0=373.15))
    with pytest.raises(ModelInputError, match="Dowson-Higginson"):
        dowson_higginson_density(-1e9, LUB)
