"""Quasi-static side force: independent checks (virtual work, closed form)
and the CRF450R verification case of seed 004 section 8.1 / Fig 8."""

import numpy as np
import pytest

from model.cylinder_pressure import synthetic_pressure
from model.kinematics import slider_crank
from model.quasistatic import gas_force, quasi_static
from model.slap_events import sign_changes
from model.spec import apply_overrides, load_engine


@pytest.fixture(scope="module")
def honda():
    return load_engine("honda-crf450r")


def test_rod_force_satisfies_virtual_work_with_offsets(honda):
    """Without inertia the crank torque C r sin(theta + phi) equals F_G dx/dtheta
    (power balance), an independent check of the rod-force geometry."""
    spec = apply_overrides(
        honda,
        {"geometry.pin_offset": 1.5e-3, "geometry.crank_offset": -0.7e-3, "piston.mass": 1e-9, "piston.pin_mass": 1e-9},
    )
    th = np.linspace(0, 720, 2881)
    p = 1e5 + 40e5 * np.exp(-(((th - 10) / 30) ** 2))
    kin = slider_crank(spec.geometry, th, 3000.0)
    qs = quasi_static(spec, kin, p)
    r = spec.geometry.crank_radius
    torque = qs.rod_force * r * np.sin(np.deg2rad(th) + kin.phi)
    x1 = kin.v / (3000.0 * 2 * np.pi / 60)
    np.testing.assert_allclose(torque, qs.gas_force * x1, atol=1e-6 * np.abs(torque).max())


def test_side_force_closed_form_without_offsets(honda):
    th = np.linspace(0, 720, 1441)
    q = np.deg2rad(th)
    n = 3500.0
    p = 1e5 + 30e5 * np.exp(-(((th - 720 * (th > 360) - 12) / 25) ** 2))
    kin = slider_crank(honda.geometry, th, n)
    qs = quasi_static(honda, kin, p)
    lam = honda.geometry.crank_radius / honda.geometry.conrod_length
    w = n * 2 * np.pi / 60
    m = honda.piston.reciprocating_mass
    a = (
        honda.geometry.crank_radius
        * w**2
        * (np.cos(q) + (lam * np.cos(2 * q) + lam**3 * np.sin(q) ** 4) / (1 - lam**2 * np.sin(q) ** 2) ** 1.5)
    )
    tan_phi = lam * np.sin(q) / np.sqrt(1 - lam**2 * np.sin(q) ** 2)
    fg = (p - honda.operating.crankcase_pressure) * np.pi * honda.geometry.bore**2 / 4
    np.testing.assert_allclose(qs.side_force, (fg - m * a) * tan_phi, atol=1e-9 * np.abs(qs.side_force).max())
    np.testing.assert_allclose(gas_force(p, honda.geometry, honda.operating.crankcase_pressure), fg)


def test_tilt_moment_and_friction(honda):
    spec = apply_overrides(honda, {"piston.gas_force_offset": 0.8e-3, "piston.cog_offset": -0.3e-3})
    th = np.linspace(0, 720, 721)
    p = np.full_like(th, 30e5)
    kin = slider_crank(spec.geometry, th, 3000.0)
    qs = quasi_static(spec, kin, p)
    np.testing.assert_allclose(qs.tilt_moment, qs.gas_force * 0.8e-3 + spec.piston.mass * kin.a * 0.3e-3)
    qf = quasi_static(spec, kin, p, friction_n=50.0)
    np.testing.assert_allclose(qf.side_force - qs.side_force, 50.0 * np.tan(kin.phi), atol=1e-9)


def _crf450r_qs(honda, rpm, peak):
    tr = synthetic_pressure(honda, rpm, peak_pressure=peak, step_deg=0.25)
    th = np.arange(-30, 720, 0.25)  # a pre-roll to see the reversal at firing TDC
    kin = slider_crank(honda.geometry, th, rpm)
    return th, quasi_static(honda, kin, tr.at(th))


def test_crf450r_3500rpm_shape_range_and_six_reversals(honda):
    """Seed 004 Fig 8 (3500 rpm, 40 Nm): a TS peak of kN in the power stroke,
    a smaller ATS lobe at the end of compression, six zero crossings per cycle.
    Assumption: synthetic pressure with a 60 bar peak (spec operating.peak_pressure)."""
    th, qs = _crf450r_qs(honda, 3500.0, 60e5)
    f = qs.side_force
    cyc = th >= 0
    i_ts = np.argmax(np.where(cyc, f, -np.inf))
    i_ats = np.argmin(np.where(cyc, f, np.inf))
    assert 3e3 < f[i_ts] < 7e3 and 10 < th[i_ts] < 40  # TS peak early in the power stroke
    assert 0.4e3 < -f[i_ats] < 2.5e3 and 640 < th[i_ats] < 720  # ATS lobe before firing TDC
    pos, sgn = sign_changes(f, hysteresis=0.005 * np.abs(f).max())
    ang = np.interp(pos, np.arange(th.size), th)
    keep = ang >= -1e-9
    ang, sgn = ang[keep], sgn[keep]
    assert ang.size == 6
    # rod-angle reversals at the dead centres; inertia = gas force in the gas-exchange strokes
    np.testing.assert_allclose(ang[[0, 1, 3, 5]], [0, 180, 360, 540], atol=0.01)
    assert 270 < ang[2] < 300 and 420 < ang[4] < 450
    np.testing.assert_array_equal(sgn, [1, -1, 1, -1, 1, -1])  # TS, ATS, TS, ATS, TS, ATS
    for k in (2, 4):
        j = int(round(np.interp(ang[k], th, np.arange(th.size))))
        assert abs(qs.rod_force[j]) < 0.02 * np.abs(qs.rod_force).max()


def test_crf450r_4250rpm_keeps_six_reversals_with_more_inertia(honda):
    th, qs3500 = _crf450r_qs(honda, 3500.0, 60e5)
    _, qs4250 = _crf450r_qs(honda, 4250.0, 60e5)
    pos, _ = sign_changes(qs4250.side_force, hysteresis=0.005 * np.abs(qs4250.side_force).max())
    ang = np.interp(pos, np.arange(th.size), th)
    assert (ang >= -1e-9).sum() == 6
    # higher speed: the inertia-driven ATS lobe in the exhaust stroke grows as n^2
    ex = (th > 200) & (th < 270)
    ratio = qs4250.side_force[ex].min() / qs3500.side_force[ex].min()
    assert ratio == pytest.approx((4250 / 3500) ** 2, rel=0.05)
