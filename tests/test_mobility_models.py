"""Mobility models, units guard, conversions, rational fit and the seeds' asymptote method."""

import numpy as np
import pytest

from slapsig.errors import FitError, SignalError
from slapsig.mobility import FRF, MODELS, Frequency, asymptote_bias, asymptote_method, convert, rational_fit
from slapsig.mobility.models import ModalSDOF

W300 = 2 * np.pi * 300.0
TRUTH = {
    "sdof": dict(m=2.0, k=2.0e6, c=2 * 0.03 * np.sqrt(2.0 * 2.0e6)),
    "series": dict(M=5.0, K=W300**2 * 5.0, C=2 * 0.05 * np.sqrt(5.0 * W300**2 * 5.0)),
    "series-suspended": dict(
        M=5.0,
        K=W300**2 * 5.0,
        C=2 * 0.05 * W300 * 5.0,
        m_d=0.3,
        k_s=5.0 * (2 * np.pi * 20) ** 2,
        c_s=2 * 0.1 * 5.0 * 2 * np.pi * 20,
    ),
    "2dof": dict(m1=1.0, k1=1e6, c1=60.0, m2=0.5, k2=2e6, c2=40.0),
}
FREQ = Frequency.from_hz(np.geomspace(2, 3000, 600))


def test_frequency_guards_units():
    f = Frequency.from_rad_s([2 * np.pi * 50])
    assert f.hz[0] == pytest.approx(50.0)
    assert Frequency.from_hz([50.0]).rad_s[0] == pytest.approx(2 * np.pi * 50)
    with pytest.raises(SignalError, match="Hz or rad/s"):
        MODELS["sdof"].mobility(np.array([10.0, 20.0]), TRUTH["sdof"])
    # the explicit keyword works and agrees with the Frequency form
    a = MODELS["sdof"].mobility(freq_hz=[10.0, 20.0], params=TRUTH["sdof"])
    b = MODELS["sdof"].mobility(Frequency.from_hz([10.0, 20.0]), TRUTH["sdof"])
    np.testing.assert_array_equal(a, b)
    with pytest.raises(SignalError, match="Frequency"):
        FRF(np.arange(3.0), np.ones(3), "mobility")


def test_series_model_is_the_seeds_formula():
    # seed 001 eq 4: M(jw) = -jw((K - M w^2) + jCw) / (M w^2 (K + jCw))
    p = TRUTH["series"]
    w = FREQ.rad_s
    seeds = -1j * w * ((p["K"] - p["M"] * w**2) + 1j * p["C"] * w) / (p["M"] * w**2 * (p["K"] + 1j * p["C"] * w))
    np.testing.assert_allclose(MODELS["series"].mobility(FREQ, p), seeds, rtol=1e-12)


@pytest.mark.parametrize("name", list(MODELS))
def test_polynomials_match_physical_form(name):
    m = MODELS[name]
    p = m.pack(TRUTH[name])
    s = 1j * FREQ.rad_s + 3.0
    num, den = m.polynomials(p)
    np.testing.assert_allclose(np.polyval(num, s) / np.polyval(den, s), m.evaluate(s, p), rtol=1e-9)


