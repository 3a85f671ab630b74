"""Simulated impact and shaker tests: exact simulation, hit detection and
rejection, windows, H1/H2/Hv, random error, bootstrap, parameter recovery."""

import re

import numpy as np
import pytest
from test_mobility_models import TRUTH

from slapsig.errors import ChannelError, SignalError
from slapsig.io.recording import Channel, Recording
from slapsig.mobility import MODELS, Frequency, detect_hits, estimate, fit_model, hammer_frf, measure_frf, welch_frf
from slapsig.mobility.hammer import ImpactTestWarning
from slapsig.mobility.synthetic import simulate_hammer_test, simulate_response
from slapsig.mobility.windows import exponential_window_damping

FS = 25600.0
KIND = {"velocity": "mobility", "acceleration": "accelerance", "displacement": "receptance"}


def hammer_test(
    name,
    *,
    response="acceleration",
    n_hits=10,
    spacing=0.5,
    noise=0.01,
    force_noise=0.002,
    seed=0,
    params=None,
    separate=False,
):
    """Noisy simulated impact test: hits of 100 N +- 20 % at irregular times.

    ``noise`` is the response noise std relative to the response's peak,
    ``force_noise`` the force noise relative to the mean peak force.
    ``separate`` gives one record per hit, each starting at rest (a free
    structure, which keeps moving after a hit, is measured like that).
    """
    rng = np.random.default_rng(seed)
    peaks = 100.0 * (1 + 0.2 * rng.standard_normal(n_hits))
    if separate:
        n = int(spacing * FS)
        recs = [
            simulate_hammer_test(
                name,
                params or TRUTH[name],
                fs=FS,
                n=n,
                response=response,
                peaks_n=pk,
                hit_times_s=[0.01 + rng.uniform(0, 0.01)],
            )
            for pk in peaks
        ]
        scale = max(np.max(np.abs(x)) for _, x in recs)
        fs_ = [f + force_noise * 100.0 * rng.standard_normal(n) for f, _ in recs]
        xs_ = [x + noise * scale * rng.standard_normal(n) for _, x in recs]
        return fs_, xs_, None
    times = 0.02 + spacing * np.arange(n_hits) + rng.uniform(0, 0.05 * spacing, n_hits)
    n = int((times[-1] + spacing) * FS)
    f, x = simulate_hammer_test(
        name, params or TRUTH[name], fs=FS, n=n, hit_times_s=times, peaks_n=peaks, response=response
    )
    x = x + noise * np.max(np.abs(x)) * rng.standard_normal(n)
    f = f + force_noise * 100.0 * rng.standard_normal(n)
    return f, x, times


def test_simulation_is_exact():
    f, x = simulate_hammer_test("sdof", TRUTH["sdof"], fs=FS, n=2**16, hit_times_s=[0.01], response="acceleration")
    fr = np.fft.rfftfreq(2**16, 1 / FS)
    sel = (fr > 10) & (fr < 4000)
    h = np.fft.rfft(x)[sel] / np.fft.rfft(f)[sel]
    freq = Frequency.from_hz(fr[sel])
    a = MODELS["sdof"].mobility(freq, TRUTH["sdof"]) * 1j * freq.rad_s
    assert np.max(np.abs(h / a - 1)) < 1e-4
    # velocity by the first-order hold on the 8x finer grid: error (w T / 8)^2 / 12
    f, v = simulate_hammer_test("sdof", TRUTH["sdof"], fs=FS, n=2**16, hit_times_s=[0.01], response="velocity")
    h = np.fft.rfft(v)[sel] / np.fft.rfft(f)[sel]
    y = MODELS["sdof"].mobility(freq, TRUTH["sdof"])
    bound = (2 * np.pi * fr[sel] / (8 * FS)) ** 2 / 12
    assert np.all(np.abs(h / y - 1) < 1.5 * bound + 1e-5)
    # the massless drive point of the seeds' model has no finite acceleration response
    with pytest.raises(SignalError, match="improper"):
        simulate_response("series", TRUTH["series"], f, FS, response="acceleration")


