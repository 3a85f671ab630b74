"""The detector's layers (slapsig.events.layers) against direct computations, and
attribution, labels, repeatability and peak frequencies (slapsig.events)."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest

from slapsig.errors import ChannelError, SignalError
from slapsig.events import (
    DetectSettings,
    acoustic_delays,
    coincidence,
    detect,
    detect_array,
    onset_filter,
    peak_frequencies,
    repeatability,
    valve_labels,
)
from slapsig.events import layers as d
from slapsig.io.recording import Channel, Recording

FS = 51200.0


# ----------------------------------------------------------------- triggers
def _trigger_reference(r, on, off):
    """A plain loop, as ObsPy's trigger_onset walks the characteristic function."""
    out, active, start = [], False, 0
    for i, v in enumerate(r):
        if not active and v > on:
            active, start = True, i
        elif active and v < off:
            out.append((start, i))
            active = False
    if active:
        out.append((start, len(r)))
    return np.array(out, dtype=np.int64).reshape(-1, 2)


@pytest.mark.parametrize("seed", range(5))
def test_trigger_onset_equals_loop(seed):
    rng = np.random.default_rng(seed)
    r = np.convolve(rng.normal(size=3000), np.ones(15) / 4, mode="same")
    np.testing.assert_array_equal(d.trigger_onset(r, 1.0, 0.2), _trigger_reference(r, 1.0, 0.2))


def test_trigger_hysteresis_does_not_chatter():
    # a ratio wobbling between off and on after one crossing stays one window
    r = np.array([0, 0, 5, 3, 6, 3, 5, 1, 0, 0], dtype=float)
    np.testing.assert_array_equal(d.trigger_onset(r, 4.0, 2.0), [[2, 7]])
    with pytest.raises(SignalError, match="below the on threshold"):
        d.trigger_onset(r, 2.0, 4.0)


def test_pick_events_splits_at_trough_and_keeps_separation():
    x = np.full(400, 4.0)  # above off_db: the first three share one trigger window
    for c, h, w in ((100, 12.0, 6.0), (130, 10.0, 2.0), (140, 9.5, 2.0), (300, 15.0, 6.0)):
        x += h * np.exp(-0.5 * ((np.arange(400) - c) / w) ** 2)
    p = d.pick_events(x, on_db=7, off_db=3, prominence_db=2, min_separation=20)
    # 130 and 140 are closer than the separation: the larger (130) survives
    assert list(p.peak) == [100, 130, 300]
    assert p.stop[0] == p.start[1]  # split at the trough between 100 and 130
    assert p.stop[0] == 100 + int(np.argmin(x[100:131]))
    assert np.all(p.start < p.peak) and np.all(p.peak < p.stop)


# ---------------------------------------------------------------------- AIC
def test_aic_matches_direct_formula():
    rng = np.random.default_rng(2)
    x = np.concatenate([rng.normal(0, 1, 60), rng.normal(0, 4, 40)])
    a = d.aic(x)
    n = x.size
    for k in range(2, n - 2):
        ref = k * np.log(np.var(x[:k])) + (n - k - 1) * np.log(np.var(x[k:]))
        assert a[k] == pytest.approx(ref, rel=1e-9, abs=1e-9)
    assert np.isinf(a[0]) and np.isinf(a[-1])


def test_aic_onset_of_variance_step():
    rng = np.random.default_rng(3)
    errs = []
    for _ in range(50):
        k0 = int(rng.integers(200, 800))
        x = rng.normal(0, 1, 1000)
        x[k0:] *= 5.0
        errs.append(d.aic_onset(x) - k0)
    assert np.median(np.abs(errs)) <= 1


def test_refine_onsets_equals_aic_onset_per_window():
    rng = np.random.default_rng(14)
    y = rng.normal(size=20000) * np.repeat(rng.uniform(0.5, 5.0, 200), 100)
    lo = rng.integers(-10, 19900, 600)
    hi = lo + rng.integers(0, 300, 600)  # some shorter than 5 samples, some past the end
    ref = [d.aic_onset(y, max(0, int(a)), min(int(b), y.size)) for a, b in zip(lo, hi, strict=True)]
    np.testing.assert_array_equal(d.refine_onsets(y, lo, hi, chunk=64), ref)


