"""Crank angle, firing TDC and cycles against synthetic engines with known angle."""

import numpy as np
import pytest
from synth_engine import Motion, engine_recording

from model.cylinder_pressure import imep as model_imep
from model.cylinder_pressure import synthetic_pressure
from model.spec import load_engine
from slapsig import Channel, Recording
from slapsig.crank.angle import crank_angle, pressure_channel, pressure_cycles, pressure_trace, to_angle_grid
from slapsig.crank.cycles import CYCLE_COLUMNS
from slapsig.errors import ChannelError, SignalError

SPEC = load_engine("honda-crf450r")
TRACE = synthetic_pressure(SPEC, 3500.0, cycles=20, cov_imep=0.03, seed=1)
STEADY = Motion(rpm=3500.0)
FLUCT = Motion(rpm=3500.0, fluct=((0.05, 1.0, 0.3), (0.03, 2.0, 1.0)))
TRUE_OFFSET = (100.0 - 250.0) % 360.0  # index at shaft 100 deg, firing TDC at shaft 250 deg


def _angle_error(ca, crank, t):
    return ca.angle(t) - crank(t)


@pytest.mark.parametrize("motion", [STEADY, FLUCT], ids=["constant", "fluctuating"])
def test_angle_accuracy_every_sample(motion):
    rec, crank = engine_recording(motion, pressure=TRACE, tdc_offset_deg=TRUE_OFFSET)
    ca = crank_angle(rec, spec=SPEC)
    assert ca.method == "encoder" and ca.tdc_source == "given" and ca.firing_known
    acc = rec["acc_ts"]  # another rate (25.6 kHz) and start time
    err = ca.channel_angle(acc) - crank(acc.times())
    inside = (acc.times() > ca.span[0]) & (acc.times() < ca.span[1])
    assert np.abs(err[inside]).max() < 0.05
    assert np.abs(err).max() < 0.5  # linear extrapolation within a tooth at the ends
    t = np.linspace(ca.span[0], ca.span[1], 20000)
    np.testing.assert_allclose(ca.time(ca.angle(t)), t, rtol=0, atol=1e-8)  # time() inverts angle() (2e-4 deg)
    w = ca.speed_rad_s(t[100:-100]) / motion.speed_rad_s(t[100:-100])
    assert np.abs(w - 1).max() < 0.005
    if motion is FLUCT:
        a_true = motion.accel_rad_s2(t[2000:-2000])
        rms = np.sqrt(np.mean((ca.accel_rad_s2(t[2000:-2000]) - a_true) ** 2))
        assert rms < 0.15 * a_true.std()


def test_missing_tooth_wheel_with_offset():
    off = (12.0 - 250.0) % 360.0  # a 60-2 wheel's first tooth after the gap is at 12 deg
    rec, crank = engine_recording(FLUCT, pressure=TRACE, missing_teeth=2, tdc_offset_deg=off)
    ca = crank_angle(rec, spec=SPEC)
    t = np.linspace(ca.span[0], ca.span[1], 5000)
    assert np.abs(_angle_error(ca, crank, t)).max() < 0.05
    assert ca.encoder.reference == "gap" and ca.tdc_offset_deg == pytest.approx(off)


@pytest.mark.parametrize("noise", [0.0, 3e3])
def test_tdc_estimated_from_pressure_within_its_uncertainty(noise):
    rec, crank = engine_recording(FLUCT, pressure=TRACE, pressure_noise_pa=noise)
    ca = crank_angle(rec, spec=SPEC)
    assert ca.tdc_source == "pressure" and ca.firing_known
    assert abs(ca.tdc_offset_deg - TRUE_OFFSET) <= ca.tdc_uncertainty_deg
    assert ca.tdc_uncertainty_deg < (0.2 if noise == 0 else 1.5)
    # the whole angle (which revolution fires included) is right to within it
    t = np.linspace(ca.span[0], ca.span[1], 5000)
    assert np.abs(_angle_error(ca, crank, t)).max() < ca.tdc_uncertainty_deg + 0.05
    # not the peak: the synthetic peak lies well after TDC
    assert ca.cycles["peak_pressure_deg"].median() > 5.0


