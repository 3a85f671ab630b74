"""Significance of wavelet power and band power against white and red
(AR(1)) noise: the false-positive rate at 95 % must be 5 %."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal as sps

from slapsig.errors import SignalError
from slapsig.signal import wavelets as C

FS = 8000.0  # short scales in samples: many independent points per record
N = 1 << 16
FREQS = C.frequencies(300.0, 2500.0, n=12)


def ar1_noise(alpha, n=N, seed=0, sigma=1.0):
    rng = np.random.default_rng(seed)
    return sps.lfilter([1.0], [1.0, -alpha], sigma * rng.standard_normal(n))


@pytest.mark.parametrize(
    "alpha, norm, w0",
    [
        (0.0, "torrence-compo", 8.0),
        (0.0, "l1", 8.0),
        (0.8, "torrence-compo", 8.0),
        (0.8, "l1", 8.0),
        (0.8, "torrence-compo", 6.0),
        (0.0, "l1", 12.0),
    ],
)
def test_pointwise_false_positive_rate(alpha, norm, w0):
    x = ar1_noise(alpha, seed=1 + int(alpha * 10))
    r = C.cwt(x, FS, FREQS, norm=norm, omega0=w0)
    sig = C.significance(r, x)  # AR(1) fitted to the signal
    assert sig.ar1 == pytest.approx(alpha, abs=0.01)
    assert sig.dof == 2.0 and sig.confidence == 0.95
    outside = ~r.coi
    rate = np.mean(sig.mask(r)[outside])
    assert rate == pytest.approx(0.05, abs=0.006)
    # per scale too (red noise: the level follows the AR(1) spectrum)
    per_scale = [np.mean(sig.mask(r)[j][outside[j]]) for j in range(len(FREQS))]
    assert np.all(np.abs(np.array(per_scale) - 0.05) < 0.02)
    # the background power itself: mean |W|^2 over the record (a few hundred
    # independent values at the lowest scale, thousands at the highest; a
    # wavelet lasts omega0 / 8 times longer than at 8, so fewer of them)
    ratio = np.array([np.mean(r.power[j][outside[j]]) for j in range(len(FREQS))]) / sig.expected
    spread = math.sqrt(w0 / 8.0)
    assert np.all(np.abs(ratio - 1) < 0.12 * spread) and abs(np.mean(ratio) - 1) < 0.03 * spread


def test_white_noise_expected_power_and_99_percent():
    x = ar1_noise(0.0, seed=11)
    r = C.cwt(x, FS, FREQS)
    sig = C.significance(r, ar1=0.0, variance=1.0, confidence=0.99)
    np.testing.assert_allclose(sig.expected, 1.0, rtol=1e-6)  # TC98: E|W|^2 = sigma^2 at every scale
    np.testing.assert_allclose(sig.level, -math.log(0.01), rtol=1e-9)  # chi2_2(0.99)/2 = ln 100
    assert np.mean(sig.mask(r)[~r.coi]) == pytest.approx(0.01, abs=0.003)


def test_red_noise_levels_rise_toward_low_frequencies():
    x = ar1_noise(0.9, seed=3)
    r = C.cwt(x, FS, FREQS)
    sig = C.significance(r, x)
    assert np.all(np.diff(sig.expected) < 0)  # FREQS ascend: red noise has more power low down
    p = (1 - 0.9**2) / (1 + 0.9**2 - 2 * 0.9 * np.cos(2 * np.pi * FREQS / FS)) * sig.variance
    np.testing.assert_allclose(sig.expected, p, rtol=0.05)  # close to TC98 eq 16 at the label


@pytest.mark.parametrize("alpha", [0.0, 0.7])
def test_band_power_false_positive_rate(alpha):
    x = ar1_noise(alpha, n=1 << 17, seed=21 + int(alpha * 10))
    bp = C.band_power(x, FS, 300.0, 2500.0, decimate=4)
    bs = C.band_significance(FS, 300.0, 2500.0, x)
    assert bs.dof > 2
    edge = int(8 * C.scales_for([300.0])[0] * FS) // 4
    inner = bp[edge:-edge]
    assert np.mean(inner) == pytest.approx(bs.expected, rel=0.03)
    assert np.mean(inner > bs.level) == pytest.approx(0.05, abs=0.008)


def test_significance_arguments():
    r = C.cwt(np.random.default_rng(0).standard_normal(2000), FS, FREQS)
    with pytest.raises(SignalError, match="needs the signal"):
        C.significance(r)
    with pytest.raises(SignalError, match="confidence"):
        C.significance(r, ar1=0.0, variance=1.0, confidence=1.5)
    with pytest.raises(SignalError, match="AR\\(1\\) coefficient"):
        C.significance(r, ar1=1.0, variance=1.0)
    with pytest.raises(SignalError, match="constant signal"):
        C.significance(r, np.ones(100))