def test_onset_filter_has_no_precursor():
    # the picking filter is causal: nothing of an abrupt onset leaks ahead
    # beyond its one-sample delay correction (a zero-phase 450 Hz edge rings
    # for milliseconds before it)
    x = np.zeros(8192)
    k0 = 4096
    t = np.arange(x.size - k0) / FS
    x[k0:] = np.exp(-t / 1e-3) * np.sin(2 * np.pi * 1500 * t + 1.0)
    y = onset_filter(x, FS)
    assert np.max(np.abs(y[: k0 - 2])) < 1e-12
    # and the AIC onset of the clean burst in weak noise is on the sample
    rng = np.random.default_rng(1)
    y2 = onset_filter(x + 1e-3 * rng.normal(size=x.size), FS)
    assert abs(d.aic_onset(y2, 2048, 4400) - k0) <= 2
    # the zero-phase band-pass leaks a visible precursor
    from slapsig.signal.filters import bandpass

    z = bandpass(x, FS)
    assert np.max(np.abs(z[: k0 - int(0.3e-3 * FS)])) > 1e-2 * np.max(np.abs(z))


# --------------------------------------------------------------- background
def test_running_quantile_matches_exact_on_stationary_noise():
    rng = np.random.default_rng(4)
    x = rng.exponential(1.0, 20000) * np.repeat([1.0, 4.0], 10000)
    q = d.running_quantile(x, 2000, 0.2)
    # far from the step the running quantile is that of the exponential: -ln(0.8) = 0.223
    assert np.median(q[2000:8000]) == pytest.approx(0.223, rel=0.1)
    assert np.median(q[12000:18000]) == pytest.approx(4 * 0.223, rel=0.1)


def test_running_quantile_ignores_events_and_masks():
    rng = np.random.default_rng(5)
    x = rng.exponential(1.0, 20000)
    ev = np.zeros(20000, dtype=bool)
    for s in range(0, 20000, 400):  # events fill 50 % of the time
        ev[s : s + 200] = True
    y = np.where(ev, x + 50.0, x)
    q = d.running_quantile(y, 4000, 0.2)
    # the 20 % quantile of a half-filled record is the 40 % quantile of its
    # noise, -ln(0.6) = 0.51, not the events' 50
    assert np.median(q) == pytest.approx(0.51, rel=0.15)
    # with the events masked the median of the rest comes out
    qm = d.running_quantile(y, 4000, 0.5, mask=ev)
    assert np.median(qm) == pytest.approx(np.log(2), rel=0.1)


def test_cycle_floor_follows_stroke_scale_floor_not_repeating_events():
    # band power with a floor 6 dB higher over 0-300 deg every cycle, and a
    # narrow event at 100 deg in EVERY cycle: the floor is the stroke, not the event
    rng = np.random.default_rng(6)
    fs_cf = 5000.0
    t = np.arange(int(0.6 * fs_cf)) / fs_cf
    ang = 21000.0 * t  # 3500 rpm
    ph = np.mod(ang, 720)
    floor = np.where(ph < 300, 4.0, 1.0)
    event = 30.0 * np.exp(-0.5 * ((ph - 100) / 8.0) ** 2)
    cf = rng.exponential(1.0, t.size) * floor + event
    # the events of a first pass are left out
    first_pass = np.abs(ph - 100) < 30  # widened by the mask pad, as in detection
    fl = d.cycle_floor(cf, ang, mask=first_pass, bin_deg=4.0, window_deg=120.0)
    assert fl is not None and fl.n_cycles == 17  # 0.6 s at 3500 rpm from angle 0

    def at(a):
        return float(np.interp(a, fl.crank_deg, fl.floor))

    assert 10 * np.log10(at(200) / at(500)) == pytest.approx(6.0, abs=1.0)
    # the event at 100 deg, 30x the floor in every cycle, lifts the floor there by < 1 dB
    assert 10 * np.log10(at(100) / at(200)) < 1.0
    assert d.cycle_floor(cf[: int(0.06 * fs_cf)], ang[: int(0.06 * fs_cf)]) is None  # < 3 cycles
    # a plain per-angle median across cycles would have made the event floor
    at_100 = [cf[np.argmin(np.abs(ang - (720 * c + 100)))] for c in range(17)]
    assert np.median(at_100) > 5 * np.median(cf[(ph > 150) & (ph < 250)])


