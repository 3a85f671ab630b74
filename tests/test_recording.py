import warnings

import numpy as np
import pytest

import slapsig
from slapsig import Channel, Recording
from slapsig.errors import ChannelError, SignalError
from slapsig.io.recording import ArraySource, Calibration, ChannelInfo


def _rec():
    a = Channel.from_array(np.arange(100.0), 100.0, "acc_ts", role="acceleration", side="TS")
    p = Channel.from_array(np.arange(50.0) * 1e5, 50.0, "p", role="cylinder_pressure", t0=0.1)
    return Recording((a, p))


def test_crop_is_lazy_and_exact():
    rec = _rec()
    c = rec.crop(0.25, 0.5)
    assert c["acc_ts"].n == 25
    np.testing.assert_array_equal(c["acc_ts"].data, np.arange(25.0, 50.0))
    assert c["acc_ts"].t0 == pytest.approx(0.25)
    # p starts at 0.1 s with fs 50: samples at 0.26, 0.28, ... up to 0.48
    np.testing.assert_allclose(c["p"].times(), np.arange(0.26, 0.49, 0.02))
    # the original is unchanged
    assert rec["acc_ts"].n == 100 and rec.history == ()
    assert len(c.history) == 1


def test_data_read_only_and_copied():
    x = np.zeros(10)
    ch = Channel.from_array(x, 10.0, "x")
    x[0] = 5.0
    assert ch.data[0] == 0.0
    with pytest.raises(ValueError):
        ch.data[0] = 1.0


def test_calibration_applied_on_read():
    raw = np.array([0, 100, 200], dtype=np.int16)
    info = ChannelInfo(
        "a", "acceleration", "ATS", "m/s^2", 10.0, calibration=Calibration(scale=0.5, offset=100.0, raw_unit="mV")
    )
    ch = Channel(info, ArraySource(raw))
    np.testing.assert_array_equal(ch.data, [-50.0, 0.0, 50.0])
    np.testing.assert_array_equal(ch.read(1, 3), [0.0, 50.0])


def test_blocks_cover_channel():
    ch = Channel.from_array(np.arange(1000.0), 1000.0, "x")
    seen = np.zeros(1000)
    for s, blk in ch.iter_blocks(300, overlap=50):
        seen[s : s + blk.size] += 1
        np.testing.assert_array_equal(blk, np.arange(s, s + blk.size))
    assert seen.min() >= 1


def test_pick_by_role_and_errors():
    rec = _rec()
    assert rec.pick(role="acceleration").names == ["acc_ts"]
    assert rec.by_role("acceleration", side="TS").name == "acc_ts"
    with pytest.raises(ChannelError, match="no channel with role sound_pressure"):
        rec.by_role("sound_pressure")
    with pytest.raises(ChannelError, match="no channel 'zz'"):
        rec["zz"]
    with pytest.raises(ChannelError, match="unknown role"):
        Channel.from_array([1.0], 1.0, "q", role="accel")
    with pytest.raises(ChannelError, match="duplicate"):
        Recording((rec["p"], rec["p"]))


def test_dataframe_needs_common_rate():
    rec = _rec()
    df = rec.pick(["acc_ts"]).to_dataframe()
    assert df.shape == (100, 1) and df.index[1] == pytest.approx(0.01)
    with pytest.raises(SignalError, match="differ in sample rate"):
        rec.to_dataframe()


def test_duration_is_the_span_of_the_sample_times():
    # a 1 kHz channel over 0-12.4 s beside a channel of two samples 12.4 s apart (an MDF raster of its own):
    # n / fs of the second is 24.8 s, but the recording spans 12.4 s
    dense = Channel.from_array(np.zeros(12401), 1000.0, "dense")
    two = Channel.from_array([1.0, 2.0], 1 / 12.4, "two")
    rec = Recording((dense, two))
    assert rec.duration == pytest.approx(12.4)
    assert rec.t_last == pytest.approx(12.4) and rec.t_end == pytest.approx(24.8)
    late = Channel.from_array(np.zeros(10), 10.0, "late", t0=2.0)
    assert Recording((late,)).duration == pytest.approx(0.9)


def test_real_mdf4_duration():
    from conftest import real_file

    pytest.importorskip("asammdf", reason="asammdf (extra slapsig[mdf]) is not installed")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = slapsig.read(real_file("mdf", "ASAP2_Demo_V171.mf4"), nonfinite="keep")
    assert rec.duration == pytest.approx(12.4, abs=0.02)  # the README's 12.4 s, not 24.8