def _pulse_train(times, peaks, n=int(3.2 * FS)):
    from slapsig.mobility.synthetic import half_sine_pulses

    return half_sine_pulses(n, FS, times_s=times, width_s=0.3e-3, peaks_n=peaks)


def test_hit_detection_rejects_double_hits_and_overload_with_reasons():
    times = [0.1, 0.6, 1.1, 1.6, 2.1, 2.6]
    f = _pulse_train(times, [100, 90, 110, 95, 150, 100])
    f += _pulse_train([1.1 + 0.002], [40])  # hit 3 bounces after 2 ms: a double hit
    rng = np.random.default_rng(1)
    f += 0.1 * rng.standard_normal(f.size)
    f = np.clip(f, None, 112.0)  # the force channel's range: hit 5 (150 N) saturates it
    x = 0.01 * rng.standard_normal(f.size)
    i6 = int(2.6 * FS)
    x[i6 + 10 : i6 + 20] = 5.0  # hit 6: the response clips at its rail
    x[i6 + 20 : i6 + 25] = -5.0
    det = detect_hits(f, FS, response=x, record_s=0.45)
    assert len(det.hits) == 6
    reasons = {h.number: h.reason for h in det.rejected}
    assert set(reasons) == {3, 5, 6}
    assert reasons[3].startswith("double hit")
    assert float(re.search(r"second ([0-9.]+) ms", reasons[3]).group(1)) == pytest.approx(2.0, abs=0.05)
    assert reasons[5].startswith("force overload")
    assert reasons[6].startswith("response overload")
    for h, t in zip(det.hits, times, strict=True):
        assert abs(h.time_s - t) < 3 / FS
    assert all(h.accepted and h.record_stop - h.record_start == det.record_samples for h in det.accepted)
    table = det.table()
    assert list(table["accepted"]) == [True, True, False, True, False, False]
    # a given range flags clipping too, and a hit too close to the next is not silently used
    det2 = detect_hits(f, FS, record_s=0.55, force_range=105.0)
    reasons2 = {h.number: h.reason for h in det2.rejected}
    assert all("next hit" in reasons2[i] for i in (1, 2, 4, 5))
    det3 = detect_hits(f, FS, record_s=0.45, force_range=105.0)
    assert {h.number for h in det3.rejected if "force overload" in h.reason} == {5}


def test_no_hits_and_all_rejected_are_errors():
    rng = np.random.default_rng(0)
    noise = rng.standard_normal(20000)
    with pytest.raises(SignalError, match="no hits found"):
        hammer_frf(np.zeros(20000), noise, FS, kind="accelerance")
    f = _pulse_train([0.1], [100], n=20000) + _pulse_train([0.101], [60], n=20000)
    with pytest.raises(SignalError, match="no usable hits.*double hit"):
        hammer_frf(f, noise, FS, kind="accelerance")


CASES = {
    # model: (response transducer, band, hit spacing = record length in s);
    # the free mass of the seeds' model is hit from rest in one record per hit
    "series": ("velocity", (30, 2000), 0.5),
    "sdof": ("acceleration", (20, 2000), 0.5),
    "2dof": ("acceleration", (20, 2000), 0.5),
    # 1 s records resolve the 19 Hz suspension resonance (1 Hz lines); a velocity
    # transducer, because the acceleration of that mode is below the noise
    # (coherence 0.04-0.3 below 30 Hz)
    "series-suspended": ("velocity", (5, 2000), 1.0),
}