def test_cycle_phases_made_once_give_the_same_floors():
    rng = np.random.default_rng(8)
    fs_cf = 5000.0
    ang = 21000.0 * np.arange(int(0.5 * fs_cf)) / fs_cf + 37.0
    mask = rng.random(ang.size) < 0.1
    phases = d.cycle_phases(ang, mask)
    assert phases.n_cycles == 13 and phases.index.size == phases.phase.size // 3
    assert np.all(np.diff(phases.phase) >= 0) and not mask[phases.index].any()
    for cf in (rng.exponential(1.0, ang.size), rng.exponential(3.0, ang.size) * (1 + np.sin(np.radians(ang)))):
        own = d.background(cf, fs_cf, crank_deg=ang, mask=mask)
        shared = d.background(cf, fs_cf, crank_deg=ang, mask=mask, phases=phases)
        np.testing.assert_array_equal(shared.level, own.level)
        np.testing.assert_array_equal(shared.cycle_floor.level, own.cycle_floor.level)
    with pytest.raises(SignalError, match="another crank angle or mask"):
        d.cycle_floor(cf, ang, mask=None, phases=phases)


def _two_channel_recording(seconds=0.3, seed=12):
    rng = np.random.default_rng(seed)
    n = int(seconds * FS)
    t = np.arange(n) / FS
    chans = []
    for k, side in enumerate(("TS", "ATS")):
        x = rng.normal(0, 0.2, n)
        for t_on in (0.05 + 0.1 * k, 0.2):
            m = t >= t_on
            x[m] += 10.0 * np.exp(-(t[m] - t_on) / 0.5e-3) * np.sin(2 * np.pi * 1500.0 * (t[m] - t_on))
        chans.append(Channel.from_array(x, FS, f"acc_{side.lower()}", role="acceleration", side=side))
    return Recording(tuple(chans))


def test_detect_reports_its_steps_within_each_channel(monkeypatch):
    import slapsig.events.detector as ev

    calls = []
    real = ev.detect_channel

    def traced(c, **kw):
        calls.append(f"start {c.name}")
        return real(c, **kw)

    monkeypatch.setattr(ev, "detect_channel", traced)
    res = detect(_two_channel_recording(), None, on_step=lambda: calls.append("step"))
    n = DetectSettings().progress_steps
    assert calls == ["start acc_ts"] + ["step"] * n + ["start acc_ats"] + ["step"] * n
    assert len(res.events) >= 2  # the steps were those of a real detection
    # with fewer passes, fewer steps; a channel without events still reports all of them
    calls.clear()
    quiet = Recording(
        (
            Channel.from_array(
                np.random.default_rng(1).normal(0, 1, int(0.3 * FS)), FS, "acc", role="acceleration", side="TS"
            ),
        )
    )
    detect(quiet, None, passes=1, on_step=lambda: calls.append("step"), on_db=60.0, off_db=50.0)
    assert calls == ["start acc"] + ["step"] * DetectSettings(passes=1).progress_steps


def test_detect_bar_on_stderr_only_where_progress_is_on(monkeypatch, capsys):
    from slapsig import progress as P

    rec = _two_channel_recording()
    total = 2 * DetectSettings().progress_steps
    try:
        P.set_enabled(None)  # automatic: the environment decides (a CLI run may have left it off)
        monkeypatch.setenv("SLAPSIG_PROGRESS", "1")
        detect(rec, None)
        err = capsys.readouterr().err
        assert re.search(r"events: +0%\|[^|]*\| *0/" + str(total) + r"\b", err)
        monkeypatch.setenv("SLAPSIG_PROGRESS", "0")
        detect(rec, None)
        assert capsys.readouterr().err == ""
        monkeypatch.setenv("SLAPSIG_PROGRESS", "1")
        P.set_enabled(False)  # what --no-progress does
        detect(rec, None)
        assert capsys.readouterr().err == ""
    finally:
        P.set_enabled(None)


def test_masked_running_mean_matches_direct():
    rng = np.random.default_rng(7)
    x = rng.normal(size=500)
    mask = rng.random(500) < 0.3
    m = d.masked_running_mean(x, mask, 51)
    for i in (0, 30, 250, 499):
        a, b = max(0, i - 25), min(500, i + 26)
        sel = ~mask[a:b]
        assert m[i] == pytest.approx(np.mean(x[a:b][sel]))


