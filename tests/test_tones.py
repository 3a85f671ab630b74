"""Removal of stationary tones (slapsig.signal.tones) against known signals."""

from __future__ import annotations

import numpy as np
import pytest

from slapsig.errors import SignalError
from slapsig.signal.filters import bandpass
from slapsig.signal.tones import remove_tones

FS = 51200.0


def _noise(n, seed=0):
    return np.random.default_rng(seed).normal(size=n)


def test_nothing_changes_without_lines():
    # analysis and synthesis windows reconstruct the record exactly
    x = _noise(40000)
    r = remove_tones(x, FS, band=(450, 3500))
    assert r.line_freqs.size == 0
    np.testing.assert_array_equal(r.signal, x)


def test_tones_are_removed_and_noise_kept():
    n = int(FS)
    t = np.arange(n) / FS
    x = _noise(n)
    tones = 4.0 * np.sin(2 * np.pi * 1250.0 * t) + 2.0 * np.sin(2 * np.pi * 2900.3 * t + 1.0)
    r = remove_tones(x + tones, FS, band=(450, 3500))
    assert r.line_freqs == pytest.approx([1250.0, 2900.3], abs=2.0)
    # the tones are 30 dB above the noise per 25 Hz bin; what is left of them
    # is at the noise level of the few bins they took
    res = r.signal - x
    assert np.std(res) < 0.08 * np.std(tones)
    bx = bandpass(x, FS)
    assert np.std(bandpass(r.signal, FS)) == pytest.approx(np.std(bx), rel=0.05)
    # a tone outside the band is left alone
    r2 = remove_tones(x + 3.0 * np.sin(2 * np.pi * 6400.0 * t), FS, band=(450, 3500))
    assert r2.line_freqs.size == 0


def test_burst_under_a_tone_survives_with_its_onset():
    # a damped sine of 0.4 ms (800 Hz wide) at 1300 Hz, next to a 1250 Hz tone
    n = int(0.5 * FS)
    t = np.arange(n) / FS
    rng = np.random.default_rng(2)
    x = 0.05 * rng.normal(size=n) + 3.0 * np.sin(2 * np.pi * 1250.0 * t)
    burst = np.zeros(n)
    k0 = int(0.25 * FS)
    tt = t[k0:] - t[k0]
    burst[k0:] = 10.0 * np.exp(-tt / 0.4e-3) * np.sin(2 * np.pi * 1300.0 * tt)
    r = remove_tones(x + burst, FS, band=(450, 3500))
    y = r.signal
    seg = slice(k0 - 200, k0 + 400)
    # most of the burst's energy is kept
    kept = np.sum(y[seg] * burst[seg]) / np.sum(burst[seg] ** 2)
    assert 0.85 < kept < 1.05
    # before the onset the record is back to its noise: the tone is gone and
    # the edit leaks nothing of the burst ahead of it
    pre = y[k0 - 2000 : k0 - 50]
    assert np.std(pre) < 0.2
    assert np.std(x[k0 - 2000 : k0 - 50]) > 2.0


def test_a_slap_repeating_every_cycle_is_not_a_tone():
    # the same burst every 34 ms (3500 rpm) makes a comb of lines over a long
    # frame; frames of about a cycle do not resolve it
    n = int(FS)
    t = np.arange(n) / FS
    x = 0.05 * _noise(n, 3)
    period = 120.0 / 3500.0
    for t0 in np.arange(0.005, 0.99, period):
        m = t >= t0
        tt = t[m] - t0
        x[m] += 10.0 * np.exp(-tt / 0.4e-3) * np.sin(2 * np.pi * 2000.0 * tt)
    r = remove_tones(x, FS, band=(450, 3500))
    assert r.line_freqs.size == 0
    np.testing.assert_array_equal(r.signal, x)


def test_bad_input():
    with pytest.raises(SignalError, match="NaN"):
        remove_tones(np.array([0.0, np.nan, 1.0]), FS)
    with pytest.raises(SignalError, match="1-D"):
        remove_tones(np.zeros((3, 3)), FS)
    with pytest.raises(SignalError, match="must be positive"):
        remove_tones(np.zeros(100), -1.0)


def _overlap_add_reference(x, mask, frame):
    """The notch of each frame in a plain loop over zero-padded frames."""
    hop = frame // 2
    win = np.sqrt(0.5 - 0.5 * np.cos(2 * np.pi * np.arange(frame) / frame))
    xp = np.concatenate([np.zeros(hop), x, np.zeros(frame)])
    out = np.zeros(xp.size)
    for s in range(0, xp.size - frame + 1, hop):
        spec = np.fft.rfft(xp[s : s + frame] * win)
        spec[mask] = 0.0
        out[s : s + frame] += np.fft.irfft(spec, n=frame) * win
    return out[hop : hop + x.size]


@pytest.mark.parametrize("chunk_frames", [3, 128])
def test_notch_equals_a_plain_frame_loop_whatever_the_chunks(chunk_frames):
    n = 30011  # not a whole number of hops: the last frames run past the record
    t = np.arange(n) / FS
    x = _noise(n, seed=5) + 4.0 * np.sin(2 * np.pi * 1250.0 * t)
    r = remove_tones(x, FS, band=(450, 3500), chunk_frames=chunk_frames)
    assert r.line_freqs.size == 1
    np.testing.assert_allclose(r.signal, _overlap_add_reference(x, r.mask, r.frame), rtol=0, atol=1e-12)