@pytest.mark.parametrize("name", list(CASES))
def test_simulated_hammer_test_recovers_parameters_within_2_percent(name):
    response, band, spacing = CASES[name]
    f, x, times = hammer_test(name, response=response, seed=11, spacing=spacing, separate=name == "series")
    m = hammer_frf(f, x, FS, kind=KIND[response])
    assert len(m.accepted) == 10 and not m.rejected
    if name == "series":
        # a free mass keeps moving after the hit: the response never decays and
        # the automatic exponential window is applied (and corrected in the fit)
        assert m.decay_rate > 0
    fit = fit_model(m.frf, name, band_hz=band, warn=False)
    errs = {k: fit.params[k] / v - 1 for k, v in TRUTH[name].items()}
    print(f"{name}: " + ", ".join(f"{k} {e * 100:+.2f} %" for k, e in errs.items()))
    for k, e in errs.items():
        assert abs(e) < 0.02, (name, k, e)
    assert fit.weighting == "coherence" and 0.7 < fit.chi2_reduced < 2.0


def test_exponential_window_added_damping_is_corrected():
    """Records shorter than the decay: the window adds sigma_w/w_n to the
    apparent damping; the fitted (physical) damping is the true one."""
    p = dict(m=2.0, k=2.0e6, c=2 * 0.005 * np.sqrt(2.0 * 2.0e6))  # zeta 0.5 %: decays in ~0.6 s
    f, x, _ = hammer_test("sdof", n_hits=8, spacing=1.5, seed=4, params=p)  # hits far apart,
    m = hammer_frf(f, x, FS, kind="accelerance", record_s=0.12)  # records short
    assert m.decay_rate > 0
    fit = fit_model(m.frf, "sdof", band_hz=(50, 1000), warn=False)
    assert fit.params["c"] == pytest.approx(p["c"], rel=0.03)
    (phys,) = [ft for ft in fit.features if ft.kind == "resonance"]
    (app,) = [ft for ft in fit.apparent_features if ft.kind == "resonance"]
    zeta = p["c"] / (2 * np.sqrt(p["k"] * p["m"]))
    assert phys.damping_ratio == pytest.approx(zeta, rel=0.03)
    added = exponential_window_damping(m.decay_rate, freq_hz=phys.freq_hz)
    assert added == pytest.approx(m.decay_rate / (2 * np.pi * phys.freq_hz), rel=1e-12)
    assert app.damping_ratio == pytest.approx(zeta + added, rel=0.03)
    assert added > zeta  # the window more than doubles the apparent damping here
    # without the correction (window unknown to the fit) the damping would be wrong by that much
    import dataclasses

    naive = fit_model(dataclasses.replace(m.frf, window_decay=0.0), "sdof", band_hz=(50, 1000), warn=False)
    assert naive.params["c"] / p["c"] > 1.5


def test_random_error_matches_scatter_over_repeated_tests():
    """Bendat & Piersol's eps = sqrt(1-g2)/(|g| sqrt(2 n)) against the scatter of
    |H1| over 40 repeated 10-hit tests."""
    name = "series"
    rng = np.random.default_rng(2)
    n = int(0.25 * FS)
    f0, x0 = simulate_hammer_test(name, TRUTH[name], fs=FS, n=n, hit_times_s=[0.01], response="velocity")
    mags, errs = [], []
    for _ in range(40):  # 40 tests of 10 records of one hit each
        xs = [x0 + 0.01 * np.max(np.abs(x0)) * rng.standard_normal(n) for _ in range(10)]
        m = hammer_frf([f0] * 10, xs, FS, kind="mobility", exp_decay=20.0)
        sel = (m.frf.freq.hz > 100) & (m.frf.freq.hz < 1000)
        mags.append(np.abs(m.frf.values[sel]))
        errs.append(m.frf.random_error[sel])
    mags, errs = np.array(mags), np.array(errs)
    scatter = mags.std(axis=0) / mags.mean(axis=0)
    predicted = np.median(errs, axis=0)
    ratio = np.median(scatter / predicted)
    assert 0.75 < ratio < 1.3, ratio
    # coherence is lowest at the anti-resonance (300 Hz), where the response is small
    fr = m.frf.freq.hz[sel]
    coh = m.frf.coherence[sel]
    assert abs(fr[np.argmin(coh)] - 300) < 20


