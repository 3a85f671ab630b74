"""Slider-crank kinematics against numerical differentiation and seed 003."""

import numpy as np
import pytest

from model.errors import ModelInputError
from model.kinematics import angular_acceleration, crank_time, rpm_to_rad_s, slider_crank
from model.spec import Geometry

GEOMS = [
    Geometry(bore=0.096, stroke=0.0621, conrod_length=0.1087, compression_ratio=12.0),
    Geometry(
        bore=0.086, stroke=0.086, conrod_length=0.1435, compression_ratio=10.0, pin_offset=1.2e-3, crank_offset=-0.5e-3
    ),
]


@pytest.mark.parametrize("geom", GEOMS)
def test_derivatives_match_numerical_differentiation_with_crank_acceleration(geom):
    # theta(t) = theta0 + w0 t + alpha t^2 / 2: speed and acceleration vary in time
    w0, alpha = rpm_to_rad_s(3000.0), 4.0e3
    t = np.linspace(0.0, 0.04, 4001)
    h = 1e-6

    def theta_deg(tt):
        return np.rad2deg(0.3 + w0 * tt + 0.5 * alpha * tt**2)

    def omega_rpm(tt):
        return (w0 + alpha * tt) * 60.0 / (2 * np.pi)

    k = slider_crank(geom, theta_deg(t), omega_rpm(t), alpha)
    xp = slider_crank(geom, theta_deg(t + h), 1.0).x
    xm = slider_crank(geom, theta_deg(t - h), 1.0).x
    x0 = slider_crank(geom, theta_deg(t), 1.0).x
    v_num = (xp - xm) / (2 * h)
    a_num = (xp - 2 * x0 + xm) / h**2
    vscale, ascale = np.abs(k.v).max(), np.abs(k.a).max()
    assert np.max(np.abs(k.v - v_num)) < 1e-7 * vscale
    assert np.max(np.abs(k.a - a_num)) < 2e-4 * ascale
    pp = slider_crank(geom, theta_deg(t + h), 1.0).phi
    pm = slider_crank(geom, theta_deg(t - h), 1.0).phi
    p0 = k.phi
    assert np.max(np.abs(k.phi_dot - (pp - pm) / (2 * h))) < 1e-7 * np.abs(k.phi_dot).max()
    assert np.max(np.abs(k.phi_ddot - (pp - 2 * p0 + pm) / h**2)) < 2e-4 * np.abs(k.phi_ddot).max()


def test_acceleration_equals_seed_003_closed_form_without_offsets():
    g = GEOMS[0]
    q = np.deg2rad(np.linspace(0, 720, 1441))
    w, alpha = rpm_to_rad_s(2000.0), -850.0
    lam, rc = g.crank_radius / g.conrod_length, g.crank_radius
    root = np.sqrt(1 - lam**2 * np.sin(q) ** 2)
    # seed 003: d2S/dt2 with S the height of the piston (our x is measured downwards)
    s_dd = -rc * (
        alpha * (np.sin(q) + lam / 2 * np.sin(2 * q) / root)
        + w**2 * (np.cos(q) + (lam * np.cos(2 * q) + lam**3 * np.sin(q) ** 4) / root**3)
    )
    k = slider_crank(g, np.rad2deg(q), 2000.0, alpha)
    np.testing.assert_allclose(k.a, -s_dd, rtol=0, atol=1e-9 * np.abs(s_dd).max())


@pytest.mark.parametrize("geom", GEOMS)
def test_positions_stroke_and_rod_angle(geom):
    r, l, e = geom.crank_radius, geom.conrod_length, geom.offset
    th = np.linspace(-180, 540, 72001)
    k = slider_crank(geom, th, 1000.0)
    assert k.x.min() >= -1e-15
    top = np.sqrt((l + r) ** 2 - e**2)
    bottom = np.sqrt((l - r) ** 2 - e**2)
    assert k.x.max() - k.x.min() == pytest.approx(top - bottom, rel=1e-8)
    # top position lies arcsin(e / (l + r)) before theta = 0
    i = np.argmin(k.x[(th > -90) & (th < 90)])
    th_top = th[(th > -90) & (th < 90)][i]
    assert th_top == pytest.approx(-np.rad2deg(np.arcsin(e / (l + r))), abs=0.02)
    np.testing.assert_allclose(np.sin(k.phi), (r * np.sin(np.deg2rad(th)) + e) / l, atol=1e-15)
    # sign convention: rod leans to push the piston towards TS in the power stroke
    assert np.all(k.phi[(th > 5) & (th < 175)] > 0)


def test_crank_time_and_angular_acceleration():
    th = np.linspace(0, 720, 1441)
    np.testing.assert_allclose(crank_time(th, 3000.0), th / (6 * 3000.0), rtol=1e-12)
    # omega^2 = w0^2 + 2 alpha theta gives a constant alpha = omega d omega / d theta
    w0, alpha = rpm_to_rad_s(3000.0), 2000.0
    w = np.sqrt(w0**2 + 2 * alpha * np.deg2rad(th))
    acc = angular_acceleration(th, w * 60 / (2 * np.pi))
    np.testing.assert_allclose(acc[1:-1], alpha, rtol=1e-5)
    assert np.all(angular_acceleration(th, 3000.0) == 0)
    with pytest.raises(ModelInputError):
        crank_time(th, -1.0)


def test_impossible_geometry_is_refused():
    g = Geometry(bore=0.09, stroke=0.2, conrod_length=0.09, compression_ratio=10)
    with pytest.raises(ModelInputError):
        slider_crank(g, [0.0], 1000.0)