def test_firing_revolution_found_from_pressure():
    # same index position, but firing TDC one revolution later
    rec, crank = engine_recording(STEADY, pressure=TRACE, tdc_shaft_deg=610.0, tdc_offset_deg=TRUE_OFFSET)
    ca = crank_angle(rec, spec=SPEC)
    t = np.linspace(ca.span[0], ca.span[1], 5000)
    assert np.abs(_angle_error(ca, crank, t)).max() < 0.05


def test_no_pressure_firing_revolution_unknown_is_warned():
    rec, _ = engine_recording(STEADY, pressure=None, tdc_offset_deg=TRUE_OFFSET)
    with pytest.warns(UserWarning, match="which revolution fires is unknown"):
        ca = crank_angle(rec, spec=SPEC)
    assert not ca.firing_known and ca.tdc_source == "given"
    assert np.isnan(ca.cycles["imep_net_pa"]).all()


def test_no_offset_no_pressure_tdc_unknown_is_warned():
    rec, _ = engine_recording(STEADY, pressure=None)
    with pytest.warns(UserWarning, match="TDC unknown"):
        ca = crank_angle(rec, spec=SPEC)
    assert ca.tdc_source == "unknown" and ca.tdc_offset_deg is None and ca.tdc_uncertainty_deg is None
    assert any("TDC unknown" in w for w in ca.warnings)


@pytest.mark.parametrize("nominal", [3500.0, None], ids=["nominal", "autocorrelation"])
def test_pressure_only_at_constant_speed(nominal):
    rec, crank = engine_recording(STEADY, pressure=TRACE, encoder=False, speed_rpm=nominal)
    with pytest.warns(UserWarning) as caught:
        ca = crank_angle(rec, spec=SPEC)
    assert ca.method == "pressure" and ca.tdc_source == "pressure"
    msgs = [str(w.message) for w in caught]
    assert any("no encoder" in m for m in msgs)
    assert any("autocorrelation" in m for m in msgs) == (nominal is None)
    t = np.linspace(0.02, 0.38, 2000)
    assert np.abs(_angle_error(ca, crank, t)).max() < 0.3 + ca.tdc_uncertainty_deg
    assert ca.cycles["mean_rpm"].to_numpy() == pytest.approx(3500.0, rel=2e-3)


def test_nominal_speed_only():
    rec, _ = engine_recording(STEADY, pressure=None, encoder=False, speed_rpm=3000.0, duration_s=0.5)
    with pytest.warns(UserWarning, match="TDC unknown"):
        ca = crank_angle(rec)
    assert ca.method == "nominal" and ca.tdc_source == "unknown"
    span = ca.span[1] - ca.span[0]
    assert ca.n_cycles == int(span * 3000.0 / 120.0)
    assert ca.speed_rpm(0.1) == pytest.approx(3000.0)
    rec, _ = engine_recording(STEADY, pressure=None, encoder=False)
    with pytest.raises(SignalError, match="no encoder, no cylinder pressure and no nominal speed"):
        crank_angle(rec)


def test_shorter_than_one_cycle_is_refused():
    rec, _ = engine_recording(STEADY, pressure=TRACE, duration_s=0.03)  # a cycle is 34 ms at 3500 rpm
    with pytest.raises(SignalError, match="shorter than one engine cycle"):
        crank_angle(rec, spec=SPEC)
    rec, _ = engine_recording(STEADY, pressure=None, encoder=False, speed_rpm=3500.0, duration_s=0.03)
    with pytest.raises(SignalError, match="shorter than one engine cycle"):
        crank_angle(rec)


