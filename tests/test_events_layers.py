"""The detector's layers (slapsig.events.*, slapsig.signal.prewhiten) against
direct computations and known answers."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import signal

from slapsig.errors import SignalError
from slapsig.events.attribution import acoustic_delay, attribute, coincidence
from slapsig.events.cf import envelope_power, lead_trail_ratio, robust_sigma
from slapsig.events.classes import (
    _rising_maxima,
    class_candidates,
    cycle_average,
    cycle_grid,
    cycle_noise,
    merge_ghosts,
    repeatability,
)
from slapsig.events.features import durations, peak_frequencies
from slapsig.events.labels import valve_labels
from slapsig.events.onset import aic, aic_onset, align, refine_onsets, segments
from slapsig.events.trigger import free_picks, trigger_onset
from slapsig.signal.prewhiten import ar_fit, kurtogram_band, lpc_residual, med_filter, prewhiten, spectral_kurtosis

FS = 51200.0


# ------------------------------------------------------------------ onsets
def test_aic_matches_direct_formula():
    rng = np.random.default_rng(1)
    x = rng.normal(size=60)
    a = aic(x)
    n = x.size
    for k in range(2, n - 1):
        d = k * np.log(np.var(x[:k])) + (n - k - 1) * np.log(np.var(x[k:]))
        assert a[k] == pytest.approx(d, rel=1e-9, abs=1e-9)
    assert np.isinf(a[:2]).all() and np.isinf(a[n - 1 :]).all()


def test_aic_onset_of_variance_step():
    rng = np.random.default_rng(2)
    x = np.concatenate([rng.normal(0, 1, 300), rng.normal(0, 8, 200)])
    assert abs(aic_onset(x) - 300) <= 3


def test_refine_onsets_equals_aic_onset_per_window():
    rng = np.random.default_rng(3)
    y = rng.normal(size=5000) * np.repeat(rng.uniform(0.5, 5, 50), 100)
    lo = rng.integers(0, 4500, 40)
    hi = lo + rng.integers(5, 400, 40)
    got = refine_onsets(y, lo, hi, chunk=7)
    for g, a, b in zip(got, lo, hi, strict=True):
        assert g == aic_onset(y, a, b)


def test_align_recovers_sub_sample_shift_and_amplitude():
    t = np.arange(400) / FS
    burst = np.exp(-t / 1e-3) * np.sin(2 * np.pi * 1800 * t)
    m, L = 20, 300
    shifts = np.array([-7.3, 0.0, 2.5, 11.8])
    amps = np.array([1.0, 0.5, 2.0, 1.3])
    rows = []
    for s, a in zip(shifts, amps, strict=True):
        tt = (np.arange(L + 2 * m) - m - s) / FS
        rows.append(a * np.where(tt >= 0, np.exp(-tt / 1e-3) * np.sin(2 * np.pi * 1800 * tt), 0.0))
    tmpl = np.tile(burst[:L], (shifts.size, 1))
    al = align({"a": np.array(rows)}, {"a": tmpl}, m)["a"]
    assert np.allclose(al.lag, shifts, atol=0.15)
    assert np.allclose(al.amplitude, amps, rtol=0.03)


def test_segments_pad_outside():
    x = np.arange(10.0)
    s = segments(x, np.array([-2, 8]), 4)
    assert s.tolist() == [[0, 0, 0, 1], [8, 9, 0, 0]]


# ------------------------------------------------------------------ triggers and energy
def test_trigger_onset_equals_loop():
    rng = np.random.default_rng(4)
    r = rng.uniform(0, 10, 2000)
    got = trigger_onset(r, 7.0, 3.0)
    out, on, start = [], False, 0
    for i, v in enumerate(r):
        if not on and v > 7.0:
            on, start = True, i
        elif on and v < 3.0:
            out.append((start, i))
            on = False
    if on:
        out.append((start, r.size))
    assert got.tolist() == [list(p) for p in out]
    with pytest.raises(SignalError, match="below the on threshold"):
        trigger_onset(r, 3.0, 3.0)


@pytest.mark.parametrize("wrap", [False, True])
def test_lead_trail_ratio_equals_direct(wrap):
    rng = np.random.default_rng(5)
    E = rng.exponential(size=300)
    got = lead_trail_ratio(E, 7, 20, floor=0.5, wrap=wrap)
    for i in range(E.size):
        if wrap:
            ahead = np.mean(E[np.arange(i, i + 7) % E.size])
            behind = np.mean(E[np.arange(i - 20, i) % E.size])
        else:
            ahead = np.mean(E[i : i + 7])
            behind = np.mean(E[max(0, i - 20) : i]) if i > 0 else ahead
        assert got[i] == pytest.approx((ahead + 0.5) / (behind + 0.5), rel=1e-9)


def test_envelope_power_of_a_tone_and_blocks_join():
    t = np.arange(300000) / FS
    y = 2.0 * np.sin(2 * np.pi * 1000 * t)
    env = envelope_power(y, block=1 << 14, pad=2048)
    assert np.allclose(env[5000:-5000], 4.0, rtol=5e-3)


def test_robust_sigma_of_noise_with_bursts():
    rng = np.random.default_rng(6)
    x = rng.normal(0, 2.0, 200000)
    x[::1000] += 300.0
    assert robust_sigma(x) == pytest.approx(2.0, rel=0.02)


def test_free_picks_find_isolated_bursts_in_noise():
    rng = np.random.default_rng(7)
    n = int(0.4 * FS)
    e = rng.normal(size=n)
    onsets = np.arange(2000, n - 2000, 1500)
    for o in onsets:
        e[o : o + 20] += 12.0 * np.hanning(20)
    p = free_picks(e, FS, z=20, edge=500)
    assert len(p) == onsets.size
    assert np.all(np.abs(p.onset - onsets) <= 6)


# ------------------------------------------------------------------ prewhitening
def test_ar_fit_recovers_an_ar2_process():
    rng = np.random.default_rng(8)
    a_true = np.array([1.0, -1.6, 0.9])
    x = signal.lfilter([1.0], a_true, rng.normal(size=200000))
    a = ar_fit(x, 2, load=0.0)
    assert np.allclose(a, a_true, atol=0.01)
    with pytest.raises(SignalError, match="AR order"):
        ar_fit(x[:10], 8)


def test_lpc_residual_polyphase_equals_filter_of_each_stream():
    rng = np.random.default_rng(9)
    x = rng.normal(size=1000)
    a = np.array([1.0, -0.5, 0.2])
    e = lpc_residual(x, a, decimate=3)
    xc = x - x.mean()
    for j in range(3):
        assert np.allclose(e[j::3], signal.lfilter(a, [1.0], xc[j::3]))


def test_prewhiten_turns_ringing_into_its_onset():
    # bursts of a 1.3 kHz mode (3 % damping) in white noise: the prediction error of each burst
    # is concentrated right after its onset, where the mode's ringing is not yet predictable
    rng = np.random.default_rng(10)
    n = int(1.0 * FS)
    x = rng.normal(0, 0.02, n)
    t = np.arange(int(0.02 * FS)) / FS
    ring = np.exp(-0.03 * 2 * np.pi * 1300 * t) * np.sin(2 * np.pi * 1300 * t)
    on = np.arange(3000, n - 2000, 2300)
    for o in on:
        x[o : o + t.size] += ring[: n - o]
    w = prewhiten(x, FS, band_high=3500.0, order=24)
    e2 = (w.residual / w.sigma) ** 2
    near = np.concatenate([np.arange(o, o + int(0.5e-3 * FS)) for o in on])
    assert e2[near].sum() > 0.6 * e2[2000:-2000].sum()


def test_med_raises_kurtosis_of_a_filtered_impulse_train():
    rng = np.random.default_rng(11)
    s = np.zeros(20000)
    s[rng.choice(20000, 40, replace=False)] = rng.choice([-1.0, 1.0], 40)
    x = signal.lfilter([1.0], [1.0, -1.2, 0.72], s) + rng.normal(0, 0.02, s.size)
    k0 = np.mean(x**4) / np.mean(x**2) ** 2
    res = med_filter(x, 20, iterations=40)
    assert res.kurtosis[-1] > 2 * k0
    assert res.kurtosis[-1] >= res.kurtosis[0] - 1e-9
    # the output is spikes where the impulses are (at one lag of the filter)
    big = np.sort(np.argsort(-np.abs(res.output))[:40])
    lag = int(np.median(big - np.sort(np.flatnonzero(s))))
    assert np.mean(np.isin(np.flatnonzero(s) + lag, big)) >= 0.9


def test_spectral_kurtosis_zero_for_noise_large_for_transients():
    rng = np.random.default_rng(12)
    noise = rng.normal(size=200000)
    f, sk = spectral_kurtosis(noise, FS, 256)
    inner = (f > 500) & (f < 20000)
    assert np.abs(np.median(sk[inner])) < 0.1
    # add rare bursts of a 2.2 kHz mode: the kurtogram picks its band
    t = np.arange(2000) / FS
    burst = 20 * np.exp(-t / 2e-3) * np.sin(2 * np.pi * 2200 * t)
    x = noise.copy()
    for o in range(1000, x.size - 2000, 20000):
        x[o : o + t.size] += burst
    lo, hi, k = kurtogram_band(x, FS, (450.0, 3500.0))
    assert lo <= 2200 <= hi and k > 1


# ------------------------------------------------------------------ classes
def _speed_angle(rpm: float, fluct: float):
    w0 = rpm * 6.0

    def angle(t):
        return 100.0 + w0 * t + fluct * w0 / (2 * np.pi * rpm / 60) * np.sin(2 * np.pi * rpm / 60 * t)

    tt = np.linspace(-0.1, 2.0, 200001)

    def time_of(a):
        return np.interp(a, angle(tt), tt)

    return angle, time_of


def test_cycle_average_of_a_signal_periodic_in_angle():
    angle, time_of = _speed_angle(3000.0, 0.02)
    n = int(0.5 * FS)
    t = np.arange(n) / FS
    x = np.sin(np.deg2rad(3.0 * angle(t)))
    grid = cycle_grid(time_of, (float(angle(t[200])), float(angle(t[-200]))), n, FS, edge=100)
    avg, cnt, half = cycle_average(x, grid)
    assert np.allclose(avg[cnt > 0], np.sin(np.deg2rad(3.0 * grid.theta[cnt > 0])), atol=2e-3)
    assert cnt.max() >= 12 and cnt.min() >= 11
    assert np.max(np.abs(half)) < 2e-3  # nothing but the repeating part
    # positions from every 8th angle's time, linear between: within 1e-3 sample of the exact ones
    ok = np.isfinite(grid.pos)
    exact = time_of(720.0 * grid.cycles[:, None] + grid.theta[None, :]) * FS
    assert np.max(np.abs(grid.pos[ok] - exact[ok])) < 1e-3


def test_cycle_noise_is_the_noise_of_the_average():
    angle, time_of = _speed_angle(3000.0, 0.0)
    n = int(2.0 * FS)
    t = np.arange(n) / FS
    rng = np.random.default_rng(16)
    x = 3.0 * np.sin(np.deg2rad(5.0 * angle(t))) + rng.normal(0.0, 1.0, n)
    grid = cycle_grid(time_of, (float(angle(t[500])), float(angle(t[-500]))), n, FS, edge=400)
    avg, cnt, half = cycle_average(x, grid)
    band = (450.0, 3500.0)
    # white noise of unit variance band-passed keeps 2 (3500 - 450) / fs of its variance, and the
    # average of N cycles has 1/N of that
    expect = 2 * (band[1] - band[0]) / FS / np.median(cnt)
    assert cycle_noise(half, grid, band) == pytest.approx(expect, rel=0.15)


def test_class_candidates_at_known_onsets():
    # one cycle average of a prediction error: noise with compact bursts at known angles
    rng = np.random.default_rng(13)
    n = int(0.1 * FS)
    grid = cycle_grid(lambda a: a / 18000.0, (0.0, 18000.0 * (n - 1) / FS), n, FS)
    m = grid.theta.size
    fsg = grid.deg_per_s / grid.step
    x = rng.normal(0, 1, m)
    onsets = [80.0, 300.0, 321.0, 600.0]
    k = np.arange(24)
    pulse = 15 * np.hanning(24) * np.sin(2 * np.pi * 2000 * k / fsg)
    for a in onsets:
        j = int(round(a / grid.step))
        x[j : j + 24] += pulse
    sos = signal.butter(4, (450.0, 3500.0), btype="band", fs=fsg, output="sos")
    nz = float(np.var(signal.sosfiltfilt(sos, rng.normal(0, 1, 20 * m))))
    c = class_candidates({"acc": x}, {"acc": nz}, grid, (450.0, 3500.0), z=20.0)
    got = np.array([q.theta for q in c])
    assert got.size == len(onsets)
    # the variance change of a Hann-shaped rise is found 3-6 samples into it (measured: 3.4-6.8):
    # a late bias of a fifth of the rise, which the per-cycle onsets inherit
    for a in onsets:
        d = got[np.argmin(np.abs(got - a))] - a
        assert 0 <= d <= 7 * grid.step, a


def test_rising_maxima_keep_first_of_burst_and_larger_later_ones():
    z = np.zeros(100)
    z[10:30] = 10.0
    z[12], z[20], z[27] = 20.0, 15.0, 50.0  # 15 < 2 x 20: a beat; 50 >= 2 x 20: a new event
    z[60:70] = 8.0
    z[62] = 9.0
    got = _rising_maxima(z, np.array([12, 20, 27, 62]), off=3.0, factor=2.0)
    assert got.tolist() == [12, 27, 62]


def test_merge_ghosts_drops_a_later_copy_of_an_event():
    from slapsig.events.classes import ClassFit

    rng = np.random.default_rng(14)
    cyc = np.arange(10)
    amp = rng.uniform(0.7, 1.3, 10)
    lag = rng.normal(0, 1.5, 10)
    other_amp = rng.uniform(0.7, 1.3, 10)
    other_lag = rng.normal(0, 1.5, 10)

    def fit(theta, a, lg):
        return ClassFit(theta, cyc, np.zeros(10), {"acc": np.full(10, 10.0)}, {"acc": a}, 1e-3, {"acc": 0.0}, lg)

    fits = [fit(100.0, amp, lag), fit(115.0, 0.8 * amp, lag + rng.normal(0, 0.1, 10)), fit(140.0, other_amp, other_lag)]
    kept = merge_ghosts(fits, ["acc"], z=4.0, deg_per_s=18000.0)
    assert [f.theta for f in kept] == [100.0, 140.0]


def test_repeatability_clusters_across_the_cycle_boundary():
    ev = pd.DataFrame(
        {
            "crank_deg": [718.0, 1.0, 2.5, 200.0, 201.0],
            "cycle": [0, 2, 3, 1, 2],
            "side": ["TS", "TS", "TS", "ATS", "ATS"],
            "label": ["slap"] * 5,
        }
    )
    cl, idx = repeatability(ev, [0, 1, 2, 3], gap_deg=10.0)
    assert len(cl) == 2
    ts = cl[cl["side"] == "TS"].iloc[0]
    assert ts["n_events"] == 3 and ts["fraction_of_cycles"] == 0.75
    assert abs(((ts["mean_deg"] + 360) % 720) - 360) < 2.0
    assert idx[0] == idx[1] == idx[2] != idx[3] == idx[4]


# ------------------------------------------------------------------ labels and attribution
def test_valve_labels_modulo_cycle_and_two_sided():
    lab, valve = valve_labels(
        np.array([1443.0, 600.0, 589.0, 389.0]),
        {"EVO": 125.0, "IVC": 590.0, "EVC": 385.0},
        tolerance_deg=5.0,
        ratio_db=np.array([0.5, np.nan, 9.0, np.nan]),
        max_ratio_db=6.0,
    )
    # 1443 = 2 x 720 + 3: not near a valve; 589: near IVC but one-sided (9 dB): a slap
    assert lab.tolist() == ["slap", "slap", "slap", "valve-coincident"]
    assert valve.tolist() == ["", "", "", "EVC"]


def test_attribute_by_level_then_arrival_then_microphones():
    side, how = attribute(
        np.array([8.0, -5.0, 1.0, 1.0, 1.0, np.nan]),
        np.array([0.0, 0.0, -1e-4, 2e-4, 0.0, np.nan]),
        np.array([np.nan, np.nan, np.nan, np.nan, -6.0, 1.0]),
    )
    assert side.tolist() == ["TS", "ATS", "TS", "ATS", "ATS", ""]
    assert how.tolist() == ["power", "power", "arrival", "arrival", "microphones", "ambiguous"]


def test_coincidence_pairs_nearest_not_first():
    t = np.array([1.0000, 1.0004, 1.0009, 2.0])
    ch = np.array(["a", "b", "b", "a"])
    g = coincidence(t, ch, np.array([5.0, 1.0, 1.0, 1.0]), window_s=1e-3)
    assert g[0] == g[1] and g[2] != g[0] and g[3] != g[0]


def test_acoustic_delay_of_a_shifted_envelope():
    rng = np.random.default_rng(15)
    acc = rng.exponential(size=4096)
    mic = np.roll(acc, 57) + 0.1 * rng.exponential(size=4096)
    assert acoustic_delay(mic, acc, 1e-5, max_s=2e-3) == pytest.approx(57e-5)


# ------------------------------------------------------------------ features
def test_peak_frequencies_of_tone_bursts():
    n = int(0.3 * FS)
    x = np.zeros(n)
    centres, freqs = [], [700.0, 1500.0, 2800.0]
    for i, f in enumerate(freqs):
        c = 4000 + i * 4000
        t = (np.arange(n) - c) / FS
        x += np.exp(-0.5 * (t / 1.5e-3) ** 2) * np.sin(2 * np.pi * f * t)
        centres.append(c)
    got = peak_frequencies(x, FS, np.array(centres))
    assert np.allclose(got, freqs, rtol=0.03)


def test_durations_of_exponential_decays():
    n = int(0.1 * FS)
    t = np.arange(n) / FS
    y = np.where(t >= 0.01, np.exp(-(t - 0.01) / 2e-3) * np.sin(2 * np.pi * 1500 * (t - 0.01)), 0.0)
    # the envelope's power falls 20 dB ln(10) time constants after its maximum at the onset
    d = durations(y, FS, np.array([int(0.01 * FS)]))
    assert d[0] == pytest.approx(2.0 * np.log(10), abs=0.1)