# ---------------------------------------------------------- event features
def test_peak_frequencies_of_tone_bursts():
    rng = np.random.default_rng(8)
    x = 0.05 * rng.normal(size=int(0.2 * FS))
    centres, freqs = [], [520.0, 900.0, 1700.0, 3100.0]
    for k, f in enumerate(freqs):
        c = int((0.02 + 0.045 * k) * FS)
        tt = (np.arange(x.size) - c) / FS
        x += np.exp(-0.5 * (tt / 2e-3) ** 2) * np.cos(2 * np.pi * f * tt)
        centres.append(c)
    got = peak_frequencies(x, FS, np.array(centres))
    np.testing.assert_allclose(got, freqs, rtol=0.02)


def test_valve_labels_modulo_cycle():
    valves = {"IVO": 345.0, "IVC": 590.0, "EVO": 125.0, "EVC": 385.0}
    lab, v = valve_labels(np.array([1440 + 387.0, 593.0, 10.0, 719.0 + 720, np.nan]), valves, 5.0)
    assert list(lab) == ["valve-coincident", "valve-coincident", "slap", "slap", "slap"]
    assert list(v) == ["EVC", "IVC", "", "", ""]


def test_repeatability_clusters_across_the_cycle_boundary():
    # a TS cluster straddling 0/720 deg in 8 of 10 cycles, an ATS one at 360 in all
    rows = []
    for c in range(10):
        if c < 8:
            rows.append({"crank_deg": 720 * c + (715.0 if c % 2 else 5.0), "cycle": c, "side": "TS", "label": "slap"})
        rows.append({"crank_deg": 720 * c + 360 + (c - 4.5), "cycle": c, "side": "ATS", "label": "slap"})
    ev = pd.DataFrame(rows)
    cl, which = repeatability(ev, complete_cycles=range(10), gap_deg=15)
    assert len(cl) == 2
    ts = cl[cl.side == "TS"].iloc[0]
    assert ts.n_events == 8 and ts.fraction_of_cycles == pytest.approx(0.8)
    assert min(ts.mean_deg, 720 - ts.mean_deg) < 0.5  # circular mean at 0, not 360
    assert ts.spread_deg == pytest.approx(5.0, abs=0.1)
    ats = cl[cl.side == "ATS"].iloc[0]
    assert ats.mean_deg == pytest.approx(360.0, abs=1e-6) and ats.fraction_of_cycles == 1.0
    assert ats.spread_deg == pytest.approx(np.std(np.arange(10) - 4.5), rel=0.01)
    assert np.all(which >= 0)


# ------------------------------------------------------ across the channels
def _det_table(rows):
    df = pd.DataFrame(
        rows, columns=["channel", "role", "sensor_side", "time_s", "peak_time_s", "ratio_db", "excess_db"]
    )
    df["aligned_time_s"] = df["time_s"]
    df["aligned_peak_s"] = df["peak_time_s"]
    return df


def test_coincidence_pairs_nearest_not_first():
    # a weak ATS event 1.4 ms before a strong TS one, each seen on both sides
    rows = [
        ("acc_ats", "acceleration", "ATS", 0.0100, 0.0105, 12.0, 130.0),
        ("acc_ts", "acceleration", "TS", 0.0102, 0.0106, 8.0, 122.0),
        ("acc_ts", "acceleration", "TS", 0.0114, 0.0119, 25.0, 140.0),
        ("acc_ats", "acceleration", "ATS", 0.01155, 0.01205, 17.0, 132.0),
    ]
    g = coincidence(_det_table(rows), window_s=1e-3)
    assert g[0] == g[1] and g[2] == g[3] and g[0] != g[2]
    assert list(g) == [0, 0, 1, 1]  # numbered in time order


def test_acoustic_delay_from_data():
    rng = np.random.default_rng(9)
    acc = np.sort(rng.uniform(0, 1, 40))
    rows = [("acc_ts", "acceleration", "TS", t, t + 3e-4, 10.0, 100.0) for t in acc]
    rows += [
        ("mic_ts", "sound_pressure", "TS", t + 1.46e-3, t + 1.46e-3 + 3e-4 + rng.normal(0, 5e-5), 9.0, 50.0)
        for t in acc[::2]
    ]
    delays = acoustic_delays(_det_table(rows), default_s=1 / 343)
    assert delays["acc_ts"] == 0.0
    assert delays["mic_ts"] == pytest.approx(1.46e-3, abs=0.1e-3)
    # without accelerometers: distance over sound speed
    only_mic = _det_table([r for r in rows if r[0] == "mic_ts"])
    assert acoustic_delays(only_mic, default_s=1 / 343)["mic_ts"] == pytest.approx(1 / 343)


