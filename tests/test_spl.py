"""SPL histories against analytic levels and a direct per-window computation."""

from __future__ import annotations

import numpy as np
import pytest

from slapsig.errors import SignalError
from slapsig.signal.levels import (
    P_REF,
    angle_windows,
    energy_average_db,
    level_db,
    reference_for,
    spl_history,
    spl_history_angle,
)

FS = 51200.0


def test_tone_level_is_analytic():
    # a 1 Pa-amplitude tone has an rms of 1/sqrt(2) Pa: 20 log10(0.7071/20e-6) = 90.97 dB
    t = np.arange(int(FS)) / FS
    x = 1.0 * np.sin(2 * np.pi * 800.0 * t)  # 64 samples per period
    expected = 20 * np.log10((1 / np.sqrt(2)) / 20e-6)
    assert expected == pytest.approx(90.969, abs=1e-3)
    h = spl_history(x, FS, window_s=128 / FS)  # two whole periods
    np.testing.assert_allclose(h.level_db, expected, atol=1e-6)
    assert level_db(x) == pytest.approx(expected, abs=1e-6)
    assert h.energy_average_db() == pytest.approx(expected, abs=1e-6)


def test_windows_match_direct_computation():
    rng = np.random.default_rng(1)
    x = rng.normal(0, 0.3, 20000) * np.linspace(0.1, 3, 20000)
    h = spl_history(x, FS, window_s=1e-3, hop_s=0.3e-3, t0=0.5)
    w = int(round(1e-3 * FS))
    hop = int(round(0.3e-3 * FS))
    starts = np.arange(0, x.size - w + 1, hop)
    direct = np.array([10 * np.log10(np.mean(x[s : s + w] ** 2) / P_REF**2) for s in starts])
    np.testing.assert_allclose(h.level_db, direct, atol=1e-9)
    np.testing.assert_allclose(h.times, 0.5 + (starts + (w - 1) / 2) / FS)
    assert h.axis == "time" and h.crank_deg is None


def test_energy_average_equals_leq_when_windows_tile():
    rng = np.random.default_rng(2)
    x = rng.normal(0, 1, 4096) * np.repeat([0.1, 5.0, 0.5, 1.0], 1024)
    h = spl_history(x, FS, window_s=256 / FS, hop_s=256 / FS)
    assert h.energy_average_db() == pytest.approx(level_db(x), abs=1e-9)
    # the arithmetic mean of dB values is lower: the paper's average is an energy average
    assert np.mean(h.level_db) < h.energy_average_db() - 3


def test_energy_average_analytic():
    assert energy_average_db([100.0, 90.0]) == pytest.approx(10 * np.log10((1e10 + 1e9) / 2))
    assert energy_average_db([100.0, 90.0], weights=[3, 1]) == pytest.approx(10 * np.log10((3e10 + 1e9) / 4))
    # large levels must not overflow
    assert energy_average_db([4000.0, 4000.0]) == pytest.approx(4000.0)
    with pytest.raises(SignalError):
        energy_average_db([])


def test_angle_windows_equal_time_windows_at_constant_speed():
    rpm = 3000.0
    deg_per_s = rpm * 6.0
    rng = np.random.default_rng(3)
    x = rng.normal(0, 1, 30000) * (1 + np.sin(np.arange(30000) / 900.0))
    t = np.arange(x.size) / FS
    ang = 100.0 + deg_per_s * t
    window_deg = 18.0  # 1 ms at 3000 rpm
    ha = spl_history_angle(x, ang, window_deg=window_deg, hop_deg=2.0, fs=FS)
    assert np.all(np.diff(ha.crank_deg) == pytest.approx(2.0))
    # each window holds the samples with |angle - centre| < w/2: compare directly
    for c, lev, n in zip(ha.crank_deg[::37], ha.level_db[::37], ha.n_samples[::37], strict=True):
        sel = (ang >= c - window_deg / 2) & (ang < c + window_deg / 2)
        assert n == sel.sum()
        assert lev == pytest.approx(10 * np.log10(np.mean(x[sel] ** 2) / P_REF**2), abs=1e-7)
    # window-centre times follow the angle
    np.testing.assert_allclose(ha.times, (ha.crank_deg - 100.0) / deg_per_s, atol=1.0 / FS)


