"""Encoder decoding against synthetic pulse trains with known edge angles."""

import re
import warnings

import numpy as np
import pytest
from synth_engine import Motion, encoder_signal, index_signal

from slapsig import Channel
from slapsig.crank.encoder import decode, threshold_edges, tooth_kinematics
from slapsig.errors import ChannelError, EncoderError
from slapsig.io.recording import EncoderInfo

FS = 51200.0
T = np.arange(0.0, 0.25, 1.0 / FS)
STEADY = Motion(rpm=3500.0)
FLUCT = Motion(rpm=3500.0, fluct=((0.05, 1.0, 0.3), (0.03, 2.0, 1.0)))


def _edge_error(motion, dec, ref_deg):
    """Decoded shaft angle of each edge minus the true one (the reference mark at ref_deg)."""
    return dec.angle_deg + ref_deg - motion.theta(dec.edge_times)


def test_threshold_edges_subsample_and_hysteresis():
    fs, f = 10000.0, 37.3
    t = np.arange(0, 0.5, 1 / fs)
    rng = np.random.default_rng(1)
    x = np.sin(2 * np.pi * f * t) + rng.normal(0, 0.02, t.size)  # noise chatters around 0
    e = threshold_edges(x, fs, hysteresis=0.2)
    k = np.arange(1, int(0.5 * f) + 1)
    truth = k / f  # rising zero crossings
    truth = truth[truth < t[-1]]
    assert e.times.size == truth.size  # one edge per period despite the noise
    # sub-sample accuracy: noise/slope = 0.02/(2 pi f) s ~ 8.5e-5 s; sample period 1e-4 s
    assert np.abs(e.times - truth).max() < 4e-4
    assert np.abs(e.times - truth).std() < 1e-4
    clean = threshold_edges(np.sin(2 * np.pi * f * t), fs)
    mid = 0.5 * (clean.low + clean.high)  # the edge is the crossing of the mid level
    at_mid = truth + np.arcsin(mid) / (2 * np.pi * f)
    assert np.abs(clean.times - at_mid).max() < 1e-3 / fs  # linear interpolation of a slow sine
    assert e.low == pytest.approx(-0.70, abs=0.05) and e.high == pytest.approx(0.70, abs=0.05)