def test_detect_attributes_side_by_power_and_labels_valves():
    from model.spec import Valves

    class Spec:
        valves = Valves(ivo=345.0, ivc=590.0, evo=125.0, evc=385.0)

    from test_events_synthetic import KnownAngle

    rng = np.random.default_rng(10)
    n = int(0.5 * FS)
    t = np.arange(n) / FS
    ang = 3500 * 6.0 * t
    ca = KnownAngle(t, ang)
    x = rng.normal(0, 0.2, (2, n))
    truth = []
    for c in range(15):
        for a, side, f in ((20.0, 0, 1800.0), (200.0, 1, 1200.0), (386.0, 0, 2500.0)):
            t_on = (720 * c + a) / (3500 * 6.0)
            if t_on > t[-1] - 0.01:
                continue
            m = t >= t_on
            tt = t[m] - t_on
            b = 20.0 * np.exp(-tt / 0.6e-3) * np.sin(2 * np.pi * f * tt)
            x[side, m] += b
            x[1 - side, m] += 0.3 * np.interp(tt - 0.1e-3, tt, b, left=0.0)
            truth.append((t_on, "TS" if side == 0 else "ATS", a))
    rec = Recording(
        (
            Channel.from_array(x[0], FS, "acc_ts", role="acceleration", side="TS"),
            Channel.from_array(x[1], FS, "acc_ats", role="acceleration", side="ATS"),
        )
    )
    res = detect(rec, ca, spec=Spec())
    ev = res.events
    assert len(ev) == len(truth)
    for (t_on, side, a), (_, r) in zip(truth, ev.iterrows(), strict=True):
        assert abs(r.time_s - t_on) < 0.1e-3
        assert r.side == side and r.attribution == "power" and r.n_channels == 2
        assert r.label == ("valve-coincident" if a == 386.0 else "slap")
        assert r.valve == ("EVC" if a == 386.0 else "")
    assert list(ev.columns[:10]) == [
        "cycle",
        "time_s",
        "crank_deg",
        "channel",
        "side",
        "peak_freq_hz",
        "power_db",
        "snr_db",
        "duration_ms",
        "label",
    ]
    # three clusters, each in every complete cycle
    assert len(res.clusters) == 3
    assert np.all(res.clusters.fraction_of_cycles == 1.0)
    counts = res.counts()
    assert set(counts.columns) >= {"cycle", "TS", "ATS", "total"}
    assert counts["total"].sum() == len(ev)


def test_stationary_tones_and_noise_do_not_trigger():
    rng = np.random.default_rng(11)
    t = np.arange(int(FS)) / FS
    x = rng.normal(size=t.size) + 3 * np.sin(2 * np.pi * 1250 * t) + 2 * np.sin(2 * np.pi * 2900 * t)
    det = detect_array(x, FS)
    assert len(det.table) <= 1  # at most one noise maximum in a second


def test_bad_input_is_refused_with_one_line():
    x = np.zeros(8000)
    with pytest.raises(SignalError, match="needs a sample rate above 7000 Hz"):
        detect_array(x, 6000.0)
    rec = Recording((Channel.from_array(np.zeros(1000), 6000.0, "acc", role="acceleration", side="TS"),))
    with pytest.raises(SignalError, match="channel 'acc'"):
        detect(rec)
    rec2 = Recording((Channel.from_array(np.zeros(1000), FS, "p", role="cylinder_pressure"),))
    with pytest.raises(ChannelError, match="no accelerometer or microphone"):
        detect(rec2)
    with pytest.raises(ChannelError, match="are not accelerometers or microphones"):
        detect(rec2, channels=["p"])
    with pytest.raises(SignalError, match="hysteresis"):
        DetectSettings(on_db=3.0, off_db=4.0)