def test_angle_windows_follow_speed_fluctuation():
    # with a varying speed the window spans a varying number of samples
    t = np.arange(60000) / FS
    ang = 360.0 * 50 * t + 200 * np.sin(2 * np.pi * 10 * t)  # 3000 rpm +/- fluctuation
    x = np.ones_like(t) * 2e-2
    h = spl_history_angle(x, ang, window_deg=20.0, hop_deg=5.0)
    np.testing.assert_allclose(h.level_db, 20 * np.log10(2e-2 / P_REF), atol=1e-9)
    assert h.n_samples.max() > 1.1 * h.n_samples.min()


def test_precision_after_loud_transient():
    # a quiet window after a loud burst in a long record must not lose precision in the cumulative sum
    rng = np.random.default_rng(4)
    n = 2_000_000
    x = rng.normal(0, 1e-3, n)
    x[1000:50000] += rng.normal(0, 10.0, 49000)  # 80 dB above the rest
    h = spl_history(x, FS, window_s=1e-3, hop_s=1e-3)
    w = int(round(1e-3 * FS))
    s = (n - 10 * w) // w * w
    direct = 10 * np.log10(np.mean(x[s : s + w] ** 2) / P_REF**2)
    k = s // w
    assert h.level_db[k] == pytest.approx(direct, abs=1e-6)


def test_bad_input():
    with pytest.raises(SignalError, match="longer than the signal"):
        spl_history(np.ones(10), FS, window_s=1.0)
    with pytest.raises(SignalError, match="NaN"):
        spl_history(np.array([1.0, np.nan, 1.0]), FS, window_s=1 / FS)
    with pytest.raises(SignalError, match="reference"):
        level_db(np.ones(5), ref=0.0)
    with pytest.raises(SignalError, match="non-decreasing"):
        spl_history_angle(np.ones(5), np.array([0, 1, 3, 2, 4.0]), window_deg=1.0)
    with pytest.raises(SignalError, match="one angle per sample"):
        spl_history_angle(np.ones(5), np.arange(4.0), window_deg=1.0)
    with pytest.raises(SignalError, match="cylinder_pressure"):
        reference_for("cylinder_pressure")
    assert reference_for("acceleration") == 1e-6


def test_angle_windows_block_wise_equal_one_shot_and_direct_sums():
    # angles given by a function read 1000 samples at a time, against the whole array at once
    rng = np.random.default_rng(9)
    n = 120_000
    t = np.arange(n) / FS
    ang = 250.0 + 21000.0 * t + 40.0 * np.sin(2 * np.pi * 29.0 * t)  # 3500 rpm with a fluctuation
    x = rng.normal(0, 1, n) * np.exp(3 * np.sin(t * 40))  # levels over a 50 dB range
    one = angle_windows(ang, window_deg=10.0, hop_deg=2.0)
    blk = angle_windows(lambda a, b: ang[a:b], n, window_deg=10.0, hop_deg=2.0, block=1000)
    for name in ("centres", "i0", "i1"):
        np.testing.assert_array_equal(getattr(blk, name), getattr(one, name))
    # each window holds the samples with centre - w/2 <= angle < centre + w/2
    k = np.arange(0, one.centres.size, 97)
    np.testing.assert_array_equal(one.i0[k], [np.count_nonzero(ang < c - 5.0) for c in one.centres[k]])
    np.testing.assert_array_equal(one.i1[k], [np.count_nonzero(ang < c + 5.0) for c in one.centres[k]])
    # the same windows reused: the history equals the one from the angles, and direct mean squares
    h = spl_history_angle(x, blk, ref=1.0, fs=FS)
    h0 = spl_history_angle(x, ang, window_deg=10.0, hop_deg=2.0, ref=1.0, fs=FS)
    np.testing.assert_array_equal(h.level_db, h0.level_db)
    direct = [10 * np.log10(np.mean(x[a:b] ** 2)) for a, b in zip(one.i0, one.i1, strict=True)]
    np.testing.assert_allclose(h.level_db, direct, rtol=0, atol=1e-6)  # running sums restart every block
    with pytest.raises(SignalError, match="non-decreasing"):
        angle_windows(lambda a, b: -ang[a:b], n, window_deg=10.0, block=1000)
    with pytest.raises(SignalError, match="level windows are over"):
        spl_history_angle(x[:-1], blk)