def test_plain_encoder_with_index_constant_speed():
    x = encoder_signal(STEADY, T, 60)
    idx = index_signal(STEADY, T, 100.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a clean train decodes without any warning
        dec = decode(x, FS, 60, index=idx)
    assert dec.reference == "index" and dec.n_missing == 0 and dec.n_extra == 0
    err = _edge_error(STEADY, dec, 100.0)
    assert np.abs(err).max() < 0.03
    assert dec.mean_speed_rpm == pytest.approx(3500.0, rel=1e-4)
    # the reference times are the index edges, one per revolution
    np.testing.assert_allclose(STEADY.theta(dec.reference_times) % 360.0, 100.0, atol=0.02)
    assert np.all(np.diff(dec.revolution) >= 0) and set(np.unique(dec.tooth)) <= set(range(60))


@pytest.mark.parametrize("missing", [2, 3])
def test_missing_tooth_wheel_reference_is_the_gap(missing):
    x = encoder_signal(FLUCT, T, 60, missing_teeth=missing)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the gap is the wheel's, not missing pulses
        dec = decode(x, FS, 60, missing_teeth=missing)
    assert dec.reference == "gap" and dec.n_missing == 0 and dec.n_extra == 0
    # teeth 0 .. missing-1 are absent: the first edge after the gap is tooth `missing` at 6 * missing deg
    err = _edge_error(FLUCT, dec, 6.0 * missing)
    assert np.abs(err).max() < 0.03
    np.testing.assert_allclose(FLUCT.theta(dec.reference_times) % 360.0, 6.0 * missing, atol=0.03)
    marks = 6.0 * missing + 360.0 * np.arange(20)  # every reference mark within the record
    assert dec.reference_times.size == np.sum((marks > FLUCT.theta(0.0)) & (marks < FLUCT.theta(T[-1])))
    assert np.all(np.isin(np.unique(dec.tooth), np.arange(60 - missing)))
    assert dec.edge_times.size == pytest.approx(FLUCT.theta(T[-1]) / 6.0 * (60 - missing) / 60, abs=60)


def test_60_1_wheel_counts_a_dropped_pulse_apart_from_the_gap():
    x = encoder_signal(STEADY, T, 60, missing_teeth=1, drop=(100,))
    with pytest.warns(UserWarning, match="repaired 1 missing"):
        dec = decode(x, FS, 60, missing_teeth=1)
    assert dec.reference == "gap" and dec.n_missing == 1
    assert np.abs(_edge_error(STEADY, dec, 6.0)).max() < 0.03


def test_channel_brings_rate_start_and_wheel():
    x = encoder_signal(STEADY, T, 60, missing_teeth=2)
    ch = Channel.from_array(x, FS, "crank", role="encoder", t0=5.0, encoder=EncoderInfo(60, 2))
    dec = decode(ch)
    assert dec.pulses_per_rev == 60 and dec.missing_teeth == 2
    assert dec.edge_times[0] > 5.0  # times include the channel's start
    err = dec.angle_deg + 12.0 - STEADY.theta(dec.edge_times - 5.0)
    assert np.abs(err).max() < 0.03


def test_jitter_and_noise_decode_without_repairs():
    x = encoder_signal(FLUCT, T, 60, jitter_deg=0.03, noise=0.2, seed=3)
    dec = decode(x, FS, 60, index=index_signal(FLUCT, T, 100.0))
    assert dec.n_missing == 0 and dec.n_extra == 0
    err = _edge_error(FLUCT, dec, 100.0)
    err -= err.mean()  # the index sits on a jittered tooth scale
    # tooth jitter 0.03 deg plus the noise's timing error (~0.03 deg)
    assert 0.02 < err.std() < 0.07


def test_two_missing_and_one_extra_pulse_repaired_with_warning():
    x = encoder_signal(FLUCT, T, 60, drop=(100, 205), extra=(300,))
    with pytest.warns(UserWarning, match="repaired 2 missing and 1 extra"):
        dec = decode(x, FS, 60, index=index_signal(FLUCT, T, 100.0))
    assert (dec.n_missing, dec.n_extra) == (2, 1)
    kinds = sorted((r.kind, r.count) for r in dec.repairs)
    assert kinds == [("extra", 1), ("missing", 1), ("missing", 1)]
    # repaired where they were: the edge after each dropped tooth, the spike in tooth 300
    t_drop = FLUCT.time_of(np.array([101.0, 206.0]) * 6.0)
    got = np.sort([r.time_s for r in dec.repairs if r.kind == "missing"])
    np.testing.assert_allclose(got, t_drop, atol=2 / FS)
    t_extra = FLUCT.time_of(np.array([300.75 * 6.0]))[0]
    assert abs([r.time_s for r in dec.repairs if r.kind == "extra"][0] - t_extra) < 2 / FS
    assert np.abs(_edge_error(FLUCT, dec, 100.0)).max() < 0.03
    assert any("missing" in w for w in dec.warnings)


def test_thirty_percent_missing_refused_with_count_and_times():
    rng = np.random.default_rng(7)
    n_teeth = int(STEADY.theta(T[-1]) / 6.0)
    drop = tuple(int(k) for k in rng.choice(np.arange(5, n_teeth - 5), size=int(0.3 * n_teeth), replace=False))
    x = encoder_signal(STEADY, T, 60, drop=drop)
    with pytest.raises(EncoderError, match=r"missing.*t = \d") as exc:
        decode(x, FS, 60, index=index_signal(STEADY, T, 100.0))
    msg = str(exc.value)
    n_missing = int(msg.split(": ")[1].split(" missing")[0])
    # at such rates the local speed estimate itself is disturbed: the count is approximate
    assert abs(n_missing - len(drop)) <= 0.15 * len(drop)
    assert "\n" not in msg


def test_index_disagreeing_with_pulses_per_rev_is_refused():
    x = encoder_signal(STEADY, T, 60)
    with pytest.raises(
        EncoderError,
        match=r"index pulses 60, 60, 60, 60, 60 and \d+ more encoder teeth apart "
        r"\(typically 60\).*not a multiple of pulses_per_rev = 50",
    ):
        decode(x, FS, 50, index=index_signal(STEADY, T, 100.0))
    # a spurious index pulse half a revolution after a true one: named with its spacing and time
    idx = index_signal(STEADY, T, 100.0)
    t_spur = STEADY.time_of(np.array([100.0 + 360.0 * 3 + 180.0]))[0]
    k = int(round(t_spur * FS))
    idx[k : k + 10] = idx.max()
    with pytest.raises(EncoderError) as exc:
        decode(x, FS, 60, index=idx)
    msg = str(exc.value)
    assert re.search(r"index pulses (29\.9\d|30), (30\.0\d|30) encoder teeth apart \(typically 60\)", msg), msg
    first = float(msg.split("ending at t = ")[1].split(",")[0])
    assert abs(first - t_spur) < 2 / FS  # where the spurious pulse is


def test_flat_channel_and_unknown_wheel_are_refused():
    with pytest.raises(EncoderError, match="flat"):
        decode(np.zeros(1000), FS, 60)
    ch = Channel.from_array(encoder_signal(STEADY, T, 60), FS, "enc", role="encoder")
    with pytest.raises(ChannelError, match="pulses_per_rev"):
        decode(ch)
    with pytest.raises(EncoderError, match="no gap"):
        decode(encoder_signal(STEADY, T, 60), FS, 60, missing_teeth=2)


def test_no_reference_warns_and_counts_from_first_pulse():
    with pytest.warns(UserWarning, match="no reference mark"):
        dec = decode(encoder_signal(STEADY, T, 60), FS, 60)
    assert dec.reference == "none" and dec.position[0] == 0.0


def test_tooth_kinematics_speed_and_acceleration():
    m = Motion(rpm=3500.0, fluct=((0.05, 1.0, 0.3), (0.03, 2.0, 1.0), (0.01, 6.0, 0.0)))
    dec = decode(encoder_signal(m, T, 60, missing_teeth=2), FS, 60, missing_teeth=2)
    kin = tooth_kinematics(dec)
    inner = slice(20, -20)  # Savitzky-Golay end effects
    w_true = m.speed_rad_s(kin.time_s)[inner]
    a_true = m.accel_rad_s2(kin.time_s)[inner]
    assert np.abs(kin.speed_rad_s[inner] / w_true - 1).max() < 0.005
    assert np.sqrt(np.mean((kin.accel_rad_s2[inner] - a_true) ** 2)) < 0.15 * a_true.std()
    # the gap positions are filled: one time per tooth position
    assert kin.time_s.size == int(round(dec.position[-1] - dec.position[0])) + 1
    np.testing.assert_allclose(np.diff(kin.angle_deg), 6.0)


def test_long_train_is_vectorised():
    # 2.5 million samples (about 50 s at 51.2 kHz would be 2.6 M): must decode in seconds, not minutes
    t = np.arange(0.0, 2.5e6) / FS
    dec = decode(encoder_signal(STEADY, t, 60, missing_teeth=2), FS, 60, missing_teeth=2)
    assert dec.edge_times.size == pytest.approx(STEADY.theta(t[-1]) / 6.0 * 58 / 60, abs=60)


def test_order_statistics_exact_block_wise():
    from slapsig.crank.encoder import order_statistics

    rng = np.random.default_rng(7)
    cases = [
        rng.normal(size=200_000),  # more samples than are kept: narrowed by histograms
        np.where(rng.random(150_000) < 0.3, 5.0, 0.0),  # two values only, many duplicates
        np.round(rng.normal(size=120_000), 2),  # quantised
        np.concatenate([np.full(100_000, 1.0), 1.0 + np.spacing(1.0) * np.arange(1, 4)]),  # ulp-close values
        rng.normal(size=17),
    ]
    for x in cases:
        ranks = [0, 1, x.size // 3, x.size // 2, x.size - 2, x.size - 1]
        got = order_statistics(lambda a, b, x=x: x[a:b], x.size, ranks, lo=x.min(), hi=x.max(), block=7919)
        srt = np.sort(x)
        assert [got[k] for k in ranks] == [srt[k] for k in ranks]


def test_levels_and_edges_block_wise_equal_numpy_one_shot():
    x = encoder_signal(FLUCT, T, 60) + np.random.default_rng(3).normal(0.0, 0.05, T.size)
    # the levels are numpy's medians below and above the mid level of the 0.1/99.9 % percentiles
    p = np.percentile(x, [0.1, 99.9])
    mid0 = 0.5 * (p[0] + p[1])
    ch = Channel.from_array(x, FS, "enc", role="encoder")
    one = threshold_edges(x, FS, block=x.size)
    assert (one.low, one.high) == (np.median(x[x < mid0]), np.median(x[x >= mid0]))
    for block in (2, 1001, 65536):
        e = threshold_edges(ch, block=block)  # a channel read block by block
        np.testing.assert_array_equal(e.times, one.times)
        assert (e.low, e.high, e.thresholds) == (one.low, one.high, one.thresholds)
    # falling edges are the rising edges of the negated train, levels and thresholds mirrored
    fall = threshold_edges(ch, edge="falling", block=1001)
    neg = threshold_edges(-x, FS)
    np.testing.assert_array_equal(fall.times, neg.times)
    assert (fall.low, fall.high) == (-neg.high, -neg.low)


# ---------------------------------------------------------------- tooth pitch
def _imperfect_wheel(motion, t, ppr=60, missing=2, gap_error=0.09, tooth_sd=0.003, seed=3):
    """A band-limited 0-5 V pulse train of a wheel whose teeth are off their nominal pitch:
    random per-tooth errors and a gap ``gap_error`` longer than its nominal (missing + 1) pitches.
    Returns the signal and each tooth position's true angle within the revolution (deg)."""
    rng = np.random.default_rng(seed)
    nominal = np.r_[missing + 1.0, np.zeros(missing), np.ones(ppr - missing - 1)]
    span = nominal * (1.0 + rng.normal(0.0, tooth_sd, ppr))
    span[0] = (missing + 1.0) * (1.0 + gap_error)
    span[1 : missing + 1] = 0.0
    span *= ppr / span.sum()
    edges = np.concatenate(([0.0], np.cumsum(span)))  # in nominal pitches; tooth k's edge at edges[k]
    starts = np.flatnonzero(nominal > 0)
    theta = motion.theta(t) / (360.0 / ppr)  # shaft angle in nominal pitches
    rev = np.floor(theta / ppr)
    within = theta - rev * ppr
    knots = np.r_[edges[starts], float(ppr)]
    q = rev * ppr + np.interp(within, knots, np.r_[starts, ppr].astype(float))  # tooth phase: integer at an edge
    s = np.sin(2 * np.pi * q)
    absent = np.isin(np.floor(q).astype(np.int64) % ppr, np.arange(1, missing + 1))
    u = np.where(absent, -np.tanh(2.5 * np.abs(s)), np.tanh(2.5 * s))
    return 2.5 + 2.5 * u / np.tanh(2.5), edges[:-1] * (360.0 / ppr), span


def test_tooth_pitch_correction_removes_the_gap_spikes():
    from synth_engine import Motion

    from slapsig.crank.encoder import tooth_kinematics

    fs = 51200.0
    # speed changing +-1 % per cycle and +-0.5 % twice per revolution (synchronous with the wheel)
    motion = Motion(3000.0, theta0_deg=0.0, fluct=((0.01, 1.0, 0.3), (0.005, 4.0, 1.1)))
    t = np.arange(int(0.8 * fs)) / fs  # 40 revolutions
    x, _, span = _imperfect_wheel(motion, t)
    ch = Channel.from_array(x, fs, "enc", role="encoder", encoder=EncoderInfo(60, 2))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        raw = decode(ch, pitch_correction=False)
        dec = decode(ch)
    p = dec.pitch
    assert p.applied and p.n_revolutions >= 35 and p.repeatability > 0.95
    # the decode counts slots from its first edge, the wheel from the tooth before its gap
    # (3 positions before the reference mark)
    learned = np.roll(p.span, int(np.rint(dec.position[0])) + 3)
    assert learned[0] == pytest.approx(span[0], abs=0.01)  # the gap: 3.26 pitches, not 3
    teeth = slice(3, None)
    assert np.corrcoef(learned[teeth], span[teeth])[0, 1] > 0.7  # the teeth's own 0.3 % errors, as learned
    assert p.max_error == pytest.approx(0.085, abs=0.01)
    # the edges at their true angles: 0.43 deg rms off without the correction, a tenth of that with it
    true = motion.theta(dec.edge_times) - motion.theta(dec.reference_times[0])
    rms = [float(np.std((d.angle_deg - true + 180.0) % 360.0 - 180.0)) for d in (raw, dec)]
    assert rms[0] > 0.3 and rms[1] < 0.06, rms
    # the speed: +-8 % spikes at every gap without the correction, under 0.6 % with it
    worst = []
    for d in (raw, dec):
        kin = tooth_kinematics(d)
        rel = kin.speed_rad_s / motion.speed_rad_s(kin.time_s) - 1.0
        worst.append(float(np.max(np.abs(rel[40:-40]))))
    assert worst[0] > 0.05 and worst[1] < 0.006, worst


def test_a_perfect_wheel_is_left_as_it_is():
    from synth_engine import Motion, encoder_signal

    fs = 51200.0
    motion = Motion(3000.0, fluct=((0.01, 1.0, 0.3),))
    t = np.arange(int(0.8 * fs)) / fs
    ch = Channel.from_array(
        encoder_signal(motion, t, 60, missing_teeth=2), fs, "enc", role="encoder", encoder=EncoderInfo(60, 2)
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        dec = decode(ch)
    assert dec.pitch is not None and not dec.pitch.applied and dec.pitch.max_error < 0.005
    assert dec.corrected_position is dec.position


def test_levels_are_those_of_the_pulse_train():
    # EncoderDecode.levels used to stay (0.0, 1.0)
    fs = 20000.0
    t = np.arange(4000) / fs
    x = np.where((t * 1000.0) % 1.0 < 0.5, 4.8, 0.3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        dec = decode(x, fs, 10)
    assert dec.levels == (0.3, 4.8)


def test_sampling_quantisation_that_repeats_every_revolution_is_not_taken_for_the_wheel():
    # a perfect 60-2 wheel as a sharp square wave at exactly 400 samples per revolution: every tooth's edge
    # falls on the same sample phase each revolution, so its +-1/2 sample pattern repeats like a wheel's error
    fs = 20000.0
    t = np.arange(int(0.4 * fs)) / fs
    teeth = 3000.0 * t  # 3000 rpm, 60 teeth
    x = np.where(np.floor(teeth) % 60 >= 58, 0.0, np.where((teeth % 1.0) < 0.5, 5.0, 0.0))
    ch = Channel.from_array(x, fs, "enc", role="encoder", encoder=EncoderInfo(60, 2))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        dec = decode(ch)
    p = dec.pitch
    assert p.repeatability > 0.95 and p.chi2 > 10 * p.dof  # significant and repeatable ...
    assert not p.applied  # ... but within a sample or so: not the wheel's