# ------------------------------------------------------ close events, split
def test_split_picks_at_a_dip_of_the_sharp_function():
    n = 400
    i = np.arange(n)
    # the smooth function merges two events into one maximum and a shoulder;
    # the sharp one shows them apart, a third maximum is noise below sharp_on
    ratio = 10 + 8 * np.exp(-0.5 * ((i - 200) / 30) ** 2)
    sharp = (
        25 * np.exp(-0.5 * ((i - 170) / 5) ** 2)
        + 28 * np.exp(-0.5 * ((i - 215) / 5) ** 2)
        + 12 * np.exp(-0.5 * ((i - 300) / 3) ** 2)
    )
    p = d.pick_events(ratio, on_db=8, off_db=3, prominence_db=2, min_separation=20)
    assert len(p) == 1
    q = d.split_picks(p, ratio, sharp, on_db=8, sharp_on_db=16, prominence_db=6, min_separation=10)
    assert list(q.peak) == [170, 215]
    cut = 170 + int(np.argmin(sharp[170:216]))
    assert list(q.stop) == [cut, p.stop[0]] and list(q.start) == [p.start[0], cut]
    np.testing.assert_allclose(q.ratio_db, ratio[[170, 215]])
    # closer than the separation: the larger survives, the pick stays one
    q2 = d.split_picks(p, ratio, sharp, on_db=8, sharp_on_db=16, prominence_db=6, min_separation=60)
    assert list(q2.peak) == list(p.peak)


def test_envelope_power_of_a_tone_and_blocks_join():
    t = np.arange(200000) / FS
    y = 3.0 * np.sin(2 * np.pi * 1500 * t)
    e = d.envelope_power(y, FS, smooth_s=1e-4, block=1 << 14, pad=4096)
    # the squared envelope of A sin is A^2, without the 2 f ripple of y^2
    np.testing.assert_allclose(e[5000:-5000], 9.0, rtol=1e-3)
    rng = np.random.default_rng(12)
    from slapsig.signal.filters import bandpass

    z = bandpass(rng.normal(size=100000), FS)
    one = d.envelope_power(z, FS, smooth_s=0, block=1 << 20)
    blocks = d.envelope_power(z, FS, smooth_s=0, block=1 << 13, pad=4096)
    # the record's own ends differ (one transform wraps around, the blocks do not); the seams do not
    inner = slice(4096, -4096)
    np.testing.assert_allclose(blocks[inner], one[inner], rtol=0, atol=5e-3 * np.mean(one))


def test_weak_slap_just_before_a_strong_one_is_its_own_event():
    # as on the demo's ATS accelerometer: an ATS slap, then 1.4 ms later a TS
    # slap 8 dB louder on its own side and 8 dB weaker on the ATS, each seen
    # on the other side at 0.4 of the amplitude 0.15 ms later
    from test_events_synthetic import KnownAngle

    rng = np.random.default_rng(13)
    n = int(0.4 * FS)
    t = np.arange(n) / FS
    ca = KnownAngle(t, 3500 * 6.0 * t)
    x = rng.normal(0, 0.5, (2, n))
    truth = []
    for c in range(10):
        t1 = (720 * c + 100.0) / (3500 * 6.0)
        if t1 > t[-1] - 0.01:
            continue
        for t_on, side, f, a in ((t1, 1, 1800.0, 20.0), (t1 + 1.4e-3, 0, 2400.0, 50.0)):
            for k, scale, delay in ((side, 1.0, 0.0), (1 - side, 0.4, 0.15e-3)):
                m = t >= t_on + delay
                tt = t[m] - t_on - delay
                x[k, m] += scale * a * np.exp(-tt / 0.4e-3) * np.sin(2 * np.pi * f * tt)
            truth.append((t_on, "TS" if side == 0 else "ATS"))
    rec = Recording(
        (
            Channel.from_array(x[0], FS, "acc_ts", role="acceleration", side="TS"),
            Channel.from_array(x[1], FS, "acc_ats", role="acceleration", side="ATS"),
        )
    )
    ev = detect(rec, ca).events
    assert len(ev) == len(truth)
    for (t_on, side), (_, r) in zip(truth, ev.iterrows(), strict=True):
        assert abs(r.time_s - t_on) < 0.05e-3
        assert r.side == side
    # without the split the weak slap merges into the strong one
    assert len(detect(rec, ca, split=False).events) < len(truth)
