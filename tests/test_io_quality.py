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


def _ch(x, role="other", rng=None):
    arr = np.asarray(x, dtype=np.float64)
    src = ArraySource(arr) if rng is None else RangedSource(ArraySource(arr), rng)
    return Channel(ChannelInfo("x", role, None, "V", 1000.0), src)


def test_a_stepped_value_table_is_not_clipped_at_its_steps():
    steps = np.repeat([1.0, 3.0, 5.0, 2.0, 5.0, 4.0, 1.0, 5.0], 250)  # a gear or set point, at its top step thrice
    assert quality(_ch(steps)).n_clipped == 0
    # a set point that also ramps: many levels, but most samples between the extremes repeat
    ramp = np.concatenate([np.repeat(np.arange(0.0, 40.0), 50), np.full(300, 40.0)])
    assert quality(_ch(ramp)).n_clipped == 0
    # a digital line is not clipped at its high level either
    assert quality(_ch(np.tile(np.repeat([0.0, 5.0], 40), 30))).n_clipped == 0
    # ... but at the range the file or the map states, a step is
    assert quality(_ch(steps, rng=(0.0, 5.0))).n_clipped == int(np.sum(steps >= 5.0))


def test_a_zero_padded_hammer_record_is_not_clipped_at_zero():
    fs = 25600.0
    t = np.arange(int(fs)) / fs
    force = np.zeros(t.size)
    for t_hit, peak in ((0.1, 80.0), (0.4, 70.0), (0.7, 89.0)):
        force += peak * np.exp(-0.5 * ((t - t_hit) / 3e-4) ** 2) * (np.abs(t - t_hit) < 2e-3)
    q = quality(_ch(force, role="force"))
    assert q.min == 0.0 and q.n_clipped == 0  # was 25000-odd: every sample between hits
    # a hit that overloads the hammer's amplifier (a flat top at its highest value) still is
    over = np.minimum(force, 75.0)
    assert quality(_ch(over, role="force")).n_clipped == int(np.sum(over == 75.0)) > 3


def test_one_sided_clipping_away_from_zero():
    t = np.arange(4000) / 1000.0
    x = np.minimum(6.0 + 5.0 * np.sin(2 * np.pi * 3 * t), 10.0)  # 1-11 V clipped at 10 V, never near its low end
    q = quality(_ch(x))
    assert q.n_clipped == int(np.sum(x == 10.0)) and q.n_clipped > 100


def test_map_input_range_flags_clipping(tmp_path):
    from io_helpers import write_tdms

    import slapsig

    t = np.arange(2000) / 1000.0
    x = 9.0 * np.sin(2 * np.pi * 2 * t)  # within the DAQ's +-10 V range
    x[500:520] = 10.0  # at the range for 20 samples: clipped, though not the record's rail
    x[1500:1505] = 10.2  # beyond it (the record's maximum too)
    p = write_tdms(tmp_path / "r.tdms", {"G": {"v": (x, {"wf_increment": 1e-3, "unit_string": "V"})}})
    cm = {"channels": {"v": {"source": "v", "role": "other", "input_range": [-10.0, 10.0]}}}
    q = quality(slapsig.read(p, cm)["v"])
    assert q.daq_range == (-10.0, 10.0) and q.n_clipped == 25
    with pytest.raises(slapsig.errors.ChannelMapError, match=r"input_range = \[10, -10\]: low must be below high"):
        slapsig.read(p, {"channels": {"v": {"source": "v", "role": "other", "input_range": [10, -10]}}})