def test_free_structure_in_one_record_is_flagged_and_corrected():
    """Hits in one record on the seeds' free mass: after the first hit the mass
    keeps moving, so the later records do not start at rest.  That is reported
    (not silently averaged), and the pre-trigger offset removes it."""
    f, x, _ = hammer_test("series", response="velocity", seed=11)
    with pytest.warns(ImpactTestWarning, match=r"not at rest before hit\(s\) 2, 3, 4, 5, 6, 7, 8, 9, 10"):
        m = hammer_frf(f, x, FS, kind="mobility")
    assert len(m.notes) == 1 and m.hits_summary()["notes"] == list(m.notes)
    fit = fit_model(m.frf, "series", band_hz=(30, 2000), warn=False)
    assert any("lack of fit" in w for w in fit.warnings)  # what the user would otherwise get
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", ImpactTestWarning)
        mp = hammer_frf(f, x, FS, kind="mobility", response_offset="pretrigger")
    assert not mp.notes
    fit = fit_model(mp.frf, "series", band_hz=(30, 2000), warn=False)
    for k, v in TRUTH["series"].items():
        assert fit.params[k] == pytest.approx(v, rel=0.02), k


@pytest.mark.parametrize("g2", [0.5, 0.8, 0.95])
def test_random_error_formulas_against_monte_carlo(g2):
    """Bendat & Piersol's random errors of |H1| and of the coherence, under their
    assumptions (Gaussian force, Gaussian response noise of known S_nn/S_ff =
    (1 - g2)/g2), against the scatter of 4000 estimates from 32 averages each."""
    from slapsig.mobility.frf import random_error_coherence, random_error_magnitude

    rng = np.random.default_rng(int(g2 * 100))
    nd, nrep, H = 32, 4000, 2.0 - 1.0j

    def cgauss():
        return (rng.standard_normal((nd, nrep)) + 1j * rng.standard_normal((nd, nrep))) / np.sqrt(2)

    F = cgauss()
    X = H * F + np.sqrt((1 - g2) / g2) * abs(H) * cgauss()
    h, coh = estimate(F, X)
    assert np.mean(coh) == pytest.approx(g2, abs=0.01)
    eps_h = np.std(np.abs(h)) / abs(H)
    eps_g = np.std(coh) / g2
    assert eps_h / random_error_magnitude(np.array([g2]), nd)[0] == pytest.approx(1.0, abs=0.08)
    assert eps_g / random_error_coherence(np.array([g2]), nd)[0] == pytest.approx(1.0, abs=0.08)
    assert np.isnan(random_error_magnitude(np.array([g2]), 1)[0])  # one average: coherence 1 by construction


def test_bootstrap_over_hits():
    f, x, _ = hammer_test("series", response="velocity", seed=8, separate=True)
    m = hammer_frf(f, x, FS, kind="mobility")
    fit = fit_model(m.frf, "series", band_hz=(30, 2000), bootstrap=60, seed=1, warn=False)
    assert fit.bootstrap is not None and fit.bootstrap.samples.shape == (60 - fit.bootstrap.n_failed, 3)
    for e in fit.estimates:
        assert e.boot_ci_low < e.value < e.boot_ci_high
        assert 0.3 < e.boot_std / e.std < 4.0, (e.name, e.boot_std, e.std)
        true = TRUTH["series"][e.name]
        assert abs(e.value - true) < 4 * max(e.std, e.boot_std)


