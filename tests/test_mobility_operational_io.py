"""Operational mobility at engine orders; FRF files and hit arrays: formats and bad input."""

import sys

import numpy as np
import pytest
from test_mobility_models import TRUTH

from slapsig.errors import FileFormatError, MissingDependencyError, SignalError
from slapsig.mobility import MODELS, Frequency, fit_model, operational_mobility
from slapsig.mobility.io import is_frf_file, load_hit_array, read_frf_file

RPM = 3000.0
FS = 25600.0


def _engine(n_cycles=20, response="velocity", noise=0.0, seed=0):
    """Steady running at RPM: side force with harmonics of the 720 deg cycle,
    block response = mobility x force at every order (series model)."""
    rng = np.random.default_rng(seed)
    harmonics = np.arange(1, 81)  # orders 0.5 .. 40
    amp = 500.0 / harmonics**0.7
    amp[harmonics == 7] = 0.0  # an order the side force does not carry
    phase = rng.uniform(-np.pi, np.pi, harmonics.size)
    t = np.arange(int(n_cycles * 2 * 60 / RPM * FS) + 1) / FS  # through the last cycle's end
    theta = 360.0 * RPM / 60.0 * t  # crank degrees, 0 = firing TDC at t = 0
    w = 2 * np.pi * (harmonics / 2.0) * RPM / 60.0
    Y = MODELS["series"].mobility(Frequency.from_rad_s(w), TRUTH["series"])
    arg = np.deg2rad(theta)[:, None] * (harmonics / 2.0) + phase
    x = np.zeros(t.size)
    for k in range(harmonics.size):  # loop keeps memory small
        h = Y[k] * amp[k] * (1j * w[k] if response == "acceleration" else 1.0)
        x += np.real(h * np.exp(1j * arg[:, k]))
    x += noise * np.std(x) * rng.standard_normal(t.size)

    def side_force(deg):
        a = np.deg2rad(np.asarray(deg))[:, None] * (harmonics / 2.0) + phase
        return np.sum(amp * np.cos(a), axis=1)

    return t, theta, x, side_force, harmonics / 2.0, Y, amp


@pytest.mark.parametrize("response", ["velocity", "acceleration"])
def test_operational_mobility_at_orders(response):
    t, theta, x, side_force, orders, Y, amp = _engine(response=response)
    op = operational_mobility(x, crank_deg=theta, side_force=side_force, response_kind=response, time_s=t, max_order=40)
    assert op.n_cycles == 20
    assert op.speed_rpm == pytest.approx(RPM, rel=1e-9)
    np.testing.assert_allclose(op.freq.hz, orders * RPM / 60)
    assert not op.reliable[orders == 3.5].any() and op.reliable[orders != 3.5].all()
    rel = np.abs(op.mobility[op.reliable] / Y[amp > 0] - 1)
    assert np.max(rel) < 1e-3
    assert "engine orders only" in op.label and op.to_frf().label == op.label
    # the side force as an array over one cycle gives the same
    deg = np.arange(0, 720, 0.25)
    op2 = operational_mobility(
        x,
        crank_deg=theta,
        side_force=side_force(deg),
        side_force_crank_deg=deg,
        response_kind=response,
        speed_rpm=RPM,
        max_order=40,
    )
    np.testing.assert_allclose(op2.mobility[op2.reliable], op.mobility[op.reliable], rtol=1e-3)


def test_operational_mobility_feeds_the_fit():
    t, theta, x, side_force, orders, Y, amp = _engine(noise=0.02, seed=3)
    op = operational_mobility(x, crank_deg=theta, side_force=side_force, time_s=t, max_order=40)
    assert np.median(op.random_error[op.reliable]) < 0.02
    fit = fit_model(op.to_frf(), "series", warn=False)
    for k, v in TRUTH["series"].items():
        assert fit.params[k] == pytest.approx(v, rel=0.02), k


def test_operational_mobility_over_the_models_side_force():
    """The side force the model predicts (CRF450R, quasi-static, 3000 rpm) as
    the input: a block velocity made of the series mobility times that force
    at each order comes back as the mobility, at the orders only."""
    from model.simulation import simulate
    from slapsig.mobility.operational import order_coefficients

    sim = simulate("honda-crf450r", RPM, cycles=1)
    deg = sim.traces["crank_deg"].to_numpy()
    force = sim.traces["side_force_qs_n"].to_numpy()
    harmonics = np.arange(1, 41)  # orders 0.5 .. 20
    fc = order_coefficients(force, deg.size, harmonics)[0]
    w = 2 * np.pi * (harmonics / 2.0) * RPM / 60.0
    Y = MODELS["series"].mobility(Frequency.from_rad_s(w), TRUTH["series"])
    t = np.arange(int(10 * 2 * 60 / RPM * FS) + 1) / FS  # 10 cycles
    theta = 360.0 * RPM / 60.0 * t
    v = np.zeros(t.size)
    for k, h in enumerate(harmonics):
        v += np.real(Y[k] * fc[k] * np.exp(1j * np.deg2rad(theta) * h / 2.0))
    op = operational_mobility(
        v, crank_deg=theta, side_force=force, side_force_crank_deg=deg, time_s=t, max_order=20, n_per_cycle=deg.size
    )
    assert op.n_cycles == 10 and "engine orders only" in op.label
    np.testing.assert_allclose(op.force, fc, rtol=1e-9)
    ok = op.reliable
    assert ok.sum() >= 30  # the slider-crank side force carries most orders up to 20
    np.testing.assert_allclose(op.mobility[ok], Y[ok], rtol=1e-3)
    frf = op.to_frf()
    np.testing.assert_allclose(frf.freq.hz, harmonics[ok] / 2.0 * RPM / 60.0)


