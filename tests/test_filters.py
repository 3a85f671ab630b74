"""Zero-phase Butterworth band-pass: design response, refusals, block-wise
exactness, channel and recording versions."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal as sps

from slapsig.errors import SignalError
from slapsig.io.recording import Calibration, Channel, ChannelInfo, Recording
from slapsig.signal.filters import bandpass, bandpass_channel, bandpass_recording, design_bandpass

FS = 51200.0


def butterworth_zero_phase(f, fs, low, high, order):
    """Applied amplitude gain of the documented design, derived here from
    the Butterworth band-pass prototype and the bilinear transform: one pass
    has |H|^2 = 1 / (1 + W^(2 order)) with W = c (w^2 - wl wh) / (w (wh - wl)),
    w = 2 fs tan(pi f / fs), and c puts |H|^4 = 1/2 at the edges."""
    w = 2 * fs * np.tan(np.pi * np.asarray(f) / fs)
    wl, wh = (2 * fs * math.tan(math.pi * e / fs) for e in (low, high))
    c = (math.sqrt(2) - 1) ** (1 / (2 * order))
    W = c * (w**2 - wl * wh) / (w * (wh - wl))
    return 1 / (1 + W ** (2 * order))


def tone_gain(f, fs=FS, n=1 << 17, **kw):
    """Measured steady-state gain of bandpass() for a tone (least-squares
    amplitude over the middle half of the record)."""
    t = np.arange(n) / fs
    y = bandpass(np.cos(2 * np.pi * f * t), fs, **kw)
    sl = slice(n // 4, 3 * n // 4)
    basis = np.stack([np.cos(2 * np.pi * f * t[sl]), np.sin(2 * np.pi * f * t[sl])], axis=1)
    coef, *_ = np.linalg.lstsq(basis, y[sl], rcond=None)
    return math.hypot(*coef), coef


@pytest.mark.parametrize(
    "fs, low, high, order",
    [(FS, 450.0, 3500.0, 4), (FS, 450.0, 3500.0, 2), (20000.0, 100.0, 5000.0, 6), (8000.0, 450.0, 3500.0, 3)],
)
def test_design_response_matches_zero_phase_butterworth(fs, low, high, order):
    d = design_bandpass(fs, low, high, order=order)
    f = np.linspace(1.0, fs / 2 * 0.999, 4000)
    np.testing.assert_allclose(d.response(f), butterworth_zero_phase(f, fs, low, high, order), rtol=1e-8, atol=1e-12)
    # -3 dB edges of the applied response (the documented meaning of low/high)
    np.testing.assert_allclose(20 * np.log10(d.response([low, high])), -10 * math.log10(2), atol=1e-7)
    # one pass alone would be -3 dB at the design edges, which lie outside the band
    assert d.design_low < low and d.design_high > high


def test_passband_maximally_flat_and_stopband():
    d = design_bandpass(FS, 450.0, 3500.0, order=4)
    f = np.geomspace(450.0, 3500.0, 3001)
    g = d.response(f)
    i = int(np.argmax(g))
    # no ripple: rises monotonically to 0 dB, then falls; never above 0 dB
    assert abs(g[i] - 1.0) < 1e-6
    assert np.all(np.diff(g[: i + 1]) >= -1e-12) and np.all(np.diff(g[i:]) <= 1e-12)
    assert np.all(g <= 1 + 1e-12)
    # inside [700, 2400] Hz the gain is within 0.05 dB of 0 dB
    inner = d.response(np.geomspace(700, 2400, 200))
    assert np.all(20 * np.log10(inner) > -0.05)
    # stop band: an octave outside each edge at least 40 dB down (order 4: the
    # applied skirt is 8th order, 48 dB per octave far out)
    att = 20 * np.log10(d.response([225.0, 7000.0]))
    assert np.all(att < -40.0), att
    assert 20 * np.log10(d.response([50.0]))[0] < -120


@pytest.mark.parametrize("f, expected", [(450.0, 1 / math.sqrt(2)), (3500.0, 1 / math.sqrt(2)), (1255.0, 1.0)])
def test_measured_tone_gain_and_zero_phase(f, expected):
    gain, (c_cos, c_sin) = tone_gain(f)
    assert gain == pytest.approx(expected, abs=2e-4)
    # zero phase: the output is in phase with the input cosine
    assert abs(math.atan2(c_sin, c_cos)) < 1e-4


def test_symmetric_pulse_stays_symmetric():
    n = 20001
    t = (np.arange(n) - n // 2) / FS
    x = np.exp(-0.5 * (t / 1e-3) ** 2) * np.cos(2 * np.pi * 1500 * t)
    y = bandpass(x, FS)
    assert int(np.argmax(y)) == n // 2
    np.testing.assert_allclose(y, y[::-1], atol=1e-12 * np.max(np.abs(y)))


@pytest.mark.parametrize(
    "fs, low, high, needle",
    [
        (6000.0, 450.0, 3500.0, "above 7000 Hz"),
        (7000.0, 450.0, 3500.0, "above 7000 Hz"),
        (FS, 0.0, 3500.0, "0 < low < high"),
        (FS, -5.0, 3500.0, "0 < low < high"),
        (FS, 3500.0, 450.0, "0 < low < high"),
        (FS, 450.0, 450.0, "0 < low < high"),
        (0.0, 450.0, 3500.0, "not a positive number"),
    ],
)
def test_refuses_bands_the_rate_cannot_carry(fs, low, high, needle):
    with pytest.raises(SignalError, match=needle) as exc:
        bandpass(np.zeros(1000), fs, low, high)
    msg = str(exc.value)
    assert "\n" not in msg
    if "Nyquist" in msg:
        assert f"{fs:g} Hz" in msg and "450-3500 Hz" in msg


def test_refuses_bad_order_short_and_nonfinite_input():
    with pytest.raises(SignalError, match="order"):
        bandpass(np.zeros(1000), FS, order=0)
    with pytest.raises(SignalError, match="too few"):
        bandpass(np.zeros(20), FS)
    x = np.zeros(1000)
    x[10] = np.nan
    with pytest.raises(SignalError, match="NaN"):
        bandpass(x, FS)
    with pytest.raises(SignalError, match="block"):
        bandpass(np.zeros(1000), FS, block=0)


def _hard_signal(n, seed=3):
    """Random walk (large low-frequency content), DC offset, tones and
    bursts placed on block boundaries."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    x = 50.0 + np.cumsum(rng.standard_normal(n)) * 0.1 + rng.standard_normal(n)
    x += 3 * np.sin(2 * np.pi * 1000 * t) + 0.5 * np.sin(2 * np.pi * 60 * t)
    for c in (4096, 10000, 65536, 65537):
        if c < n:
            x[c] += 200.0
    return x