def test_estimators_under_force_noise():
    """Random excitation with noise on the measured force: H1 is biased low by
    S_ff/(S_ff + S_nn), H2 is not; Hv lies between them."""
    rng = np.random.default_rng(3)
    n = 2**18
    f_true = rng.standard_normal(n) * 50.0
    x = simulate_response("sdof", TRUTH["sdof"], f_true, FS, response="acceleration")
    f_meas = f_true + rng.standard_normal(n) * 25.0  # noise power = 1/4 of the force's
    freq_sel = slice(40, 400)
    h1 = welch_frf(f_meas, x, FS, kind="accelerance", nperseg=4096, estimator="H1")
    h2 = welch_frf(f_meas, x, FS, kind="accelerance", nperseg=4096, estimator="H2")
    hv = welch_frf(f_meas, x, FS, kind="accelerance", nperseg=4096, estimator="Hv")
    true = MODELS["sdof"].mobility(h1.freq, TRUTH["sdof"]) * 1j * h1.freq.rad_s
    r1 = np.median(np.abs(h1.values[freq_sel] / true[freq_sel]))
    r2 = np.median(np.abs(h2.values[freq_sel] / true[freq_sel]))
    rv = np.median(np.abs(hv.values[freq_sel] / true[freq_sel]))
    assert r1 == pytest.approx(1 / 1.25, rel=0.02)
    assert r2 == pytest.approx(1.0, rel=0.02)
    assert r1 < rv < r2
    # with the default noise ratio S_xx/S_ff, Hv is the geometric mean of H1 and H2
    np.testing.assert_allclose(
        np.abs(hv.values[freq_sel]), np.sqrt(np.abs(h1.values[freq_sel]) * np.abs(h2.values[freq_sel])), rtol=1e-9
    )
    # Welch sums and coherence agree with scipy's independent estimators
    from scipy import signal as sps

    _, pff = sps.welch(f_meas, FS, nperseg=4096)
    _, pfx = sps.csd(f_meas, x, FS, nperseg=4096)
    _, coh_sp = sps.coherence(f_meas, x, FS, nperseg=4096)
    np.testing.assert_allclose(h1.values[1:-1], pfx[1:-1] / pff[1:-1], rtol=1e-9)
    np.testing.assert_allclose(h1.coherence[1:-1], coh_sp[1:-1], rtol=1e-9)
    assert h1.n_averages == 2 * n // 4096 - 1
    assert np.median(h1.coherence[freq_sel]) == pytest.approx(0.8, rel=0.03)
    # estimate() on per-average spectra gives the same as the Welch sums
    F = np.fft.rfft(rng.standard_normal((5, 64)), axis=1)
    X = F * 2.0 + 0.1 * np.fft.rfft(rng.standard_normal((5, 64)), axis=1)
    h, coh = estimate(F, X, estimator="H1")
    np.testing.assert_allclose(h, np.sum(np.conj(F) * X, 0) / np.sum(np.abs(F) ** 2, 0))


def test_welch_segments_recover_parameters():
    rng = np.random.default_rng(9)
    n = 2**19
    f = rng.standard_normal(n) * 20.0
    x = simulate_response("sdof", TRUTH["sdof"], f, FS, response="acceleration")
    x = x + 0.02 * np.std(x) * rng.standard_normal(n)
    # 0.8 Hz lines: the Hann window's resolution bias on the 9.5 Hz wide resonance stays ~0.5 %
    frf = welch_frf(f, x, FS, kind="accelerance", nperseg=32768)
    fit = fit_model(frf, "sdof", band_hz=(40, 1000), warn=False)
    for k, v in TRUTH["sdof"].items():
        assert fit.params[k] == pytest.approx(v, rel=0.02), k


