"""Encoder, index and microphones of a synthetic recording.

Encoder: a 0-5 V pulse train whose rising edges lie at the crank angles
``tdc_offset + j 360/ppr + e_j`` (``e_j`` a fixed tooth-position error of
the wheel, ``e_0 = 0``); teeth ``ppr - m .. ppr - 1`` of each revolution are
absent on a wheel with ``m`` missing teeth, so that the first tooth after
the gap is the reference mark, at ``tdc_offset`` after firing TDC as the
channel map's ``tdc_offset_deg`` says.  Edges are band-limited (``tanh``
of the tooth phase, a transition of about two samples, as behind a DAQ's
anti-alias filter) so that slapsig's sub-sample edge timing applies.
Index: a once-per-revolution pulse of half a tooth pitch whose rising edge
is at ``tdc_offset``.

Microphones: each block side radiates as a monopole of area ``A``: at
distance ``r`` the pressure is ``rho A sigma a(t - r/c) / (4 pi r)``
(the far field of a monopole whose volume acceleration is ``A sigma a``;
``sigma`` the radiation efficiency of the engine spec).  A microphone hears its own side at
``d``, the far side at ``d + block diameter`` (times ``mic_far_gain``, the
block's shadow), and both again through a floor reflection (image source
at twice the height, times ``floor_reflection``); the delays are fractional
(applied in the frequency domain).  Then the radiation high-pass
(``mic_highpass_hz``, 2nd-order, causal) and the microphone's own noise.
"""

from __future__ import annotations

import numpy as np
import scipy.fft as sfft
import scipy.signal as sps

from slapsig.synthetic.spec import EngineSignalSpec

__all__ = ["encoder_signal", "index_signal", "microphone_paths", "radiate"]

_OTHER = {"TS": "ATS", "ATS": "TS"}


def _sharpness(spec: EngineSignalSpec) -> float:
    f_tooth = spec.rpm * spec.ppr / 60.0
    return max(1.5, spec.fs / (2.0 * np.pi * f_tooth))


def encoder_signal(spec: EngineSignalSpec, rng: np.random.Generator, crank_deg: np.ndarray) -> np.ndarray:
    """The encoder's volts at the samples whose true crank angles are ``crank_deg``."""
    pitch = 360.0 / spec.ppr
    err = rng.normal(0.0, spec.tooth_error_deg, spec.ppr)
    err[0] = 0.0
    j0 = int(np.floor((crank_deg[0] - spec.tdc_offset_deg) / pitch)) - 2
    j1 = int(np.ceil((crank_deg[-1] - spec.tdc_offset_deg) / pitch)) + 2
    j = np.arange(j0, j1 + 1)
    edges = spec.tdc_offset_deg + j * pitch + err[np.mod(j, spec.ppr)]
    q = np.interp(crank_deg, edges, j.astype(np.float64))
    s = np.sin(2.0 * np.pi * q)
    big_k = _sharpness(spec)
    tooth = np.floor(q).astype(np.int64)
    absent = np.mod(tooth, spec.ppr) >= spec.ppr - spec.missing_teeth
    u = np.where(absent, -np.tanh(big_k * np.abs(s)), np.tanh(big_k * s))
    v = 2.5 + 2.5 * u / np.tanh(big_k)
    return v + rng.normal(0.0, spec.encoder_noise_v, v.size) if spec.encoder_noise_v else v


def index_signal(spec: EngineSignalSpec, rng: np.random.Generator, crank_deg: np.ndarray) -> np.ndarray:
    """The index channel's volts: rising edge at ``tdc_offset`` (+ 360 k), half a pitch wide."""
    width = 180.0 / spec.ppr
    w = spec.rpm * 6.0 / spec.fs  # one sample of rotation, deg
    u = np.mod(crank_deg - spec.tdc_offset_deg + 180.0, 360.0) - 180.0
    v = 2.5 * (np.tanh(u / w) - np.tanh((u - width) / w))
    return v + rng.normal(0.0, spec.encoder_noise_v, v.size) if spec.encoder_noise_v else v


def microphone_paths(spec: EngineSignalSpec, distance: float, block_width: float, air_density: float, sigma: float):
    """The paths into each microphone: ``{mic side: [(block side, delay s, gain Pa per m/s^2), ...]}``."""
    h2 = (2.0 * spec.mic_height_m) ** 2
    out = {}
    for mic in ("TS", "ATS"):
        paths = []
        for src, r, g in ((mic, distance, 1.0), (_OTHER[mic], distance + block_width, spec.mic_far_gain)):
            if g == 0.0:
                continue
            coef = air_density * spec.radiating_area_m2 * sigma / (4.0 * np.pi)
            paths.append((src, r / spec.sound_speed, g * coef / r))
            if spec.floor_reflection:
                rr = float(np.hypot(r, np.sqrt(h2)))
                paths.append((src, rr / spec.sound_speed, g * spec.floor_reflection * coef / rr))
        out[mic] = paths
    return out


def radiate(spec: EngineSignalSpec, block: dict[str, np.ndarray], paths) -> dict[str, np.ndarray]:
    """Sound pressure at each microphone from the block sides' accelerations ``block`` (full
    grid; its ends are tapered over 10 ms, which the caller keeps outside the record)."""
    n = next(iter(block.values())).size
    longest = max(d for p in paths.values() for _, d, _ in p)
    nfft = sfft.next_fast_len(n + int(np.ceil(longest * spec.fs)) + 64, real=True)
    m = min(int(0.01 * spec.fs), n // 4)
    taper = np.ones(n)
    ramp = 0.5 * (1.0 - np.cos(np.pi * np.arange(m) / m))
    taper[:m], taper[n - m :] = ramp, ramp[::-1]
    spectra = {s: sfft.rfft(x * taper, nfft) for s, x in block.items()}
    f = sfft.rfftfreq(nfft, 1.0 / spec.fs)
    sos = sps.butter(2, spec.mic_highpass_hz, btype="highpass", fs=spec.fs, output="sos")
    out = {}
    for mic, plist in paths.items():
        spec_sum = np.zeros(f.size, dtype=np.complex128)
        for src, delay, gain in plist:
            spec_sum += gain * spectra[src] * np.exp(-2j * np.pi * f * delay)
        out[mic] = sps.sosfilt(sos, sfft.irfft(spec_sum, nfft)[:n])
    return out