@pytest.mark.parametrize("block", [97, 1000, 4096, 65536])
def test_block_wise_equals_one_shot(block):
    n = 150_001  # no block length divides it
    x = _hard_signal(n)
    one = sps.sosfiltfilt(design_bandpass(FS).sos, x)  # the one-shot definition
    y = bandpass(x, FS, block=block)
    assert np.max(np.abs(y - one)) <= 1e-10 * np.max(np.abs(one))
    # also at the record's ends (odd-extension padding), against the local level
    ov = design_bandpass(FS).overlap
    for sl in (slice(0, ov + block), slice(n - ov - block, n)):
        assert np.max(np.abs(y[sl] - one[sl])) <= 1e-10 * np.max(np.abs(one[sl]))


def test_block_wise_along_an_axis_and_other_orders():
    x = np.stack([_hard_signal(40_000, seed=s) for s in range(3)], axis=0)
    for order in (2, 6):
        one = bandpass(x.T, FS, 300.0, 5000.0, order=order, axis=0)
        blk = bandpass(x.T, FS, 300.0, 5000.0, order=order, axis=0, block=3333)
        assert one.shape == x.T.shape
        assert np.max(np.abs(blk - one)) <= 1e-10 * np.max(np.abs(one))
        np.testing.assert_allclose(one[:, 1], bandpass(x[1], FS, 300.0, 5000.0, order=order), atol=1e-12)