def test_frequency_domain_conversion_equals_velocity_measurement():
    """Accelerance / (sigma_w + j w) from an accelerometer equals the mobility a
    velocity transducer measures, window included."""
    rng = np.random.default_rng(5)
    times = 0.02 + 0.5 * np.arange(5)  # each record starts at rest
    n = int(2.6 * FS)
    f, a = simulate_hammer_test("sdof", TRUTH["sdof"], fs=FS, n=n, hit_times_s=times, response="acceleration")
    _, v = simulate_hammer_test("sdof", TRUTH["sdof"], fs=FS, n=n, hit_times_s=times, response="velocity")
    f = f + 0.05 * rng.standard_normal(n)
    ma = hammer_frf(f, a, FS, kind="accelerance", exp_decay=15.0)
    mv = hammer_frf(f, v, FS, kind="mobility", exp_decay=15.0)
    sel = (ma.frf.freq.hz > 20) & (ma.frf.freq.hz < 2000)
    np.testing.assert_allclose(ma.frf.to("mobility").values[sel], mv.frf.values[sel], rtol=2e-3)


def _rec(force, response, fs=FS, role="acceleration", fs_resp=None):
    return Recording(
        (
            Channel.from_array(force, fs, "hammer", role="force"),
            Channel.from_array(response, fs_resp or fs, "acc", role=role),
        )
    )


def test_measure_frf_checks_channels():
    f, x, _ = hammer_test("sdof", n_hits=3, seed=1)
    m = measure_frf(_rec(f, x), force="hammer", response="acc")
    assert m.frf.kind == "accelerance" and len(m.accepted) == 3
    assert m.force_name == "hammer"
    with pytest.raises(ChannelError, match="role 'acceleration'.*must have role 'force'"):
        measure_frf(_rec(f, x), force="acc", response="acc")
    with pytest.raises(ChannelError, match="not a motion"):
        measure_frf(_rec(f, x, role="sound_pressure"), force="hammer", response="acc")
    with pytest.raises(ChannelError, match="differ in sample rate"):
        measure_frf(_rec(f, x, fs_resp=FS / 2), force="hammer", response="acc")
    with pytest.raises(ChannelError, match="differ in length"):
        measure_frf(_rec(f, x[:-100]), force="hammer", response="acc")
    with pytest.raises(ChannelError, match="no channel 'shaker'"):
        measure_frf(_rec(f, x), force="shaker", response="acc")
    with pytest.raises(SignalError, match="method"):
        measure_frf(_rec(f, x), force="hammer", response="acc", method="sweep")
    # several records (one file per hit) average like one record with several hits
    recs = [_rec(*hammer_test("sdof", n_hits=1, seed=s)[:2]) for s in range(3)]
    m3 = measure_frf(recs, force="hammer", response="acc")
    assert [h.record for h in m3.accepted] == [0, 1, 2] and m3.frf.n_averages == 3


def test_zero_padded_force_between_hits_is_not_clipping():
    """Issue 10: a force that is exactly zero between hits (a triggered, zero-padded record) is not
    clipped at zero; a hit whose top is cut flat at the range still is."""
    from slapsig.mobility.hits import clipped_runs, detect_hits
    from slapsig.mobility.synthetic import half_sine_pulses

    fs = 25600.0
    times = [0.1, 0.6, 1.1, 1.6, 2.1]
    force = half_sine_pulses(int(2.6 * fs), fs, times_s=times, width_s=0.3e-3, peaks_n=[40, 38, 42, 85, 39])
    assert np.count_nonzero(force == 0.0) > 0.95 * force.size  # exactly zero between the hits
    assert not clipped_runs(force).any()
    det = detect_hits(force, fs)
    assert len(det.accepted) == 5 and all(h.reason == "" for h in det.hits)
    # the largest hit (85 N) cut flat at a 60 N rail: that one, and only that one, is an overload
    cut = np.minimum(force, 60.0)
    mask = clipped_runs(cut)
    assert mask.any() and np.all(cut[mask] == 60.0)
    assert np.all(np.abs(np.flatnonzero(mask) / fs - 1.6) < 1e-3)
    rej = [h for h in detect_hits(cut, fs).hits if not h.accepted]
    assert len(rej) == 1 and rej[0].reason.startswith("force overload") and abs(rej[0].time_s - 1.6) < 1e-3