def test_operational_mobility_bad_input():
    t, theta, x, side_force, *_ = _engine(n_cycles=1)
    with pytest.raises(SignalError, match="no complete 720 deg cycle"):
        operational_mobility(x[: x.size // 2], crank_deg=theta[: x.size // 2], side_force=side_force, time_s=t)
    with pytest.raises(SignalError, match="multiples of 0.5"):
        operational_mobility(x, crank_deg=theta, side_force=side_force, time_s=t, orders=[1.25])
    with pytest.raises(SignalError, match="increase"):
        operational_mobility(x, crank_deg=theta[::-1], side_force=side_force, time_s=t)
    with pytest.raises(SignalError, match="speed_rpm or time_s"):
        operational_mobility(x, crank_deg=theta, side_force=side_force)
    with pytest.raises(SignalError, match="side_force_crank_deg"):
        operational_mobility(x, crank_deg=theta, side_force=np.ones(10), speed_rpm=RPM)


def test_text_frf_formats(tmp_path):
    f = np.arange(0.0, 11.0)
    y = (1 + 2j) * (f + 1)
    p1 = tmp_path / "complex.txt"
    p1.write_text("\n".join(f"({v.real}{v.imag:+}j)" for v in y))
    assert is_frf_file(p1)
    (frf,) = read_frf_file(p1, df_hz=0.5, f0_hz=10.0, kind="accelerance")
    np.testing.assert_allclose(frf.freq.hz, 10.0 + 0.5 * f)
    np.testing.assert_allclose(frf.values, y)
    p3 = tmp_path / "cols.csv"
    p3.write_text("freq_hz;re;im\n" + "\n".join(f"{a};{v.real};{v.imag}" for a, v in zip(f, y, strict=True)))
    (frf3,) = read_frf_file(p3, kind="mobility")
    np.testing.assert_allclose(frf3.values, y)
    np.testing.assert_allclose(frf3.freq.hz, f)
    with pytest.raises(FileFormatError, match="frequency step"):
        read_frf_file(p1, kind="accelerance")
    with pytest.raises(FileFormatError, match="give its kind"):
        read_frf_file(p1, df_hz=1.0)
    bad = tmp_path / "bad.txt"
    bad.write_text("(1+2j)\n(3+4j)\nhello\n")
    with pytest.raises(FileFormatError, match="line 3"):
        read_frf_file(bad, df_hz=1.0, kind="mobility")
    two = tmp_path / "two.csv"
    two.write_text("freq_hz,mag\n1,2\n2,3\n")
    with pytest.raises(FileFormatError, match="3 columns"):
        read_frf_file(two, kind="mobility")
    empty = tmp_path / "empty.txt"
    empty.write_text("")
    with pytest.raises(FileFormatError, match="empty"):
        read_frf_file(empty, kind="mobility")
    with pytest.raises(FileFormatError, match="no such file"):
        read_frf_file(tmp_path / "missing.txt", kind="mobility")
    # a numeric CSV without a frequency header is a time record, not an FRF
    rec = tmp_path / "time.csv"
    rec.write_text("0,1,2\n0.1,1,2\n")
    assert not is_frf_file(rec)


def test_uff_needs_pyuff(tmp_path, monkeypatch):
    p = tmp_path / "x.uff"
    p.write_text("    -1\n")
    monkeypatch.setitem(sys.modules, "pyuff", None)  # import pyuff -> ImportError
    with pytest.raises(MissingDependencyError, match=r"pip install 'slapsig\[uff\]'"):
        read_frf_file(p)


def test_hit_array_loader(tmp_path):
    t = np.arange(1000) / FS
    good = tmp_path / "hits.npy"
    np.save(good, np.vstack([t, np.zeros(1000), np.ones(1000)]))
    rec = load_hit_array(good)
    assert rec["force"].role == "force" and rec["acceleration"].role == "acceleration"
    assert rec["force"].fs == pytest.approx(FS) and rec.meta.sha256
    assert load_hit_array(good, response_role="velocity")["velocity"].role == "velocity"
    bad = tmp_path / "bad.npy"
    np.save(bad, np.zeros((2, 1000)))
    with pytest.raises(FileFormatError, match=r"shape \(3, N\)"):
        load_hit_array(bad)
    jumpy = tmp_path / "jumpy.npy"
    tt = t.copy()
    tt[500:] += 0.01
    np.save(jumpy, np.vstack([tt, np.zeros(1000), np.ones(1000)]))
    with pytest.raises(FileFormatError, match="not uniformly increasing"):
        load_hit_array(jumpy)
    junk = tmp_path / "junk.npy"
    junk.write_bytes(b"not numpy")
    with pytest.raises(FileFormatError, match="not a readable"):
        load_hit_array(junk)