class CountingSource:
    """A DataSource of raw int16-like samples that records every read."""

    def __init__(self, raw):
        self.raw = raw
        self.n = raw.shape[0]
        self.reads = []

    def read(self, start, stop):
        self.reads.append((start, stop))
        return self.raw[start:stop]


def _channel(raw, fs=FS, name="acc_ts", role="acceleration", side="TS"):
    cal = Calibration(scale=0.01, offset=3.0, raw_unit="V", description="test")
    info = ChannelInfo(name=name, role=role, side=side, unit="m/s^2", fs=fs, calibration=cal)
    return Channel(info, CountingSource(raw))


def test_bandpass_channel_reads_in_bounded_blocks():
    raw = np.round(_hard_signal(300_000) * 100).astype(np.int16).astype(np.float64)
    ch = _channel(raw)
    block = 47_111  # does not divide the length: a short last block
    out = bandpass_channel(ch, block=block)
    ov = design_bandpass(FS).overlap
    reads = ch.source.reads
    assert reads and max(b - a for a, b in reads) <= block + 2 * ov
    expected = sps.sosfiltfilt(design_bandpass(FS).sos, (raw - 3.0) * 0.01)
    assert np.max(np.abs(out.data - expected)) <= 1e-10 * np.max(np.abs(expected))
    tail = slice(6 * block - ov, None)
    assert np.max(np.abs(out.data[tail] - expected[tail])) <= 1e-10 * np.max(np.abs(expected[tail]))
    assert (out.name, out.role, out.side, out.unit, out.fs, out.n) == (
        "acc_ts",
        "acceleration",
        "TS",
        "m/s^2",
        FS,
        ch.n,
    )
    assert out is not ch and "data" not in ch.__dict__  # the input was never loaded whole


def test_bandpass_channel_errors_name_the_channel():
    ch = _channel(np.zeros(5000), fs=6000.0, name="mic_ats", role="sound_pressure", side="ATS")
    with pytest.raises(SignalError, match="channel 'mic_ats'.*above 7000 Hz"):
        bandpass_channel(ch)
    raw = np.zeros(5000)
    raw[100] = np.inf
    with pytest.raises(SignalError, match="channel 'acc_ts'.*NaN or infinite"):
        bandpass_channel(_channel(raw))


def test_bandpass_recording_filters_selected_roles_only():
    rng = np.random.default_rng(0)
    acc = Channel.from_array(rng.standard_normal(20000), FS, "acc_ts", role="acceleration", side="TS")
    mic = Channel.from_array(rng.standard_normal(20000), FS, "mic_ts", role="sound_pressure", side="TS")
    p = Channel.from_array(rng.standard_normal(2000), 5000.0, "pressure", role="cylinder_pressure")
    rec = Recording((acc, mic, p))
    out = bandpass_recording(rec)
    assert out.names == rec.names
    np.testing.assert_allclose(out["acc_ts"].data, bandpass(acc.data, FS), atol=1e-12)
    np.testing.assert_allclose(out["mic_ts"].data, bandpass(mic.data, FS), atol=1e-12)
    assert out["pressure"] is p  # a 5 kHz pressure channel is neither filtered nor refused
    assert rec["acc_ts"] is acc and "bandpass(450-3500 Hz" in out.history[-1]
    slow_mic = Channel.from_array(np.zeros(2000), 6000.0, "mic_ats", role="sound_pressure", side="ATS")
    with pytest.raises(SignalError, match="channel 'mic_ats'"):
        bandpass_recording(Recording((acc, slow_mic)))
    with pytest.raises(SignalError, match="no channel with role acceleration or sound_pressure.*pressure"):
        bandpass_recording(Recording((p,)))
    only_p = bandpass_recording(rec, roles=("cylinder_pressure",), low=100.0, high=2000.0)
    np.testing.assert_allclose(only_p["pressure"].data, bandpass(p.data, 5000.0, 100.0, 2000.0), atol=1e-12)
    assert only_p["acc_ts"] is acc