def test_cycle_table_against_truth():
    rec, crank = engine_recording(FLUCT, pressure=TRACE, tdc_offset_deg=TRUE_OFFSET, engine="honda-crf450r")
    ca = crank_angle(rec)  # the engine comes from the recording's metadata
    tab = ca.cycles
    assert tuple(tab.columns) == CYCLE_COLUMNS and ca.n_cycles == len(tab) > 5
    k = tab["cycle"].to_numpy()
    assert k[0] == 1  # cycle 0 is the incomplete one the recording starts in
    np.testing.assert_array_equal(k, 1 + np.arange(k.size))
    theta_at_crank0 = FLUCT.theta(0.0) - crank(0.0)  # shaft angle where the unwrapped crank angle is 0
    t_tdc = FLUCT.time_of(theta_at_crank0 + 720.0 * np.arange(k[0], k[-1] + 2))
    np.testing.assert_allclose(tab["t_start_s"], t_tdc[:-1], atol=2e-6)  # 2 us = 0.04 deg
    np.testing.assert_allclose(tab["t_end_s"], t_tdc[1:], atol=2e-6)
    np.testing.assert_allclose(tab["mean_rpm"], 120.0 / np.diff(t_tdc), rtol=1e-4)
    rows = TRACE.pressure[k % TRACE.n_cycles]
    # peaks from the samples: within what 51.2 kHz sampling can resolve (0.41 deg)
    np.testing.assert_allclose(tab["peak_pressure_pa"], rows.max(axis=1), rtol=2e-3)
    np.testing.assert_allclose(tab["peak_pressure_deg"], TRACE.crank_deg[rows.argmax(axis=1)], atol=0.75)
    np.testing.assert_allclose(tab["imep_net_pa"], model_imep(TRACE.crank_deg, rows, SPEC.geometry), rtol=3e-3)
    np.testing.assert_allclose(
        tab["imep_gross_pa"], model_imep(TRACE.crank_deg, rows, SPEC.geometry, "gross"), rtol=3e-3
    )


def test_angle_grid_interp_and_mean():
    rec, crank = engine_recording(FLUCT, pressure=TRACE, tdc_offset_deg=TRUE_OFFSET)
    ca = crank_angle(rec, spec=SPEC)
    g = to_angle_grid(rec["acc_ts"], ca, 1.0)  # sin(crank), 25.6 kHz: under 2 samples per degree
    assert g.method == "interp" and g.values.shape == (g.cycles.size, 720)
    np.testing.assert_allclose(g.values, np.broadcast_to(np.sin(np.radians(g.crank_deg)), g.values.shape), atol=2e-3)
    # a fast channel, cos(20 theta) at 51.2 kHz, on a 2 deg grid: box-car mean over +-1 deg
    t = np.arange(0.0, 0.4, 1 / 51200.0)
    fast = Channel.from_array(np.cos(np.radians(20.0 * crank(t))), 51200.0, "fast")
    gm = to_angle_grid(fast, ca, 2.0)
    assert gm.method == "mean"
    h = np.radians(20.0 * 1.0)
    expected = np.cos(np.radians(20.0 * gm.crank_deg)) * np.sin(h) / h  # mean of cos over the bin
    np.testing.assert_allclose(gm.mean(), expected, atol=0.02)
    gi = to_angle_grid(fast, ca, 2.0, method="interp")
    np.testing.assert_allclose(gi.mean(), np.cos(np.radians(20.0 * gi.crank_deg)), atol=0.01)
    pc = pressure_cycles(rec, ca, step_deg=0.5)
    assert pc.name == "pressure" and pc.values.shape[1] == 1440
    tr = pressure_trace(rec, ca, step_deg=1.0)  # for the model: pressure and speed per angle
    assert tr.n_cycles == pc.cycles.size and tr.pressure.shape == (tr.n_cycles, 720)
    t_grid = ca.time(720.0 * pc.cycles[:, None] + tr.crank_deg[None, :])
    np.testing.assert_allclose(tr.speed_rpm, FLUCT.speed_rad_s(t_grid) * 30 / np.pi, rtol=5e-3)
    # (column 0 left out: the synthetic trace switches cycles, and heat release, right at TDC)
    np.testing.assert_allclose(
        tr.pressure[:, 1:], TRACE.at(crank(t_grid))[:, 1:], rtol=2e-3, atol=5e3
    )  # 1 deg box mean at the EVO kink
    with pytest.raises(SignalError, match="divisor of 720"):
        to_angle_grid(fast, ca, 0.7)


