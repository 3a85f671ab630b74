"""The structure's response (slapsig.validate.structure) and the signal
comparison (slapsig.validate.signals): the predicted block acceleration
against an independent time-domain simulation, the response read from a
mobility fit, a measured FRF and the engine spec, and band power against
crank angle on recordings with known bursts."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from model.spec import load_engine
from slapsig.crank.timing import from_knots
from slapsig.errors import FileFormatError, SignalError
from slapsig.io.recording import Channel
from slapsig.validate.signals import compare_side
from slapsig.validate.structure import engine_structure, load_structure, predicted_acceleration, side_force
from slapsig.validate.validation import _check_coverage

FS = 51200.0
RPM = 3000.0


def _crank(duration: float = 0.5) -> object:
    t = np.linspace(-0.2, duration + 0.1, 2001)
    return from_knots("encoder", t, RPM * 6.0 * t, (0.0, duration))


def _pulse_force(th: np.ndarray, centres=(10.0, 300.0), width=1.5, peak=(2000.0, 600.0)) -> np.ndarray:
    """Half-sine force pulses of ``width`` deg at ``centres`` in the cycle (a slap on the wall)."""
    f = np.zeros_like(th)
    for c, p in zip(centres, peak, strict=True):
        u = (th - c) / width
        f += np.where((u >= 0) & (u <= 1), p * np.sin(np.pi * np.clip(u, 0, 1)), 0.0)
    return f


def test_predicted_acceleration_equals_time_domain_simulation():
    # the engine spec's block: mass on a spring-damper to ground, driven by the force history; the
    # acceleration by integrating M x'' + C x' + K x = F(t) in time (state space, 8 x finer than the samples,
    # force linear between them), independently of the prediction's FFT
    from scipy.signal import lsim

    spec = load_engine("honda-crf450r")
    st = engine_structure(spec)
    m, k, c = spec.lumped.block_mass, spec.lumped.block_stiffness, spec.lumped.block_damping
    th = np.linspace(0.0, 720.0, 7201)
    force = _pulse_force(th, width=6.0)  # 0.33 ms impacts: 17 samples
    ca = _crank()
    ch = Channel.from_array(np.zeros(int(0.5 * FS)), FS, "acc_ts", role="acceleration", side="TS")
    acc = predicted_acceleration(th, force, ch, ca, st)

    up = 8
    t = np.arange(-0.1 * FS * up, ch.n * up) / (FS * up)  # the same 0.1 s lead-in: the ringing has built up
    # A(0) = 0: the mean force moves nothing, and the prediction leaves it out
    f_t = np.interp(np.mod(ca.angle(t), 720.0), th, force, period=720.0) - force.mean()
    a_mat = [[0.0, 1.0], [-k / m, -c / m]]
    _, _, x = lsim((a_mat, [[0.0], [1.0 / m]], [[1.0, 0.0], [0.0, 1.0]], [[0.0], [0.0]]), f_t, t - t[0])
    a_ref = ((f_t - c * x[:, 1] - k * x[:, 0]) / m)[t >= 0][::up]
    peak = np.abs(a_ref).max()
    assert peak > 1.0  # a 2 kN slap through a 12 kg block rings at tens of m/s^2
    np.testing.assert_allclose(acc, a_ref, atol=5e-3 * peak)
    # the ringing is the block mode's: 1 kHz at 5 % (the spec's provenance says so)
    assert "one mode at 996 Hz, 5.0 % damping" in st.provenance and "assumed" in st.provenance


def test_side_force_per_wall():
    tr = pd.DataFrame({"side_force_qs_n": [-3.0, 0.0, 5.0]})
    np.testing.assert_array_equal(side_force(tr, "TS")[0], [0.0, 0.0, 5.0])
    np.testing.assert_array_equal(side_force(tr, "ATS")[0], [3.0, 0.0, 0.0])
    tr["f_hyd_ts_n"], tr["f_hyd_ats_n"] = [1.0, 2.0, np.nan], [4.0, 5.0, 6.0]
    f, col = side_force(tr, "TS")
    assert col == "f_hyd_ts_n" and list(f) == [1.0, 2.0, 0.0]
    assert side_force(tr, "ATS")[1] == "f_hyd_ats_n"


def _sdof_acc(f_hz, m, k, c):
    s = 2j * np.pi * np.asarray(f_hz)
    return s * s / (m * s * s + c * s + k)


def test_response_from_a_mobility_fit(tmp_path):
    m, k, c = 8.0, 3.2e8, 4000.0
    p = tmp_path / "mobility.json"
    par = {"m": {"value": m, "unit": "kg"}, "k": {"value": k, "unit": "N/m"}, "c": {"value": c, "unit": "N s/m"}}
    p.write_text(json.dumps({"model": "sdof", "fit": {"parameters": par}}))
    r = load_structure(p)
    f = np.array([300.0, 1006.0, 2500.0])
    np.testing.assert_allclose(r.accelerance(f), _sdof_acc(f, m, k, c), rtol=1e-12)
    assert r.kind == "mobility fit" and r.range_hz == (0.0, np.inf) and len(r.sha256) == 64

    # a modal fit: the sum of its modes (residual terms left out)
    def mode(model, m_, f_, z_, rm=0.0, rk=0.0):
        w = 2 * np.pi * f_
        par = {"m": m_, "k": m_ * w * w, "c": 2 * z_ * m_ * w, "r_m": rm, "r_k": rk}
        fit = {"model": model, "parameters": {n: {"value": v} for n, v in par.items()}}
        return {"peak_hz": f_, "freq_hz": f_, "damping_ratio": z_, "fit": fit}

    modes = [mode("mode", 2.0, 900.0, 0.03, 1.0, 1e-9), mode("mode (negative modal constant)", 1.0, 2100.0, 0.02)]
    q = tmp_path / "modes.json"
    q.write_text(json.dumps({"model": "modes", "modes": modes}))
    r = load_structure(q)
    expect = _sdof_acc(f, 2.0, 2.0 * (2 * np.pi * 900) ** 2, 2 * 0.03 * 2 * 2 * np.pi * 900) - _sdof_acc(
        f, 1.0, (2 * np.pi * 2100) ** 2, 2 * 0.02 * 2 * np.pi * 2100
    )
    np.testing.assert_allclose(r.accelerance(f), expect, rtol=1e-12)
    assert "900 Hz 3.0 %" in r.provenance and "2100 Hz 2.0 %" in r.provenance


def test_response_from_measured_frf_files(tmp_path):
    m, k, c = 10.0, 4e8, 6000.0
    f = np.linspace(10.0, 5000.0, 2000)
    y = _sdof_acc(f, m, k, c) / (2j * np.pi * f)  # mobility
    csv = tmp_path / "frf.csv"
    pd.DataFrame({"freq_hz": f, "mobility_re": y.real, "mobility_im": y.imag, "coherence": 1.0}).to_csv(
        csv, index=False
    )
    r = load_structure(csv)
    q = np.array([450.0, 1000.0, 3500.0])
    np.testing.assert_allclose(r.accelerance(q), _sdof_acc(q, m, k, c), rtol=2e-3)
    assert r.kind == "FRF file" and r.range_hz == (10.0, 5000.0)
    assert r.accelerance(np.array([5.0, 6000.0])).tolist() == [0, 0]  # nothing outside what was measured
    # a text FRF of three columns needs its kind
    txt = tmp_path / "block.txt"
    acc = _sdof_acc(f, m, k, c)
    np.savetxt(txt, np.column_stack([f, acc.real, acc.imag]), header="freq_hz re im")
    with pytest.raises(FileFormatError, match="kind"):
        load_structure(txt)
    np.testing.assert_allclose(load_structure(txt, kind="accelerance").accelerance(q), _sdof_acc(q, m, k, c), rtol=2e-3)
    # an FRF that misses part of the band is refused before the model runs
    short = tmp_path / "short.txt"
    keep = f <= 1000.0
    np.savetxt(short, np.column_stack([f[keep], acc.real[keep], acc.imag[keep]]))
    r = load_structure(short, kind="accelerance")
    with pytest.raises(SignalError, match="does not span the analysis band 450-3500 Hz"):
        _check_coverage({"TS": r}, (450.0, 3500.0))
    with pytest.raises(FileFormatError, match="no such structure file"):
        load_structure(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"model": "sdof"}')
    with pytest.raises(FileFormatError, match="not a mobility.json"):
        load_structure(bad)


def _burst_train(ca, n, angles, amp, f0=1500.0, zeta=0.03) -> np.ndarray:
    """Damped sines starting at ``angles`` of every cycle."""
    t = np.arange(n) / FS
    x = np.zeros(n)
    a = ca.angle(t)
    for th in angles:
        onsets = ca.time(720.0 * np.arange(int(a[0] // 720) - 1, int(a[-1] // 720) + 2) + th)
        for t0 in onsets:
            tau = t - t0
            on = (tau >= 0) & (tau < 0.02)
            w = 2 * np.pi * f0
            x[on] += amp * np.exp(-zeta * w * tau[on]) * np.sin(w * tau[on])
    return x


@pytest.mark.parametrize("shift", [0.0, 10.0, -14.0])
def test_band_power_against_crank_angle(shift):
    ca = _crank(1.0)
    n = int(1.0 * FS)
    rng = np.random.default_rng(1)
    meas = _burst_train(ca, n, (20.0, 250.0, 500.0), 20.0) + rng.normal(0, 0.3, n)
    # the prediction: the same events `shift` deg later and 12 dB weaker, without any noise
    pred = _burst_train(ca, n, (20.0 + shift, 250.0 + shift, 500.0 + shift), 5.0)
    ch = Channel.from_array(meas, FS, "acc_ts", role="acceleration", side="TS")
    cycles = np.arange(1, 12)
    s = compare_side(ch, pred, ca, cycles, (450.0, 3500.0), force_column="f", structure="test")
    assert s.lag_deg == pytest.approx(shift, abs=2.0)
    assert s.correlation_at_lag > 0.9
    # levels per side: 12 dB apart (the noise adds a little to the measurement)
    assert s.measured_leq_db - s.predicted_leq_db == pytest.approx(12.0, abs=1.0)
    # the prediction alone (no background) and as seen in the measured background
    assert np.nanmin(s.predicted_db) < np.nanmin(s.predicted_seen_db) - 10.0
    assert s.angle_deg[0] == 1.0 and s.angle_deg.size == 360