def test_features_analytic():
    m, k, c = TRUTH["sdof"].values()
    (res,) = MODELS["sdof"].features(TRUTH["sdof"])
    assert res.kind == "resonance"
    assert res.freq_hz == pytest.approx(np.sqrt(k / m) / (2 * np.pi), rel=1e-12)
    assert res.damping_ratio == pytest.approx(c / (2 * np.sqrt(k * m)), rel=1e-10)
    feats = MODELS["series"].features(TRUTH["series"])
    anti = [f for f in feats if f.kind == "anti-resonance"]
    assert len(anti) == 1
    assert anti[0].freq_hz == pytest.approx(300.0, rel=1e-12)  # w_a = sqrt(K/M)
    assert anti[0].damping_ratio == pytest.approx(0.05, rel=1e-10)
    # the 2-DOF chain: resonances are the roots of det(K - w^2 M) (undamped check)
    p = dict(TRUTH["2dof"], c1=1e-9, c2=1e-9)
    Mm = np.diag([p["m1"], p["m2"]])
    Kk = np.array([[p["k1"] + p["k2"], -p["k2"]], [-p["k2"], p["k2"]]])
    wn = np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(Mm, Kk)).real))
    got = sorted(f.freq_hz for f in MODELS["2dof"].features(p) if f.kind == "resonance")
    np.testing.assert_allclose(got, wn / (2 * np.pi), rtol=1e-8)
    # anti-resonance of a drive point at m1: m2 on k2 alone
    anti = [f.freq_hz for f in MODELS["2dof"].features(p) if f.kind == "anti-resonance"]
    np.testing.assert_allclose(anti, [np.sqrt(p["k2"] / p["m2"]) / (2 * np.pi)], rtol=1e-8)
    # damped: the poles are the eigenvalues of the state matrix [[0, I], [-M^-1 K, -M^-1 C]]
    p = TRUTH["2dof"]
    Kk = np.array([[p["k1"] + p["k2"], -p["k2"]], [-p["k2"], p["k2"]]])
    Cc = np.array([[p["c1"] + p["c2"], -p["c2"]], [-p["c2"], p["c2"]]])
    Minv = np.linalg.inv(np.diag([p["m1"], p["m2"]]))
    lam = np.linalg.eigvals(np.block([[np.zeros((2, 2)), np.eye(2)], [-Minv @ Kk, -Minv @ Cc]]))
    lam = lam[lam.imag > 0]
    lam = lam[np.argsort(np.abs(lam))]
    res = sorted((f for f in MODELS["2dof"].features(p) if f.kind == "resonance"), key=lambda f: f.freq_hz)
    np.testing.assert_allclose([f.freq_hz for f in res], np.abs(lam) / (2 * np.pi), rtol=1e-9)
    np.testing.assert_allclose([f.damping_ratio for f in res], -lam.real / np.abs(lam), rtol=1e-7)
    # the suspended series model's anti-resonance: M on K + k_s with C + c_s (the drive point held)
    p = TRUTH["series-suspended"]
    (anti,) = [f for f in MODELS["series-suspended"].features(p) if f.kind == "anti-resonance"]
    ka, ca = p["K"] + p["k_s"], p["C"] + p["c_s"]
    assert anti.freq_hz == pytest.approx(np.sqrt(ka / p["M"]) / (2 * np.pi), rel=1e-10)
    assert anti.damping_ratio == pytest.approx(ca / (2 * np.sqrt(ka * p["M"])), rel=1e-9)


def test_modal_model_polynomials():
    m = ModalSDOF(-1.0)
    p = np.array([0.5, 4e5, 3.0, 1e-3, -2e-8])
    s = 1j * FREQ.rad_s
    num, den = m.polynomials(p)
    np.testing.assert_allclose(np.polyval(num, s) / np.polyval(den, s), m.evaluate(s, p), rtol=1e-9)


def test_conversions_divide_by_s():
    f = Frequency.from_hz([0.0, 10.0, 100.0])
    frf = FRF(f, np.array([1 + 1j, 2.0, 3j]), "accelerance")
    mob = frf.to("mobility")
    assert np.isnan(mob.values[0])  # 0 Hz: no division by zero
    np.testing.assert_allclose(mob.values[1:], frf.values[1:] / (1j * f.rad_s[1:]))
    back = mob.to("accelerance")
    np.testing.assert_allclose(back.values[1:], frf.values[1:])
    rec = frf.to("receptance")
    np.testing.assert_allclose(rec.values[1:], frf.values[1:] / (1j * f.rad_s[1:]) ** 2)
    # with an exponential window the Laplace variable is sigma_w + j w
    w = FRF(f, np.ones(3), "accelerance", window_decay=5.0)
    np.testing.assert_allclose(w.to("mobility").values, 1.0 / (5.0 + 1j * f.rad_s))
    with pytest.raises(SignalError, match="unknown FRF kind"):
        convert(np.ones(2), s=np.ones(2), from_kind="inertance", to_kind="mobility")