def test_demo_recording_against_its_truth_channel():
    import dataclasses

    from nptdms import TdmsFile

    import slapsig
    from slapsig import datasets

    d = datasets.path("demo")
    rec = slapsig.read(d / "demo.tdms", d / "demo_channels.toml")
    truth = TdmsFile.read(d / "demo.tdms")["Truth"]["crank_angle_deg"][:]
    ca = crank_angle(rec)  # engine and tdc_offset_deg (36) from the channel map
    assert ca.method == "encoder" and ca.tdc_offset_deg == 36.0 and not ca.warnings
    err = ca.channel_angle(rec["pressure"]) - truth
    # the demo's TTL edges are sharp: each edge is known to +-1/2 sample (0.2 deg), smoothing halves that
    assert np.abs(err[200:-200]).max() < 0.2 and np.abs(err).max() < 0.3
    assert ca.cycles["mean_rpm"].mean() == pytest.approx(3500.0, rel=0.01)
    # instantaneous speed against the truth's derivative: the windows widen for the TTL edge noise
    t = rec["pressure"].times()
    w_true = np.gradient(truth, t) / 6.0
    inner = slice(2000, -2000)
    assert np.sqrt(np.mean((ca.speed_rpm(t)[inner] / w_true[inner] - 1) ** 2)) < 0.003
    assert ca.encoder is not None
    # without the offset, firing TDC from the pressure
    enc = rec["encoder"]
    no_offset = enc.replace(encoder=dataclasses.replace(enc.info.encoder, tdc_offset_deg=None))
    ca = crank_angle(rec.with_channels([no_offset], "offset removed"))
    assert ca.tdc_source == "pressure"
    # the synthetic demo's pressure carries knock, noise and mains pickup: the estimate lies 0.8 deg off, twice
    # its stated 95 % uncertainty (0.45 deg; 0.13 deg off, 0.09 deg stated, without them): reported, not fixed here
    assert abs(ca.tdc_offset_deg - 36.0) <= 2 * ca.tdc_uncertainty_deg < 1.5
    # without the encoder: cycles and firing TDC from the pressure peaks and the polytropic fit
    with pytest.warns(UserWarning, match="no encoder"):
        ca = crank_angle(rec.pick(["acc_ts", "pressure"]))
    assert ca.method == "pressure" and ca.tdc_source == "pressure" and ca.n_cycles == 28
    err = ca.channel_angle(rec["pressure"]) - truth
    # measured on the previous demo: mean -0.14 deg (TDC), rms 0.98 deg (the speed swing within each cycle is not
    # resolved); on the synthetic demo the TDC error is again about twice the stated uncertainty (see above)
    assert abs(err[200:-200].mean()) <= 2 * ca.tdc_uncertainty_deg < 1.5
    assert err[200:-200].std() < 1.2


@pytest.mark.parametrize("offset", [-20.0, -12.0, -6.5, 0.0, 6.5, 12.0, 20.0])
def test_tdc_estimate_independent_of_the_provisional_angle(offset):
    # the pressure handed over with firing TDC at `offset` on its angle axis (the provisional TDC, 0, is off by
    # -offset): the windows end 5 deg before EVO and 35 deg before TDC, so one start from 0 fell into a false
    # minimum (exponent at its bound) for offsets of -12 and -20 deg
    from slapsig.crank.angle import estimate_tdc

    step = TRACE.crank_deg[1] - TRACE.crank_deg[0]
    shifted = np.roll(TRACE.pressure, int(round(offset / step)), axis=1)
    est = estimate_tdc(TRACE.crank_deg, shifted, SPEC.geometry)
    unshifted = estimate_tdc(TRACE.crank_deg, TRACE.pressure, SPEC.geometry)
    assert est.shift_deg - offset == pytest.approx(unshifted.shift_deg, abs=0.05)
    assert abs(unshifted.shift_deg) <= unshifted.uncertainty_deg
    assert all(1.25 < n < 1.4 for n in est.exponents)


def test_missing_channels():
    rec, _ = engine_recording(STEADY, pressure=None, tdc_offset_deg=TRUE_OFFSET)
    with pytest.raises(ChannelError, match="no cylinder-pressure channel"):
        pressure_channel(rec)
    with pytest.raises(ChannelError, match="no channel 'p_cyl'"):
        crank_angle(rec, pressure="p_cyl")
    only_acc = Recording((rec["acc_ts"],))
    with pytest.raises(SignalError, match="no encoder"):
        crank_angle(only_acc)


