"""Pressure: volume, IMEP against an ideal Otto cycle, pegging to known offsets,
gas force, the polytropic fit."""

import numpy as np
import pytest
from synth_engine import GEOMETRY, fired_pressure, slider_volume

from slapsig.crank import indicating as P
from slapsig.errors import SignalError

KW = P.geometry_kwargs(GEOMETRY)
TH = np.arange(0.0, 720.0, 0.5)
VC = GEOMETRY.clearance_volume
VB = VC + GEOMETRY.displacement


def otto(th, n=1.35, p1=1.0e5, ratio=3.0, p_exh=None):
    """Ideal Otto cycle: polytropic compression 540-720 from p1 at BDC, heat at
    constant volume at TDC (p x ratio), polytropic expansion 0-180, then constant
    pressure p_exh (exhaust, 180-360) and p1 (intake, 360-540)."""
    th = np.mod(th, 720.0)
    v = slider_volume(th)
    p = np.full_like(th, p1)
    comp = th >= 540.0
    p[comp] = p1 * (VB / v[comp]) ** n
    p3 = ratio * p1 * (VB / VC) ** n
    exp_ = th <= 180.0
    p[exp_] = p3 * (VC / v[exp_]) ** n
    if p_exh is not None:
        p[(th > 180.0) & (th <= 360.0)] = p_exh
    return p


def otto_work(n=1.35, p1=1.0e5, ratio=3.0):
    p2 = p1 * (VB / VC) ** n
    p3 = ratio * p2
    p4 = p3 * (VC / VB) ** n
    w_comp = (p1 * VB - p2 * VC) / (n - 1.0)  # integral of p dV, 540 -> 720 (negative)
    w_exp = (p3 * VC - p4 * VB) / (n - 1.0)  # 0 -> 180
    return w_comp + w_exp


def test_volume_is_the_slider_crank():
    v = P.cylinder_volume(TH, **KW)
    np.testing.assert_allclose(v, slider_volume(TH), rtol=1e-12)
    assert v[0] == pytest.approx(VC) and P.cylinder_volume_for(GEOMETRY, 180.0) == pytest.approx(VB)
    assert GEOMETRY.displacement == pytest.approx(np.pi / 4 * 0.096**2 * 0.0621)


def test_imep_of_an_ideal_otto_cycle():
    target = otto_work() / GEOMETRY.displacement
    for step, tol in ((1.0, 3e-4), (0.5, 1e-4), (0.1, 5e-6)):
        th = np.arange(0.0, 720.0, step)
        res = P.imep(th, otto(th), **KW)
        assert float(res.net_pa) == pytest.approx(target, rel=tol)
        assert float(res.gross_pa) == pytest.approx(target, rel=tol)  # no pumping loop
        assert abs(float(res.pumping_pa)) < tol * target


def test_imep_pumping_loop_and_offset_invariance():
    # exhaust at 1.5 bar, intake at 1 bar: the pumping loop is (p_int - p_exh) Vd / Vd
    p = otto(TH, p_exh=1.5e5)
    res = P.imep(TH, p, **KW)
    assert float(res.pumping_pa) == pytest.approx(-0.5e5, rel=2e-3)
    shifted = P.imep(TH, p + 0.37e5, **KW)  # a pegging offset changes neither
    assert float(shifted.net_pa) == pytest.approx(float(res.net_pa), rel=1e-9)
    assert float(shifted.gross_pa) == pytest.approx(float(res.gross_pa), rel=1e-9)
    two = P.imep_for(GEOMETRY, TH, np.stack([p, 2 * p - 1e5]))
    assert two.net_pa.shape == (2,) and two.net_pa[1] == pytest.approx(2 * float(res.net_pa), rel=1e-9)


def test_cov():
    assert P.cov([1.0, 2.0, 3.0]) == pytest.approx(0.5)
    assert np.isnan(P.cov([1.0]))
    rng = np.random.default_rng(0)
    assert P.cov(10.0 + 0.3 * rng.standard_normal(20000)) == pytest.approx(0.03, rel=0.03)


