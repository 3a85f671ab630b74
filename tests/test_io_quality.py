import numpy as np
import pytest

from slapsig import Channel
from slapsig.io import quality
from slapsig.io.raw import RangedSource
from slapsig.io.recording import ArraySource, Calibration, ChannelInfo


def _reference_clipped(x, lo, hi, rng=None):
    """Plain loop: samples in runs of >= 3 at the max (or min)."""
    n = 0
    for target, cmp in ((hi, np.greater_equal), (lo, np.less_equal)):
        run = 0
        for v in list(x) + [np.nan]:
            at = v == target or (rng is not None and cmp(v, rng[1] if target == hi else rng[0]))
            if at:
                run += 1
            else:
                if run >= 3:
                    n += run
                run = 0
    return n


@pytest.mark.parametrize("block", [7, 64, 1 << 20])
def test_clipping_runs_block_independent(block):
    rng = np.random.default_rng(1)
    x = rng.normal(size=5000)
    hi, lo = 3.0, -2.5
    x = np.clip(x, lo, hi)  # clipped plateaus of different lengths
    x[100:102] = hi  # a run of two: not clipping
    x[1000:1010] = hi
    x[4990:] = lo  # run at the very end
    ch = Channel.from_array(x, 1000.0, "a", role="acceleration")
    q = quality(ch, block=block)
    assert q.max == hi and q.min == lo and q.n_nan == 0 and q.n == 5000
    assert q.n_clipped == _reference_clipped(x, lo, hi)
    assert q.n_clipped >= 20
    assert q.clipped_fraction == pytest.approx(q.n_clipped / 5000)


def test_no_clipping_on_smooth_signal_and_encoder():
    t = np.arange(10000) / 1e4
    ch = Channel.from_array(np.sin(2 * np.pi * 7.3 * t), 1e4, "s")
    assert quality(ch).n_clipped == 0
    sq = (np.sin(2 * np.pi * 50 * t) > 0) * 5.0
    enc = Channel.from_array(sq, 1e4, "e", role="encoder")
    q = quality(enc)
    assert q.n_clipped == 0 and q.min == 0 and q.max == 5


def test_daq_range_in_si_units():
    # stored volts, range +-10 V, sensitivity 0.1 V per m/s^2 -> range +-100 m/s^2
    v = np.zeros(100)
    v[10:15] = 10.0  # at the range
    v[50] = 9.0  # the maximum is not at the range once clipped elsewhere ... but one sample
    v[60:64] = -10.5  # beyond the range (overrange codes)
    info = ChannelInfo("a", "acceleration", "TS", "m/s^2", 1000.0, calibration=Calibration(scale=10.0, raw_unit="V"))
    ch = Channel(info, RangedSource(ArraySource(v), (-10.0, 10.0)))
    q = quality(ch)
    assert q.daq_range == (-100.0, 100.0)
    assert q.max == 100.0 and q.min == -105.0
    assert q.n_clipped == 5 + 4


def test_nan_counted_and_all_nan():
    x = np.array([np.nan, 1.0, np.inf, 2.0])
    q = quality(Channel.from_array(x, 10.0, "x"))
    assert q.n_nan == 2 and q.min == 1.0 and q.max == 2.0
    q2 = quality(Channel.from_array(np.full(5, np.nan), 10.0, "y"))
    assert q2.n_nan == 5 and np.isnan(q2.min)