@pytest.mark.parametrize("name", list(MODELS))
def test_rational_fit_and_start_are_exact_without_noise(name):
    m = MODELS[name]
    p = m.pack(TRUTH[name])
    s = 1j * FREQ.rad_s
    y = m.evaluate(s, p)
    rf = rational_fit(
        s,
        y,
        num_degree=m.num_degree,
        den_degree=m.den_degree,
        num_zero=m.num_zero,
        den_zero=m.den_zero,
        weights=1 / np.abs(y),
    )
    np.testing.assert_allclose(rf.evaluate(s), y, rtol=1e-6)
    np.testing.assert_allclose(m.from_rational(rf.num, rf.den), p, rtol=1e-5)


def test_asymptote_method_bias():
    """The seeds' reading at the anti-resonance: M and K too large by
    sqrt(1 + 4 zeta^2)/(2 zeta), +905 % at zeta = 0.05 and +2402 % at 0.02
    (BENCHMARKS.md rounds them to +930 % and +2400 %)."""
    M, wa = 5.0, W300
    K = M * wa**2
    f = Frequency.from_hz(np.arange(1.0, 1500.0, 0.01))
    for zeta, expected in ((0.05, 9.05), (0.02, 24.02)):
        C = 2 * zeta * np.sqrt(K * M)
        frf = FRF(f, MODELS["series"].mobility(f, dict(M=M, K=K, C=C)), "mobility")
        est = asymptote_method(frf, band_hz=(10, 1000))
        assert est.anti_resonance_hz == pytest.approx(300.0, abs=0.02)
        bias = asymptote_bias(zeta)
        assert pytest.approx(bias["M"], rel=1e-4) == est.M / M
        assert pytest.approx(bias["K"], rel=1e-4) == est.K / K
        assert pytest.approx(bias["C"], rel=1e-4) == est.C / C
        assert pytest.approx(expected, abs=0.01) == est.M / M - 1
        # BENCHMARKS.md: "about 1/(2 zeta)"
        assert abs(est.M / M - 1 / (2 * zeta)) / (1 / (2 * zeta)) < 0.01
    # with 2 % noise on a 1 Hz grid the reading moves by a few per cent only (still ~+900 %)
    rng = np.random.default_rng(0)
    f1 = Frequency.from_hz(np.arange(1.0, 1500.0, 1.0))
    y = MODELS["series"].mobility(f1, dict(M=M, K=K, C=2 * 0.05 * np.sqrt(K * M)))
    y = y * (1 + 0.02 * (rng.standard_normal(y.size) + 1j * rng.standard_normal(y.size)) / np.sqrt(2))
    noisy = asymptote_method(FRF(f1, y, "mobility"), band_hz=(10, 1000))
    assert 8.5 < noisy.M / M - 1 < 9.8


def test_asymptote_method_needs_a_dip():
    frf = FRF(FREQ, MODELS["series"].mobility(FREQ, TRUTH["series"]), "mobility")
    with pytest.raises(FitError, match="no anti-resonance"):
        asymptote_method(frf, band_hz=(400, 2000))
    # a mobility falling to the band's end has no dip, although noise puts its
    # smallest value a few lines inside the band
    y = MODELS["sdof"].mobility(FREQ, TRUTH["sdof"])
    rng = np.random.default_rng(1)
    noisy = FRF(FREQ, y * (1 + 0.05 * rng.standard_normal(y.size)), "mobility")
    i = int(np.argmin(np.abs(noisy.values[FREQ.hz <= 2000])))
    assert 0 < i < np.count_nonzero(FREQ.hz <= 2000) - 1
    with pytest.raises(FitError, match="no anti-resonance"):
        asymptote_method(noisy, band_hz=(200, 2000))


def test_unknown_model():
    from slapsig.mobility import get_model

    with pytest.raises(FitError, match="unknown mobility model"):
        get_model("3dof")
