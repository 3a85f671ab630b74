"""slapsig.synthetic checked on physics: the ringing's frequency and damping,
the bursts against the continuous-time response, each event's SNR by an
independent computation, the other side's delay and ratio, the acoustic
delay, the speed profile, the encoder read back through slapsig's reader,
the events' recurrence, and written files round-tripping."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest
import scipy.signal as sps
from nptdms import TdmsFile

import slapsig
from model.spec import load_engine
from slapsig.crank.angle import crank_angle
from slapsig.errors import SignalError, SlapsigError
from slapsig.signal.filters import design_bandpass
from slapsig.synthetic import CASE_FILES, EngineSignalSpec, case_matrix, generate, write_case
from slapsig.validate.reference import read_events

QUIET = dict(tones=(), combustion_peak=0.0, combustion_noise=0.0, mains_v=0.0, valves=(), knock_fraction=0.0)


def analytic_burst(t: np.ndarray, t0: float, rise: float, f: float, zeta: float, a: float) -> np.ndarray:
    """The continuous response of one mode to the half-sine impact, written out here
    (convolution of f(tau) = pi/(2T) sin(pi tau/T) with a e^(-sigma t) sin(omega_d t))."""
    wn = 2 * np.pi * f
    s = -zeta * wn + 1j * wn * np.sqrt(1 - zeta**2)
    b = np.pi / rise
    tau = t - t0
    u = np.clip(tau, 0.0, rise)
    partial = (np.exp(-s * u) * (-s * np.sin(b * u) - b * np.cos(b * u)) + b) / (s * s + b * b)
    y = a * (np.exp(s * np.clip(tau, 0.0, None)) * (np.pi / (2 * rise)) * partial).imag
    return np.where(tau >= 0.0, y, 0.0)


def zero_phase_bandpass_fft(x: np.ndarray, fs: float, band=(450.0, 3500.0)) -> np.ndarray:
    """The band-pass as its frequency response: |H(f)|^2 of the design's one pass,
    applied by FFT (not the time-domain sosfiltfilt the generator uses)."""
    n = int(2 ** np.ceil(np.log2(2 * x.size)))
    f = np.fft.rfftfreq(n, 1 / fs)
    _, h = sps.sosfreqz(design_bandpass(fs, *band).sos, worN=f, fs=fs)
    return np.fft.irfft(np.fft.rfft(x, n) * np.abs(h) ** 2, n)[: x.size]


def single_event(f: float, zeta: float, **kw) -> slapsig.synthetic.SyntheticRecording:
    """One slap (TS, 90 deg of cycle 0) exciting one mode, nothing else but faint noise."""
    opts = dict(
        duration_s=0.3,
        seed=1,
        rpm=1500.0,
        start_deg=0.0,
        n_block_modes=1,
        mode_band_hz=(f, f),
        damping=(zeta, zeta),
        modes_per_event=(1, 1),
        rise_time_s=(1.5e-4, 1.5e-4),
        snr_db=60.0,
        **QUIET,
    )
    opts.update(kw)
    given = pd.DataFrame({"cycle": [0], "crank_deg": [90.0], "side": ["TS"], "amplitude": [10.0]})
    return generate(EngineSignalSpec(**opts), events=given)


@pytest.mark.parametrize(("f", "zeta"), [(850.0, 0.01), (1800.0, 0.03), (3100.0, 0.06)])
def test_ringing_has_the_modal_frequency_and_damping(f, zeta):
    rec = single_event(f, zeta)
    x = rec.components["acc_ts"]["events"]
    t0 = float(rec.events["time_s"].iloc[0])
    sigma = zeta * 2 * np.pi * f
    i0 = int((t0 + 1e-3) * rec.fs)
    seg = x[i0:]
    z = sps.hilbert(seg)
    tt = np.arange(seg.size) / rec.fs
    # fit over 0.5-3.5 time constants (away from the Hilbert transform's edges)
    m = (tt > 0.5 / sigma) & (tt < min(3.5 / sigma, tt[-1] * 0.6))
    slope = np.polyfit(tt[m], np.log(np.abs(z[m])), 1)[0]
    omega = np.polyfit(tt[m], np.unwrap(np.angle(z[m])), 1)[0]
    zeta_fit = -slope / (2 * np.pi * f)
    f_d = f * np.sqrt(1 - zeta**2)
    assert omega / (2 * np.pi) == pytest.approx(f_d, rel=1e-3)
    assert zeta_fit == pytest.approx(zeta, rel=0.02)
    # the amplitude is the burst's peak on its own side, and it rings as long as the damping says
    assert np.abs(x).max() == pytest.approx(10.0, rel=1e-6)
    ring_ms = 1e3 * np.log(10.0) / sigma
    assert rec.events["duration_ms"].iloc[0] == pytest.approx(ring_ms, rel=1e-9)


def test_bursts_equal_the_continuous_response():
    rec = generate(EngineSignalSpec(duration_s=0.5, seed=4, rpm=3000.0, **{**QUIET, "valves": ("EVC", "IVC")}))
    t = rec.t
    for chan in ("acc_ts", "acc_ats"):
        x = rec.components[chan]["events"]
        y = np.zeros_like(x)
        for r in rec.modes[rec.modes["channel"] == chan].itertuples():
            y += analytic_burst(t, r.onset_s, r.rise_s, r.f_hz, r.zeta, r.amplitude)
        late = t > 0.2  # the pre-roll's events (not in the truth) have died away
        impact = np.zeros(t.size, dtype=bool)
        for on, rise in zip(rec.modes["onset_s"], rec.modes["rise_s"], strict=True):
            impact[int(on * rec.fs) : int((on + rise) * rec.fs) + 2] = True
        err = np.abs(x - y)
        assert err[late & ~impact].max() < 1e-6 * np.abs(x).max()  # the ringing: exact
        assert err[late].max() < 0.01 * np.abs(x).max()  # during an impact: the sampled pulse, O((w/fs)^2)


def test_snr_of_each_event_by_an_independent_computation():
    spec = EngineSignalSpec(duration_s=0.6, seed=11, rpm=2500.0, snr_db=9.0)
    rec = generate(spec)
    fs = rec.fs
    rms = {c: float(np.std(zero_phase_bandpass_fft(rec.components[c]["noise"], fs))) for c in ("acc_ts", "acc_ats")}
    assert rms["acc_ts"] == pytest.approx(rec.noise_inband_rms["acc_ts"], rel=0.01)
    errs, amp_errs = [], []
    for i, ev in rec.events.iterrows():
        chan = "acc_ats" if ev["side"] == "ATS" else "acc_ts"
        rows = rec.modes[(rec.modes["event"] == i) & (rec.modes["channel"] == chan)]
        t = ev["time_s"] + np.arange(int(-0.02 * fs), int(0.15 * fs)) / fs
        burst = sum(analytic_burst(t, r.onset_s, r.rise_s, r.f_hz, r.zeta, r.amplitude) for r in rows.itertuples())
        peak = np.abs(zero_phase_bandpass_fft(burst, fs)).max()
        errs.append(20 * np.log10(peak / rms[chan]) - ev["snr_db"])
        amp_errs.append(np.abs(burst).max() / ev["amplitude"] - 1)
    assert len(errs) > 30
    assert np.max(np.abs(errs)) < 1.0  # the requirement; in practice about 0.05 dB
    assert np.max(np.abs(errs)) < 0.2
    assert np.max(np.abs(amp_errs)) < 0.01
    assert rec.events["snr_db"].median() == pytest.approx(9.0, abs=0.01)
    # the bins of the benchmark are populated: events spread over about +-9 dB around the median
    assert rec.events["snr_db"].min() < 6.0 and rec.events["snr_db"].max() > 12.0


def test_other_side_sees_the_burst_later_and_weaker():
    rec = single_event(1500.0, 0.03, cross_delay_s=0.2e-3, cross_ratio=0.4)
    ts, ats = rec.components["acc_ts"]["events"], rec.components["acc_ats"]["events"]
    n = ts.size
    f = np.fft.rfftfreq(n, 1 / rec.fs)
    shifted = np.fft.irfft(np.fft.rfft(ts) * np.exp(-2j * np.pi * f * 0.2e-3), n)
    sign = np.sign(np.dot(shifted, ats))
    # equal up to the sampled impact (its samples fall elsewhere on the delayed pulse)
    assert np.abs(ats - sign * 0.4 * shifted).max() < 0.01 * np.abs(ats).max()
    assert np.abs(ats).max() / np.abs(ts).max() == pytest.approx(0.4, rel=0.01)
    # the truth onset is the source side's
    assert rec.events["side"].iloc[0] == "TS"
    first = np.flatnonzero(np.abs(ats) > 1e-9)[0] / rec.fs
    assert first == pytest.approx(rec.events["time_s"].iloc[0] + 0.2e-3, abs=1.5 / rec.fs)


def test_microphone_hears_the_event_after_the_acoustic_delay():
    rec = single_event(1500.0, 0.03)
    d = load_engine(rec.spec.engine).structure.microphone_distance
    acc = rec.components["acc_ts"]["events"]
    mic = rec.si["mic_ts"]
    lag = sps.correlation_lags(mic.size, acc.size)
    xc = sps.correlate(mic, acc)
    best = lag[np.argmax(np.abs(xc))] / rec.fs
    assert best == pytest.approx(d / 343.0, abs=0.1e-3)
    # nothing arrives before the sound could
    t0 = rec.events["time_s"].iloc[0]
    i_arr = int((t0 + d / 343.0) * rec.fs) - 3
    assert np.abs(mic[: i_arr - 10]).max() < 0.02 * np.abs(mic).max()


def test_speed_profile_has_the_asked_fluctuation():
    spec = EngineSignalSpec(
        duration_s=1.0,
        rpm=4200.0,
        speed_fluctuation=0.025,
        firing_fluctuation=0.01,
        cycle_variation=0.0,
        fluctuation_variation=0.0,
        **QUIET,
    )
    rec = generate(spec)
    th = np.radians(rec.crank_deg)
    w = rec.motion.speed_rpm(rec.t) / spec.rpm
    basis = np.column_stack([np.ones_like(th), np.sin(th), np.cos(th), np.sin(th / 2), np.cos(th / 2)])
    c = np.linalg.lstsq(basis, w, rcond=None)[0]
    assert c[0] == pytest.approx(1.0, abs=1e-6)
    assert np.hypot(c[1], c[2]) == pytest.approx(0.025, rel=1e-4)
    assert np.hypot(c[3], c[4]) == pytest.approx(0.01, rel=1e-4)
    phi = np.degrees(np.arctan2(c[4], c[3]))  # c3 sin + c4 cos = A sin(th/2 + phi): peak at th = 2 (90 - phi)
    assert np.mod(2 * (90.0 - phi), 720.0) == pytest.approx(100.0, abs=0.1)
    # and with cycle-to-cycle variation the cycles' mean speeds scatter by about that much
    rec2 = generate(dataclasses.replace(spec, duration_s=4.0, cycle_variation=0.004, seed=2))
    k = np.floor(rec2.crank_deg / 720).astype(int)
    t_cyc = pd.Series(rec2.t).groupby(k).agg(["min", "max"]).iloc[1:-1]
    mean_rpm = 120.0 / (t_cyc["max"] - t_cyc["min"])
    assert 0.001 < np.std(mean_rpm / spec.rpm) < 0.01


@pytest.mark.parametrize(
    ("missing", "rpm", "fluct"), [(0, 1500.0, 0.03), (0, 6000.0, 0.03), (2, 2500.0, 0.02), (2, 5000.0, 0.01)]
)
def test_encoder_decodes_to_the_true_angle_through_slapsig(tmp_path, missing, rpm, fluct):
    spec = EngineSignalSpec(
        duration_s=0.5, rpm=rpm, speed_fluctuation=fluct, missing_teeth=missing, tdc_offset_deg=12.0, seed=7
    )
    rec = generate(spec)
    paths = write_case(rec, tmp_path / "case")
    read = slapsig.read(paths["recording"], paths["channels"])
    ca = crank_angle(read)
    assert ca.method == "encoder" and ca.tdc_source == "given"
    err = ca.angle(rec.t) - rec.crank_deg
    assert np.abs(err).max() < 0.2


def test_pressure_follows_the_crank_angle(tmp_path):
    # without the tdc offset in the map slapsig finds firing TDC from the pressure; with a clean
    # pressure channel (no hum, no noise) it lands on the generator's TDC
    spec = EngineSignalSpec(
        duration_s=0.6, rpm=3000.0, write_tdc_offset=False, tdc_offset_deg=77.0, mains_v=0.0, pressure_noise_bar=0.0
    )
    rec = generate(spec)
    paths = write_case(rec, tmp_path / "case")
    ca = crank_angle(slapsig.read(paths["recording"], paths["channels"]))
    assert ca.tdc_source == "pressure"
    assert np.median(np.abs(ca.angle(rec.t) - rec.crank_deg)) < 1.0
    # the peak pressure comes 10-20 deg after firing TDC in every cycle
    k = np.floor(rec.crank_deg / 720)
    for c in np.unique(k)[1:-1]:
        sel = k == c
        assert 10.0 < rec.crank_deg[sel][np.argmax(rec.si["pressure"][sel])] - 720 * c < 20.0


def test_events_recur_at_fixed_angles_with_jitter_and_amplitude_variation():
    spec = EngineSignalSpec(duration_s=2.4, rpm=3000.0, seed=5, n_slaps=7, min_gap_s=1.2e-3)
    rec = generate(spec)
    ev = rec.events
    n_full = ev.groupby("cycle").size().iloc[1:-1]
    assert set(n_full) == {7 + 4}
    spread = ev.groupby("klass")["crank_deg"].std()
    slap = ev.groupby("klass")["kind"].first() == "slap"
    assert spread[slap].mean() == pytest.approx(0.5, rel=0.25)
    assert spread[~slap].mean() == pytest.approx(0.3, rel=0.25)
    ratio = ev.groupby("klass")["amplitude"].agg(lambda a: a.max() / a.min())
    assert ratio.max() <= 1.3 / 0.7 + 1e-9 and ratio.min() > 1.3
    timing = load_engine(spec.engine).valves.as_dict()
    valve_angles = ev[ev["kind"] == "valve"].groupby("name")["crank_deg"].mean()
    for name, a in valve_angles.items():
        assert a == pytest.approx(timing[name], abs=0.3)
    nominal = np.sort(ev.groupby("klass")["crank_deg"].median().to_numpy())
    gaps = np.diff(np.append(nominal, nominal[0] + 720.0))
    gap_deg = spec.min_gap_s * spec.rpm * 6
    assert gaps.min() == pytest.approx(gap_deg, abs=0.6)  # the closest pair, up to the medians' jitter
    # slaps come from either side and ring past the next event
    assert set(ev.loc[ev["kind"] == "slap", "side"]) <= {"TS", "ATS"}
    assert (ev.loc[ev["kind"] == "valve", "side"] == "both").all()


def test_given_events_are_placed_as_given():
    given = pd.DataFrame(
        {
            "cycle": [0, 0, 1, 2, 2],
            "crank_deg": [15.0, 370.5, 16.2, 14.1, 700.0],
            "side": ["TS", "ATS", "TS", "TS", "ATS"],
            "amplitude": [12.0, 8.0, 11.0, 13.0, 6.0],
        }
    )
    rec = generate(EngineSignalSpec(duration_s=0.2, rpm=3000.0, start_deg=0.0, valves=()), events=given)
    got = rec.events[["cycle", "crank_deg", "side", "amplitude"]].reset_index(drop=True)
    pd.testing.assert_frame_equal(got, given, check_dtype=False, rtol=1e-9)
    # the three slaps near 15 deg are one class (same modes), the others their own
    assert rec.events["klass"].nunique() == 3
    with pytest.raises(SignalError, match="side 'both'"):
        generate(EngineSignalSpec(duration_s=0.2), events=given.assign(side="both"))


def test_written_case_round_trips(tmp_path):
    rec = generate(EngineSignalSpec(duration_s=0.3, rpm=3500.0, seed=3, knock_fraction=0.5))
    out = tmp_path / "case"
    paths = write_case(rec, out)
    assert sorted(p.name for p in out.iterdir()) == sorted(CASE_FILES)
    tdms = TdmsFile.read(paths["recording"])
    for name, (_, _, source) in slapsig.synthetic.CHANNELS.items():
        np.testing.assert_array_equal(tdms["Measurement"][source][:], rec.volts[name])
    read = slapsig.read(paths["recording"], paths["channels"])
    memory = rec.recording()  # the same recording without files
    assert [c.name for c in memory] == [c.name for c in read]
    assert memory["encoder"].info.encoder == read["encoder"].info.encoder
    for ch in read:
        np.testing.assert_allclose(ch.read(), rec.calibrated(ch.name), rtol=1e-12, atol=0)
        np.testing.assert_array_equal(memory[ch.name].read(), rec.calibrated(ch.name))
        assert ch.role == slapsig.synthetic.CHANNELS[ch.name][0]
        assert ch.side == slapsig.synthetic.CHANNELS[ch.name][1]
    # calibrated SI = the physical signal plus the mains pickup (float32 volts)
    acc = read["acc_ts"].read()
    assert np.abs(acc - rec.si["acc_ts"]).max() < 3 * rec.spec.mains_v / 10.2e-3
    truth = read_events(paths["truth"])
    for col in ("cycle", "crank_deg", "time_s", "snr_db", "amplitude"):
        np.testing.assert_allclose(truth[col].to_numpy(dtype=float), rec.events[col].to_numpy(dtype=float))
    assert list(truth["side"]) == list(rec.events["side"])
    top = json.loads(paths["truth"].read_text())
    shared_keys = {"start_deg", "rpm", "fs", "n_cycles", "snr_db", "valve", "index_offset_deg", "ppr", "tone_hz"}
    assert shared_keys | {"knock", "peak_pressure_bar", "events"} <= set(top)
    assert set(top["events"][0]) >= {"cycle", "crank_deg", "time_s", "side", "kind", "amplitude", "snr_db"}
    # an earlier case of the generator is replaced; other people's files are never touched
    write_case(rec, out)
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("keep")
    with pytest.raises(SlapsigError, match="did not write"):
        write_case(rec, other)
    assert (other / "notes.txt").read_text() == "keep" and len(list(other.iterdir())) == 1


def test_seeded_and_independent_streams():
    spec = EngineSignalSpec(duration_s=0.3, seed=21)
    a, b = generate(spec), generate(spec)
    for k in a.volts:
        np.testing.assert_array_equal(a.volts[k], b.volts[k])
    c = generate(dataclasses.replace(spec, knock_fraction=1.0))
    pd.testing.assert_frame_equal(a.events, c.events)  # knock draws from its own stream
    np.testing.assert_array_equal(a.components["acc_ts"]["noise"], c.components["acc_ts"]["noise"])
    d = generate(dataclasses.replace(spec, seed=22))
    assert not np.array_equal(a.volts["acc_ts"], d.volts["acc_ts"])


def test_knock_rings_at_its_frequency_after_peak_pressure():
    rec = generate(EngineSignalSpec(duration_s=0.4, rpm=4000.0, knock_fraction=1.0, knock_hz=6800.0))
    assert rec.truth["knock"] and len(rec.truth["knock_times_s"]) >= 4
    k = rec.components["acc_ts"]["knock"]
    f, p = sps.welch(k, rec.fs, nperseg=4096)
    assert f[np.argmax(p)] == pytest.approx(6800.0, rel=0.01)
    pressure = rec.si["pressure"]
    f, p = sps.welch(pressure - sps.medfilt(pressure, 31), rec.fs, nperseg=4096)
    band = f > 3000
    assert f[band][np.argmax(p[band])] == pytest.approx(6800.0, rel=0.01)
    # each knock starts 3-10 deg after that cycle's peak pressure
    # each knock starts after that cycle's peak pressure (10-20 deg after firing TDC), 3-10 deg later
    for tk in rec.truth["knock_times_s"]:
        assert 13.0 < np.mod(rec.crank_deg[int(tk * rec.fs)], 720.0) < 30.0


def test_bad_parameters_say_what_is_wrong():
    with pytest.raises(SignalError, match="rpm"):
        EngineSignalSpec(rpm=-5.0)
    with pytest.raises(SignalError, match="pulses/rev"):
        EngineSignalSpec(ppr=720, rpm=6000.0)
    with pytest.raises(SignalError, match="modes_per_event"):
        EngineSignalSpec(n_block_modes=2, modes_per_event=(1, 3))
    with pytest.raises(SignalError, match="valves"):
        EngineSignalSpec(valves=("EVO", "XYZ"))
    with pytest.raises(SignalError, match="cannot place"):
        generate(EngineSignalSpec(duration_s=0.1, rpm=6000.0, n_slaps=12, min_gap_s=3e-3))


def test_case_matrix_spans_the_axes():
    cases = list(case_matrix(36, seed=1))
    specs = [s for _, s in cases]
    assert len({n for n, _ in cases}) == 36
    rpm = np.array([s.rpm for s in specs])
    assert rpm.min() < 1700 and rpm.max() > 5800
    snr = np.array([s.snr_db for s in specs])
    assert snr.min() < 1.0 and snr.max() > 24.0
    per_cycle = {s.n_slaps + len(s.valves) for s in specs}
    assert per_cycle == set(range(4, 13))
    assert {s.modes_per_event[1] for s in specs} == {1, 2, 3, 4}
    assert min(s.damping[0] for s in specs) < 0.012 and max(s.damping[1] for s in specs) > 0.055
    assert min(s.min_gap_s for s in specs) < 1.1e-3
    assert {len(s.tones) for s in specs} == {0, 1, 2, 3}
    assert {s.knock_fraction > 0 for s in specs} == {True, False}
    assert {s.missing_teeth for s in specs} == {0, 2}
    assert max(s.speed_fluctuation for s in specs) > 0.028
    assert [n for n, _ in case_matrix(36, seed=1)] == [n for n, _ in cases]  # seeded
    # the hardest corners generate: the fastest case and the one with most events per cycle
    fastest = specs[int(np.argmax(rpm))]
    busiest = max(specs, key=lambda s: (s.n_slaps + len(s.valves), s.rpm))
    for s in (fastest, busiest):
        rec = generate(dataclasses.replace(s, duration_s=min(s.duration_s, 0.2)))
        assert len(rec.events) > 0