def test_gas_force():
    f = P.gas_force(np.array([101325.0, 5e6]), bore=0.096)
    np.testing.assert_allclose(f, [0.0, (5e6 - 101325.0) * np.pi * 0.048**2])
    assert P.gas_force_for(GEOMETRY, 2e5, crankcase_pressure=1e5) == pytest.approx(1e5 * np.pi * 0.048**2)


def _cycles_with_offsets(offsets):
    p = fired_pressure(TH)
    return p, np.stack([p - o for o in offsets])  # what a piezo transducer reads


def test_peg_intake_recovers_offsets_per_cycle():
    offsets = np.array([0.4e5, -0.2e5, 1.1e5])
    true, measured = _cycles_with_offsets(offsets)
    ref = true[(TH >= 535) & (TH <= 545)].mean()  # the trace's own intake pressure
    peg = P.peg_intake(TH, measured, ref)
    np.testing.assert_allclose(peg.offset_pa, offsets, atol=1e-6)
    np.testing.assert_allclose(peg.pressure, np.broadcast_to(true, measured.shape), atol=1e-6)
    assert peg.method == "intake"


def test_peg_absolute_at_10_deg_after_bdc():
    offsets = np.array([0.3e5, 0.9e5])
    true, measured = _cycles_with_offsets(offsets)
    absolute = np.broadcast_to(true, measured.shape) + 50.0  # absolute transducer with a 50 Pa error
    peg = P.peg_absolute(TH, measured, absolute)
    np.testing.assert_allclose(peg.offset_pa, offsets + 50.0, atol=1e-6)


def test_peg_polytropic_with_known_and_fitted_exponent():
    offsets = np.array([0.25e5, -0.15e5])
    true, measured = _cycles_with_offsets(offsets)  # synthetic compression is polytropic with n = 1.33
    peg = P.peg_polytropic(TH, measured, n=1.33, **KW)
    np.testing.assert_allclose(peg.offset_pa, offsets, atol=1.0)
    two_point = P.peg_polytropic(TH, measured, n=1.33, window=(600.0, 650.0), **KW)
    np.testing.assert_allclose(two_point.offset_pa, offsets, atol=1.0)
    free = P.peg_polytropic_for(GEOMETRY, TH, measured, n=None)
    np.testing.assert_allclose(free.offset_pa, offsets, atol=5.0)
    wrong_n = P.peg_polytropic(TH, measured, n=1.30, **KW)  # a wrong exponent biases the offset
    assert np.all(np.abs(wrong_n.offset_pa - offsets) > 1e3)


def test_fit_polytropic_finds_tdc_shift_and_exponents():
    true_shift = 2.7
    p = fired_pressure(TH - true_shift) - 0.4e5
    fit = P.fit_polytropic(TH, p, **KW)
    assert float(fit.tdc_shift_deg) == pytest.approx(true_shift, abs=1e-3)
    np.testing.assert_allclose(fit.n, [1.33, 1.33], atol=1e-3)
    assert float(fit.offset_pa) == pytest.approx(0.4e5, abs=50.0)
    noisy = p + np.random.default_rng(2).normal(0, 3e3, p.size)
    fit = P.fit_polytropic_for(GEOMETRY, TH, noisy)
    # the curvature-based standard error is honest: within 4 of them
    assert abs(float(fit.tdc_shift_deg) - true_shift) < 4 * float(fit.tdc_shift_sd_deg)
    assert float(fit.tdc_shift_sd_deg) < 3.0  # one noisy cycle; cycles average down (test_angle)


def test_bad_inputs():
    with pytest.raises(SignalError, match="does not match"):
        P.imep(TH, np.ones(10), **KW)
    with pytest.raises(SignalError, match="compression ratio"):
        P.cylinder_volume(TH, bore=0.1, stroke=0.1, conrod_length=0.2, compression_ratio=1.0)
    with pytest.raises(SignalError, match="uniform"):
        P.imep(TH[:-10], otto(TH[:-10]), **KW)
    with pytest.raises(SignalError, match="window"):
        P.peg_intake(np.arange(0.0, 720.0, 90.0), np.ones(8), 1e5, ref_deg=500.0, window_deg=1.0)
    with pytest.raises(SignalError, match="absolute"):
        P.peg_absolute(TH, np.ones(TH.size), np.ones(5))