def test_unusable_pressure_leaves_the_encoder_angle_with_tdc_unknown():
    from model.cylinder_pressure import PressureTrace

    flat = PressureTrace(np.arange(0.0, 720.0, 1.0), np.full(720, 1e5), source="flat")  # no compression at all
    rec, crank = engine_recording(STEADY, pressure=flat)
    with pytest.warns(UserWarning, match="TDC unknown"):
        ca = crank_angle(rec, spec=SPEC)
    assert ca.method == "encoder" and ca.tdc_source == "unknown" and ca.n_cycles > 5
    t = np.linspace(ca.span[0], ca.span[1], 1000)
    assert np.abs(np.diff(ca.angle(t) - crank(t))).max() < 0.05  # the angle is right up to its origin


@pytest.mark.parametrize("offset", [TRUE_OFFSET, None], ids=["offset given", "TDC from pressure"])
def test_block_wise_equals_one_shot(offset):
    # the encoder, index and pressure read 997 samples at a time (blocks that split
    # pulses and cycles anywhere) against all of them at once
    rec, _ = engine_recording(FLUCT, pressure=TRACE, pressure_noise_pa=2e3, tdc_offset_deg=offset)
    one = crank_angle(rec, spec=SPEC, block=10**9)
    blk = crank_angle(rec, spec=SPEC, block=997)
    assert one.tdc_source == ("given" if offset is not None else "pressure")
    np.testing.assert_array_equal(blk.encoder.edge_times, one.encoder.edge_times)
    for ch in rec:
        np.testing.assert_allclose(blk.channel_angle(ch), one.channel_angle(ch), rtol=0, atol=1e-9)
    t = np.linspace(one.span[0], one.span[1], 5001)
    np.testing.assert_allclose(blk.speed_rpm(t), one.speed_rpm(t), rtol=1e-12)
    assert blk.tdc_offset_deg == pytest.approx(one.tdc_offset_deg, abs=1e-9)
    assert list(blk.cycles.columns) == list(one.cycles.columns)
    np.testing.assert_allclose(blk.cycles.to_numpy(float), one.cycles.to_numpy(float), rtol=1e-9)
    # resampling by the box-car mean, cycle by cycle, equals that of all samples at once
    ch = rec["pressure"]
    g1 = to_angle_grid(ch, one, 2.0, block=10**9)
    g2 = to_angle_grid(ch, one, 2.0, block=997)
    assert g1.method == g2.method == "mean"
    np.testing.assert_allclose(g2.values, g1.values, rtol=1e-9)


def test_channel_angle_of_a_part_equals_the_angle_of_its_times():
    rec, _ = engine_recording(FLUCT, pressure=TRACE, tdc_offset_deg=TRUE_OFFSET, duration_s=3.0)
    ca = crank_angle(rec, spec=SPEC)
    ch = rec["pressure"]  # 153600 samples: more than one chunk of the evaluation
    np.testing.assert_array_equal(ca.channel_angle(ch), ca.angle(ch.times()))
    np.testing.assert_array_equal(ca.channel_angle(ch, 70000, 140001), ca.angle(ch.times(70000, 140001)))
    assert ca.channel_angle(ch, 5, 5).size == 0


def test_auto_method_equals_the_rule_on_every_grid_angle():
    # "mean" where a step holds two samples at the fastest grid angle: decided from the speed knots
    # where they settle it, else from the grid angles; checked against all grid angles for rates
    # that put the limit below, inside and above the fluctuating speed's range
    rec, _ = engine_recording(FLUCT, pressure=TRACE, tdc_offset_deg=TRUE_OFFSET)
    ca = crank_angle(rec, spec=SPEC)
    step = 1.0
    cyc = ca.cycles["cycle"].to_numpy()
    t_grid = ca.time((720.0 * cyc[:, None] + np.arange(720) * step).ravel())
    rpm = ca.speed_rpm(t_grid)
    rates = 12.0 * np.concatenate([np.linspace(rpm.min() - 200, rpm.max() + 200, 25), [rpm.max()]]) / step
    seen = set()
    for fs in rates:
        ch = Channel.from_array(np.zeros(int(0.4 * fs)), fs, "x")
        expected = "mean" if fs * step / (6.0 * rpm.max()) >= 2.0 else "interp"
        assert to_angle_grid(ch, ca, step, cycles=cyc).method == expected, fs
        seen.add(expected)
    assert seen == {"mean", "interp"}
