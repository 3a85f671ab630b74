"""Morlet CWT against analytic tones and bursts, a direct convolution,
Parseval and reconstruction; decimation, blocks, COI, pooling, channels."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate as sint
import scipy.optimize as sopt

from slapsig.errors import SignalError
from slapsig.io.recording import Calibration, Channel, ChannelInfo
from slapsig.signal import wavelets as C

FS = 51200.0
W0 = 8.0


def direct_cwt(x, fs, freqs, norm, omega0=W0):
    """Seed 004 eq 18 evaluated literally: W_n(s) = sum_n' x_n' k((n' - n) dt / s)
    with the time-domain Morlet of eq 19 (sqrt(dt/s) for Torrence-Compo;
    dt/s and unit mean modulus for L1), by direct convolution."""
    s_all = C.scales_for(freqs, omega0, norm)
    dt = 1 / fs
    out = np.empty((len(freqs), len(x)), dtype=complex)
    for j, s in enumerate(s_all):
        m = int(np.ceil(9 * s * fs))
        tau = np.arange(-m, m + 1) * dt / s
        psi = np.pi**-0.25 * np.exp(1j * omega0 * tau) * np.exp(-(tau**2) / 2)
        if norm == "torrence-compo":
            k = np.sqrt(dt / s) * np.conj(psi)
        else:
            k = (dt / s) * np.sqrt(2 / np.pi) * np.pi**0.25 * np.conj(psi)  # peak gain 2 in frequency
        out[j] = np.convolve(x, k[::-1], mode="full")[m : m + len(x)]
    return out


def analytic_tone(A, f, scales, norm, fs=FS, omega0=W0):
    """|W| of A cos(2 pi f t) away from the ends: (A/2) |G_s(2 pi f)|."""
    u = scales * 2 * np.pi * f
    g = np.exp(-0.5 * (u - omega0) ** 2)
    if norm == "torrence-compo":
        return 0.5 * A * np.sqrt(2 * np.pi * scales * fs) * np.pi**-0.25 * g
    return A * g


def analytic_burst(A, f, sigma, scales, norm, fs=FS, omega0=W0):
    """|W(s, t0)| of A exp(-(t-t0)^2 / (2 sigma^2)) cos(2 pi f (t - t0)): the
    product of two Gaussians in frequency, integrated in closed form."""
    wb = 2 * np.pi * f
    l1 = (
        A
        * sigma
        / np.sqrt(sigma**2 + scales**2)
        * np.exp(-0.5 * sigma**2 * scales**2 / (sigma**2 + scales**2) * (wb - omega0 / scales) ** 2)
    )
    if norm == "torrence-compo":
        return l1 * np.sqrt(2 * np.pi * scales * fs) * np.pi**-0.25 / 2
    return l1


def peak_label(freqs, mag):
    """Frequency of the maximum of ``mag`` over a fine log grid (parabola in log f)."""
    i = int(np.argmax(mag))
    lf = np.log(freqs[i - 1 : i + 2])
    y = np.log(mag[i - 1 : i + 2])
    a, b, _ = np.polyfit(lf - lf[1], y, 2)
    return float(np.exp(lf[1] - b / (2 * a)))


# ------------------------------------------------------------ constants
def test_constants_match_torrence_compo_table_2_at_omega0_6():
    c = C.morlet_constants(6.0)
    assert c.fourier_factor == pytest.approx(1.033, abs=5e-4)
    assert c.dj0 == pytest.approx(0.60, abs=0.01)
    assert c.c_delta == pytest.approx(0.776, rel=5e-3)  # TC98's value came from a discrete sum
    assert c.coi_factor == pytest.approx(math.sqrt(2))
    assert c.gamma == pytest.approx(math.sqrt(2 * math.pi), rel=1e-6)  # exact autocorrelation; TC98 fitted 2.32


@pytest.mark.parametrize("w0", [5.0, 6.0, 8.0, 12.0, 20.0])
def test_constants_against_closed_forms(w0):
    c = C.morlet_constants(w0)
    assert c.fourier_factor == pytest.approx(4 * math.pi / (w0 + math.sqrt(2 + w0**2)), rel=1e-9)
    assert c.peak_factor == pytest.approx(2 * math.pi / w0)
    # large-omega0 expansions of the two constants (1/u about omega0)
    assert c.c_delta == pytest.approx(math.pi / (math.log(2) * w0) * (1 + 1 / w0**2 + 3 / w0**4), rel=30 / w0**6)
    assert c.c_energy == pytest.approx(math.pi / (math.log(2) * w0) * (1 + 0.5 / w0**2 + 0.75 / w0**4), rel=3 / w0**6)
    # scale decorrelation: integral of exp(-omega0^2 (ln 2 dj)^2 / 2)-like correlation
    assert c.dj0 == pytest.approx(math.sqrt(2 * math.pi) / (w0 * math.log(2)), rel=0.03)


@pytest.mark.parametrize("w0", [6.0, 8.0, 11.3])
def test_scale_decorrelation_against_closed_form_correlation(w0):
    # White-noise correlation of W at scales s and 2^d s, from the product of
    # two Gaussians integrated over all u (the Heaviside cut costs
    # exp(-omega0^2) here): rho = sqrt(2 r / (1 + r^2)) exp(-w0^2 (1 - r)^2 / (2 (1 + r^2)))
    def rho2(d):
        r = 2.0**d
        return 2 * r / (1 + r * r) * math.exp(-(w0**2) * (1 - r) ** 2 / (1 + r * r))

    dj0 = sint.quad(rho2, -6, 6, points=[0.0], epsabs=0, epsrel=1e-11, limit=200)[0]
    assert C.morlet_constants(w0).dj0 == pytest.approx(dj0, rel=1e-7)


def test_frequencies_span_the_band():
    f = C.frequencies(450.0, 3500.0, voices_per_octave=12)
    steps = np.diff(np.log2(f))
    assert f[0] == 450.0 and f[-1] == pytest.approx(3500.0, rel=1e-14)
    assert len(f) == math.ceil(12 * math.log2(3500 / 450)) + 1 == 37
    np.testing.assert_allclose(steps, steps[0], rtol=1e-9)
    assert 1 / 12 * 0.95 < steps[0] <= 1 / 12
    f64 = C.frequencies(450.0, 3500.0)
    assert len(f64) == 64 and f64[0] == 450.0 and f64[-1] == pytest.approx(3500.0, rel=1e-14)
    np.testing.assert_allclose(np.diff(np.log(f64)), math.log(3500 / 450) / 63, rtol=1e-9)
    assert np.array_equal(C.cwt(np.zeros(2000), FS, voices_per_octave=12).freqs, f)
    with pytest.raises(SignalError, match="either n or voices_per_octave"):
        C.frequencies(450.0, 3500.0, n=10, voices_per_octave=8)


# ------------------------------------------------- tones, bursts, labels
@pytest.mark.parametrize("norm", C.NORMS)
@pytest.mark.parametrize("dtype, rtol", [(np.complex128, 1e-9), (np.complex64, 2e-5)])
def test_tone_amplitude_at_every_scale(norm, dtype, rtol):
    n = 1 << 14
    t = np.arange(n) / FS
    A, f0 = 2.5, 1234.5
    r = C.cwt(A * np.cos(2 * np.pi * f0 * t + 0.3), FS, C.frequencies(450, 3500, n=24), norm=norm, dtype=dtype)
    mid = slice(n // 2 - 50, n // 2 + 50)
    got = np.abs(r.coefs[:, mid])
    ref = analytic_tone(A, f0, r.scales, norm)[:, None]
    assert np.max(np.abs(got - ref)) <= rtol * np.max(ref)
    if norm == "l1":
        r1 = C.cwt(A * np.cos(2 * np.pi * f0 * t), FS, [f0], norm="l1", dtype=dtype)
        np.testing.assert_allclose(np.abs(r1.coefs[0, mid]), A, rtol=rtol)  # |W| of A cos = A at its label


@pytest.mark.parametrize("norm, other", [("torrence-compo", "l1"), ("l1", "torrence-compo")])
def test_frequency_labels_are_paired_with_their_normalisation(norm, other):
    n = 1 << 14
    t = np.arange(n) / FS
    freqs = np.geomspace(900, 1700, 301)
    for f0 in (1000.0, 1234.5, 1500.0):
        r = C.cwt(np.cos(2 * np.pi * f0 * t), FS, freqs, norm=norm, dtype=np.complex128)
        p = r.power[:, n // 2]
        label = peak_label(freqs, p)
        assert abs(label / f0 - 1) < 5e-3
        assert abs(label / f0 - 1) < 2e-4  # in fact exact up to the parabola
        # the other convention's labels for the same scales are 0.78 % off at omega0 = 8
        wrong = C.frequencies_for(C.scales_for([label], W0, norm), W0, other)[0]
        assert abs(wrong / f0 - 1) > 5e-3


@pytest.mark.parametrize("norm", C.NORMS)
def test_burst_peak_location_and_amplitude(norm):
    n = 1 << 14
    t0_idx = 9000
    t = (np.arange(n) - t0_idx) / FS
    A, fb, sigma = 3.0, 1000.0, 1.5e-3
    x = A * np.exp(-0.5 * (t / sigma) ** 2) * np.cos(2 * np.pi * fb * t)
    freqs = np.geomspace(700, 1500, 201)
    r = C.cwt(x, FS, freqs, norm=norm, dtype=np.complex128)
    mag = np.abs(r.coefs)
    _, q = np.unravel_index(int(np.argmax(mag)), mag.shape)
    assert q == t0_idx  # the maximum sits on the burst's centre
    ref = analytic_burst(A, fb, sigma, r.scales, norm)
    assert np.max(np.abs(mag[:, t0_idx] - ref)) <= 1e-9 * np.max(ref)
    # the label of the maximum: where the analytic |W(s, t0)| peaks (a short
    # burst peaks slightly above its carrier)
    fac = C.morlet_constants(W0).fourier_factor if norm == "torrence-compo" else C.morlet_constants(W0).peak_factor
    best = sopt.minimize_scalar(
        lambda lf: -analytic_burst(A, fb, sigma, np.array([1 / (np.exp(lf) * fac)]), norm)[0],
        bounds=(np.log(700), np.log(1500)),
        method="bounded",
        options={"xatol": 1e-10},
    )
    f_true = float(np.exp(best.x))
    assert abs(peak_label(freqs, mag[:, t0_idx]) / f_true - 1) < 1e-3
    assert 1000 < f_true < 1100


# ----------------------------------------------- direct reference, modes
@pytest.mark.parametrize("norm", C.NORMS)
@pytest.mark.parametrize("w0, tol", [(8.0, 1e-10), (6.0, 1e-7)])
def test_agrees_with_direct_convolution(norm, w0, tol):
    # at omega0 = 6 the time-domain Morlet of eq 19 and the analytic one
    # differ by exp(-omega0^2/2) = 1.5e-8 of the peak (module notes)
    rng = np.random.default_rng(7)
    n = 3000
    t = np.arange(n) / FS
    x = rng.standard_normal(n) + np.cos(2 * np.pi * (500 + 2e5 * t) * t)  # noise plus a chirp
    freqs = C.frequencies(450, 3500, n=12)
    ref = direct_cwt(x, FS, freqs, norm, omega0=w0)
    scale = np.max(np.abs(ref))
    r128 = C.cwt(x, FS, freqs, norm=norm, dtype=np.complex128, omega0=w0)
    assert r128.coefs.dtype == np.complex128
    assert np.max(np.abs(r128.coefs - ref)) <= tol * scale
    if w0 != 8.0:
        return
    r64 = C.cwt(x, FS, freqs, norm=norm, dtype=np.complex64)
    assert r64.coefs.dtype == np.complex64
    assert np.max(np.abs(r64.coefs - ref)) <= 1e-5 * scale
    p64 = C.cwt(x, FS, freqs, norm=norm, output="power")
    assert p64.coefs is None and p64.power.dtype == np.float32
    assert np.max(np.abs(p64.power - np.abs(ref) ** 2)) <= 2e-5 * scale**2


@pytest.mark.parametrize("D", [2, 3, 8, 13, 40])
def test_decimated_equals_full_resolution_sampled(D):
    rng = np.random.default_rng(1)
    x = rng.standard_normal(20_001)
    freqs = C.frequencies(450, 3500, n=10)
    full = C.cwt(x, FS, freqs, dtype=np.complex128)
    dec = C.cwt(x, FS, freqs, dtype=np.complex128, decimate=D)
    assert dec.coefs.shape == (10, -(-20_001 // D))
    assert np.max(np.abs(dec.coefs - full.coefs[:, ::D])) <= 1e-12 * np.max(np.abs(full.coefs))
    np.testing.assert_allclose(dec.times, full.times[::D])
    dec64 = C.cwt(x, FS, freqs, decimate=D)
    assert np.max(np.abs(dec64.coefs - full.coefs[:, ::D])) <= 1e-5 * np.max(np.abs(full.coefs))


def test_max_decimation_is_lossless_limit():
    freqs = C.frequencies(450, 3500)
    # the widest wavelet (3500 Hz) spans 837-6109 Hz above 1e-8 of its peak:
    # fs / 9 = 5689 Hz holds that width (keeping only the first L/D bins, as
    # BENCHMARKS.md does, would allow D = 8)
    assert C.max_decimation(FS, freqs) == 9
    # beyond it the folded spectra overlap, yet the samples stay exact (test above)
    assert C.max_decimation(FS, freqs, dtype=np.complex128) < 8


@pytest.mark.parametrize("block, D", [(500, 1), (4096, 1), (1000, 8), (777, 3)])
def test_block_wise_equals_one_shot(block, D):
    rng = np.random.default_rng(2)
    n = 30_000
    x = rng.standard_normal(n)
    x[[0, 499, 500, 4096, n - 1]] += 50.0  # spikes at block boundaries and the ends
    freqs = C.frequencies(450, 3500, n=8)
    one = C.cwt(x, FS, freqs, dtype=np.complex128, decimate=D, block=10 * n)
    blk = C.cwt(x, FS, freqs, dtype=np.complex128, decimate=D, block=block)
    assert np.max(np.abs(blk.coefs - one.coefs)) <= 1e-12 * np.max(np.abs(one.coefs))
    blk_p = C.cwt(x, FS, freqs, decimate=D, block=block, output="power")
    assert np.max(np.abs(blk_p.power - one.power)) <= 1e-5 * np.max(one.power)


def test_threads_give_the_single_thread_result():
    # enough blocks x scales for the engine to share batches among threads
    rng = np.random.default_rng(3)
    x = rng.standard_normal(70_001)
    freqs = C.frequencies(450, 3500, n=20)
    for D in (1, 4):
        one = C.cwt(x, FS, freqs, dtype=np.complex128, decimate=D, workers=1, block=5000)
        two = C.cwt(x, FS, freqs, dtype=np.complex128, decimate=D, workers=2, block=5000)
        assert np.array_equal(one.coefs, two.coefs)
        p2 = C.cwt(x, FS, freqs, dtype=np.complex128, decimate=D, workers=2, block=5000, output="power")
        np.testing.assert_allclose(p2.power, one.power, rtol=1e-12)
    b1 = C.band_power(x, FS, dtype=np.float64, workers=1, block=5000)
    b2 = C.band_power(x, FS, dtype=np.float64, workers=2, block=5000)
    assert np.max(np.abs(b2 - b1)) <= 1e-13 * np.max(b1)


def test_nothing_wraps_around():
    # a burst at the very end of a power-of-two record leaves nothing at its start
    n = 1 << 14
    t = (np.arange(n) - (n - 40)) / FS
    x = np.exp(-0.5 * (t / 1e-3) ** 2) * np.cos(2 * np.pi * 600 * t)
    r = C.cwt(x, FS, [500.0, 600.0], dtype=np.complex128)
    assert np.max(np.abs(r.coefs[:, :2000])) < 1e-12 * np.max(np.abs(r.coefs))
    r64 = C.cwt(x, FS, C.frequencies(450, 3500, n=16))  # the default complex64 path
    assert np.max(np.abs(r64.coefs[:, :2000])) < 1e-7 * np.max(np.abs(r64.coefs))


# ---------------------------------------------------------- energy
def _band_limited_noise(n, fs, f_lo, f_hi, seed=5):
    rng = np.random.default_rng(seed)
    spec = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n, 1 / fs)
    taper = np.clip(np.minimum((f - f_lo) / 100, (f_hi - f) / 100), 0, 1)
    x = np.fft.irfft(spec * np.sin(0.5 * np.pi * taper) ** 2, n)
    return x * np.hanning(n)  # quiet ends: all wavelet energy lies inside the record


@pytest.mark.parametrize("w0, band", [(8.0, (500.0, 3000.0)), (6.0, (600.0, 1500.0)), (12.0, (500.0, 3000.0))])
def test_parseval_energy_and_reconstruction(w0, band):
    # the scales cover every wavelet of the noise's band to below 1e-5 (wider
    # relative bandwidth at omega0 = 6: a narrower band), so these sums check
    # the constants computed for each omega0
    fs, n = 16000.0, 1 << 14
    x = _band_limited_noise(n, fs, *band)
    freqs = C.frequencies(150.0, 7000.0, voices_per_octave=16)
    r = C.cwt(x, fs, freqs, dtype=np.complex128, omega0=w0)
    c = C.morlet_constants(w0)
    dj = math.log2(freqs[-1] / freqs[0]) / (len(freqs) - 1)
    dt = 1 / fs
    energy = np.sum(r.power / r.scales[:, None])
    variance = np.mean(x**2)
    # TC98 eq 14 with the energy constant
    assert dj * dt / (c.c_energy * n) * energy == pytest.approx(variance, rel=1e-4)
    # TC98's single constant c_delta is off by c_energy / c_delta - 1 (-1.6 %,
    # -0.8 %, -0.4 % at omega0 = 6, 8, 12: for the Morlet the two differ)
    assert c.c_energy / c.c_delta - 1 < -3e-3
    assert dj * dt / (c.c_delta * n) * energy / variance - 1 == pytest.approx(c.c_energy / c.c_delta - 1, abs=1e-4)
    # TC98 eq 11: delta-function reconstruction with c_delta
    rec = dj * math.sqrt(dt) / (c.c_delta * c.psi0_0) * np.sum(r.coefs.real / np.sqrt(r.scales)[:, None], axis=0)
    assert np.sqrt(np.mean((rec - x) ** 2)) < 1e-4 * np.sqrt(variance)


# ----------------------------------------------------------- band power
def test_band_power_of_tones_bursts_and_its_exact_interpolation():
    n = 1 << 15
    t = np.arange(n) / FS
    for A, f0 in ((1.0, 720.0), (2.0, 1500.0), (0.5, 2000.0)):  # > 5 sigma of the wavelet inside the band
        bp = C.band_power(A * np.cos(2 * np.pi * f0 * t), FS, dtype=np.float64)
        mid = slice(n // 2 - 500, n // 2 + 500)
        np.testing.assert_allclose(bp[mid], A**2 / 2, rtol=1e-5)  # the tone's variance
    tb = (np.arange(n) - n // 2) / FS
    burst = np.exp(-0.5 * (tb / 2e-3) ** 2) * np.cos(2 * np.pi * 1200 * tb)
    bp = C.band_power(burst, FS, dtype=np.float64)
    assert int(np.argmax(bp)) == n // 2
    assert np.sum(bp) / FS == pytest.approx(np.sum(burst**2) / FS, rel=1e-6)  # energy of the burst
    # full resolution comes from a coarser rate by exact interpolation: compare
    # with the weighted sum of full-resolution |W|^2
    rng = np.random.default_rng(4)
    x = rng.standard_normal(20_000)
    freqs = C.frequencies(450, 3500, voices_per_octave=8)
    ref = C.band_weights(C.scales_for(freqs, W0), FS, W0) @ C.cwt(x, FS, freqs, dtype=np.complex128).power
    for kw in ({}, {"block": 3000}):
        got = C.band_power(x, FS, dtype=np.float64, **kw)
        assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(ref)
    got32 = C.band_power(x, FS)
    assert got32.dtype == np.float32 and np.max(np.abs(got32 - ref)) <= 1e-5 * np.max(ref)
    dec = C.band_power(x, FS, decimate=5, dtype=np.float64)
    assert np.max(np.abs(dec - ref[::5])) <= 1e-12 * np.max(ref)


# ---------------------------------------------------- COI and edges
def test_cone_of_influence_is_the_e_folding_time():
    n = 4000
    x = np.zeros(n)
    x[0] = 1.0  # a discontinuity at the edge
    freqs = np.array([600.0, 1000.0, 2000.0])
    r = C.cwt(x, FS, freqs, dtype=np.complex128)
    for j, s in enumerate(r.scales):
        k = math.sqrt(2) * s * FS
        i = int(round(k))
        # TC98: the power of an edge discontinuity drops by e^-2 at the COI edge
        ratio = r.power[j, i] / r.power[j, 0]
        assert ratio == pytest.approx(math.exp(-2 * (i / k) ** 2), rel=1e-6)
        inside = np.nonzero(r.coi[j])[0]
        assert inside.max() < n and not r.coi[j, int(math.ceil(k)) + 1 : n - int(math.ceil(k)) - 1].any()
        assert r.coi[j, : int(math.floor(k))].all() and r.coi[j, n - int(math.floor(k)) :].all()
    cf = r.coi_frequency()
    assert np.isinf(cf[0]) and np.isinf(cf[-1])
    # at the sample where scale 0 leaves the cone, its COI frequency is its label
    i0 = int(math.ceil(math.sqrt(2) * r.scales[0] * FS))
    assert cf[i0] <= freqs[0] * (1 + 1e-9) and cf[i0 - 1] > freqs[0]


def test_tone_at_the_edge_zero_padding():
    n = 1 << 13
    t = np.arange(n) / FS
    A, f0 = 1.0, 1000.0
    r = C.cwt(A * np.cos(2 * np.pi * f0 * t), FS, [f0], norm="l1", dtype=np.complex128)
    s = r.scales[0]
    amp = np.abs(r.coefs[0])
    assert amp[0] == pytest.approx(A / 2, abs=0.02)  # half the Gaussian window is padding
    i = int(round(math.sqrt(2) * s * FS))
    assert amp[i] == pytest.approx(A * 0.9214, abs=0.02)  # Phi(sqrt 2) of the window holds data
    assert amp[int(6 * s * FS)] == pytest.approx(A, rel=1e-6)


# ------------------------------------------------------------ pooling
@pytest.mark.parametrize("reduce", ["max", "mean"])
def test_scalogram_pooling(reduce):
    rng = np.random.default_rng(9)
    n = 25_000
    x = rng.standard_normal(n)
    freqs = C.frequencies(450, 3500, n=6)
    full = C.cwt(x, FS, freqs, output="power")
    width = 37
    sc = C.scalogram(x, FS, freqs, width=width, reduce=reduce, decimate=1, block=3000)
    edges = np.round(np.linspace(0, n, width + 1)).astype(int)
    fn = np.max if reduce == "max" else np.mean
    ref = np.stack([fn(full.power[:, a:b], axis=1) for a, b in zip(edges[:-1], edges[1:], strict=True)], axis=1)
    np.testing.assert_allclose(sc.power, ref, rtol=1e-5)
    np.testing.assert_allclose(full.pooled(width, reduce).power, ref, rtol=1e-6)
    assert sc.power.shape == (6, width) and len(sc.t_edges) == width + 1
    np.testing.assert_allclose(sc.t_edges, edges / FS)
    # the default decimation (max_decimation) pools the same pixels from
    # fewer samples: never above the full-resolution max, close to the mean
    sc9 = C.scalogram(x, FS, freqs, width=width, reduce=reduce)
    np.testing.assert_allclose(sc9.t_edges, edges / FS)
    if reduce == "max":
        assert np.all(sc9.power <= ref * (1 + 1e-5)) and np.all(sc9.power > 0.8 * ref)
    else:
        np.testing.assert_allclose(sc9.power, ref, rtol=0.05)


def test_plot_scalogram(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = 20_000
    t = (np.arange(n) - n // 2) / FS
    x = np.exp(-0.5 * (t / 2e-3) ** 2) * np.cos(2 * np.pi * 1000 * t)
    sc = C.scalogram(x, FS, width=200)
    fig, ax = plt.subplots()
    mesh = C.plot_scalogram(sc, ax, x_edges=sc.t_edges * 1e3, xlabel="time (ms)")
    vals = np.asarray(mesh.get_array()).reshape(len(sc.freqs), 200)
    expected = 10 * np.log10(np.maximum(sc.power, sc.power.max() * 1e-4) / sc.power.max())
    np.testing.assert_allclose(vals, expected, atol=1e-4)
    assert vals.max() == 0.0 and vals.min() == pytest.approx(-40.0, abs=1e-4)
    fig.savefig(tmp_path / "sc.png")
    plt.close(fig)
    assert (tmp_path / "sc.png").stat().st_size > 1000
    with pytest.raises(SignalError, match="x_edges"):
        C.plot_scalogram(sc, x_edges=[0.0, 1.0])


# ------------------------------------------------------------ channels
class CountingSource:
    def __init__(self, raw):
        self.raw, self.n, self.reads = raw, raw.shape[0], []

    def read(self, start, stop):
        self.reads.append((start, stop))
        return self.raw[start:stop]


def test_channel_versions_read_blocks_and_match_arrays():
    rng = np.random.default_rng(11)
    raw = rng.standard_normal(60_000)
    cal = Calibration(scale=2.0, offset=0.5, raw_unit="V")
    info = ChannelInfo(name="acc_ats", role="acceleration", side="ATS", unit="m/s^2", fs=FS, t0=1.5, calibration=cal)
    ch = Channel(info, CountingSource(raw))
    x = (raw - 0.5) * 2.0
    r = C.cwt_channel(ch, C.frequencies(450, 3500, n=8), decimate=4, block=8000, dtype=np.complex128)
    ref = C.cwt(x, FS, C.frequencies(450, 3500, n=8), decimate=4, dtype=np.complex128)
    assert np.max(np.abs(r.coefs - ref.coefs)) <= 1e-12 * np.max(np.abs(ref.coefs))
    assert r.times[0] == 1.5 and r.times[1] == pytest.approx(1.5 + 4 / FS)
    assert max(b - a for a, b in ch.source.reads) < 12_000
    ch.source.reads.clear()
    bpc = C.band_power_channel(ch, block=8000, dtype=np.float64)
    assert bpc.name == "acc_ats_band_power" and bpc.unit == "(m/s^2)^2" and bpc.t0 == 1.5 and bpc.side == "ATS"
    np.testing.assert_allclose(bpc.data, C.band_power(x, FS, dtype=np.float64), rtol=1e-10, atol=1e-14)
    assert max(b - a for a, b in ch.source.reads) < 12_000
    sc = C.scalogram_channel(ch, width=100, block=8000)
    np.testing.assert_allclose(sc.power, C.scalogram(x, FS, width=100).power, rtol=1e-5)
    assert sc.t_edges[0] == 1.5 and sc.t_edges[-1] == pytest.approx(1.5 + 60_000 / FS)


# --------------------------------------------------------------- errors
@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"freqs": [1000.0, 30000.0]}, "outside \\(0, 25600\\) Hz"),
        ({"freqs": [-5.0]}, "outside"),
        ({"norm": "l2"}, "normalisation 'l2' is unknown"),
        ({"omega0": 3.0}, "admissible only for omega0 >= 5"),
        ({"dtype": np.float32}, "dtype float32 is not supported"),
        ({"decimate": 0}, "decimate = 0"),
        ({"output": "phase"}, "output 'phase'"),
        ({"block": -1}, "block = -1"),
    ],
)
def test_bad_arguments(kwargs, needle):
    with pytest.raises(SignalError, match=needle):
        C.cwt(np.zeros(1000), FS, **kwargs)


def test_bad_signals():
    with pytest.raises(SignalError, match="NaN"):
        C.cwt(np.array([0.0, np.nan, 1.0]), FS)
    with pytest.raises(SignalError, match="empty"):
        C.cwt(np.zeros(0), FS)
    with pytest.raises(SignalError, match="1-D"):
        C.cwt(np.zeros((2, 100)), FS)
    with pytest.raises(SignalError, match="sample rate"):
        C.cwt(np.zeros(100), 0.0)
    with pytest.raises(SignalError, match="needs fs > 7000"):
        C.band_power(np.zeros(1000), 6000.0)
