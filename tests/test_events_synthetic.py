"""Synthetic engine recordings with known slap-event onsets, for the event
tests (the generator, and tests that it makes what it claims).

A recording holds two block accelerometers (TS, ATS) of a single-cylinder
four-stroke at a fluctuating speed, with

* white noise and two stationary in-band tones (as much power as the
  in-band noise);
* combustion: a large low-frequency block response near firing TDC (below
  the band), and a louder power and exhaust stroke (0-300 deg, +6 dB of
  broadband noise in the band) that repeats every cycle;
* knock: in half the cycles, a 6.4 kHz burst (above the band) shortly after
  firing TDC;
* slap events at fixed crank angles (with jitter): damped sines of random
  frequency (600-2500 Hz), decay (0.3-1.5 ms) and phase on the side they
  hit, and 8 dB weaker and 0.15 ms later on the other side.

SNR of an event: the maximum of its noise-free CWT band power over the mean
band power of the background at its time (noise, tones and combustion noise),
both from :func:`slapsig.signal.wavelets.band_power` (450-3500 Hz, omega0 = 8).  This is
the SNR of the detector's characteristic function; because the band power
spreads a short burst over the wavelet's duration (about 2.5 ms at 1 kHz),
the instantaneous peak-power ratio of a burst is higher, by 0-8 dB for the
decays used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import pytest

from slapsig.io.recording import Channel, Recording, RecordingMeta
from slapsig.signal.wavelets import band_power

#: Crank angles of the events in each cycle (deg, 0 = firing TDC) and their sides.
EVENT_ANGLES = (15.0, 170.0, 345.0, 400.0, 530.0, 690.0)
EVENT_SIDES = ("TS", "ATS", "TS", "ATS", "TS", "ATS")
COUPLING = 10 ** (-8 / 20)  # the other side sees an event 8 dB weaker
CROSS_DELAY = 0.15e-3  # and this much later


class KnownAngle:
    """Crank angle known analytically: ``angle(t)`` and a ``cycles`` table,
    the part of :class:`slapsig.crank.angle.CrankAngle` the detector uses."""

    def __init__(self, t: np.ndarray, deg: np.ndarray):
        self._t = np.asarray(t, dtype=np.float64)
        self._deg = np.asarray(deg, dtype=np.float64)
        first = int(np.ceil(self._deg[0] / 720.0))
        last = int(np.floor(self._deg[-1] / 720.0)) - 1
        cyc = np.arange(first, last + 1)
        self.cycles = pd.DataFrame(
            {
                "cycle": cyc,
                "t_start_s": np.interp(cyc * 720.0, self._deg, self._t),
                "t_end_s": np.interp((cyc + 1) * 720.0, self._deg, self._t),
            }
        )

    def angle(self, t):
        return np.interp(np.asarray(t, dtype=np.float64), self._t, self._deg)

    @property
    def n_cycles(self) -> int:
        return len(self.cycles)


@dataclass(frozen=True)
class Synthetic:
    rec: Recording
    ca: KnownAngle
    truth: pd.DataFrame  # time_s, crank_deg, cycle, side, freq_hz, tau_s
    fs: float


def _smooth_window(phase: np.ndarray, a: float, b: float, edge: float) -> np.ndarray:
    """1 inside [a, b] deg, raised-cosine edges of ``edge`` deg, 0 outside."""
    up = np.clip((phase - a) / edge + 0.5, 0, 1)
    down = np.clip((b - phase) / edge + 0.5, 0, 1)
    return np.sin(0.5 * np.pi * np.minimum(up, down)) ** 2


def make_synthetic(
    snr_db: float,
    *,
    seed: int = 0,
    fs: float = 51200.0,
    duration: float = 0.5,
    rpm: float = 3500.0,
    fluctuation: float = 0.03,
    tones: bool = True,
    combustion: bool = True,
    knock: bool = True,
    hump_db: float = 6.0,
) -> Synthetic:
    """A two-accelerometer recording with slap events of the given SNR."""
    rng = np.random.default_rng(seed)
    n = int(round(duration * fs))
    t = np.arange(n) / fs
    f_cyc = rpm / 120.0
    # speed fluctuating at the first two cycle orders (combustion and compression)
    w = (
        rpm
        * 6.0
        * (1 + fluctuation * np.sin(2 * np.pi * f_cyc * t) + 0.5 * fluctuation * np.sin(4 * np.pi * f_cyc * t + 1.0))
    )
    deg = -100.0 + np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) / fs)])
    phase = np.mod(deg, 720.0)
    noise = rng.normal(0.0, 1.0, (2, n))
    base = noise.copy()
    if tones:
        p_noise_band = (3500.0 - 450.0) / (fs / 2)
        a = np.sqrt(p_noise_band)  # each tone a^2/2; the two together = in-band noise power
        base += a * np.sin(2 * np.pi * 1230.0 * t) + a * np.sin(2 * np.pi * 2870.0 * t + 0.3)
    bp_base = np.array([np.mean(band_power(base[k], fs, decimate=8)[50:-50]) for k in range(2)])
    bp_noise = np.array([np.mean(band_power(noise[k], fs, decimate=8)[50:-50]) for k in range(2)])
    x = base.copy()
    hump = np.zeros(n)
    if combustion:
        d = (phase + 360.0) % 720.0 - 360.0
        x += 30.0 * np.exp(-0.5 * (d / 25.0) ** 2) * np.sin(2 * np.pi * 120.0 * t)
        hump = _smooth_window(phase, 0.0, 300.0, 120.0)
        g = np.sqrt(10 ** (hump_db / 10) - 1.0)  # extra noise: +hump_db over the noise alone
        x += g * hump * rng.normal(0.0, 1.0, (2, n))
    else:
        g = 0.0
    if knock:
        cyc = np.floor(deg / 720.0)
        for c in np.unique(cyc):
            if rng.random() < 0.5:
                continue
            tk = np.interp(720.0 * c + 10.0 + 10.0 * rng.random(), deg, t)
            m = t >= tk
            tt = t[m] - tk
            rise = np.where(tt < 0.4e-3, np.sin(np.pi * tt / 0.8e-3) ** 2, 1.0)
            x[:, m] += 20.0 * rise * np.exp(-tt / 0.8e-3) * np.sin(2 * np.pi * 6400.0 * tt)
    rows = []
    seg_n = 4096
    for c in range(int(np.floor(deg[0] / 720.0)), int(np.floor(deg[-1] / 720.0)) + 1):
        for a_deg, side in zip(EVENT_ANGLES, EVENT_SIDES, strict=True):
            th = 720.0 * c + a_deg + rng.normal(0.0, 2.0)
            if th < deg[0] + 10.0 or th > deg[-1] - 40.0:
                continue
            t_on = float(np.interp(th, deg, t))
            f = rng.uniform(600.0, 2500.0)
            tau = rng.uniform(0.3e-3, 1.5e-3)
            ph = rng.uniform(0.0, 2 * np.pi)
            k = 0 if side == "TS" else 1
            # scale to the SNR: noise-free band-power maximum over the background's
            tt = np.arange(seg_n - 1024) / fs
            unit = np.exp(-tt / tau) * np.sin(2 * np.pi * f * tt + ph)
            seg = np.zeros(seg_n)
            seg[1024:] = unit
            peak = float(np.max(band_power(seg, fs)))
            bg = bp_base[k] + g**2 * hump[int(t_on * fs)] * bp_noise[k]
            amp = np.sqrt(10 ** (snr_db / 10) * bg / peak)
            for kk, scale, delay in ((k, 1.0, 0.0), (1 - k, COUPLING, CROSS_DELAY)):
                m = t >= t_on + delay
                tt = t[m] - (t_on + delay)
                x[kk, m] += scale * amp * np.exp(-tt / tau) * np.sin(2 * np.pi * f * tt + ph)
            rows.append(
                {
                    "time_s": t_on,
                    "crank_deg": th,
                    "cycle": int(np.floor(th / 720.0)),
                    "side": side,
                    "freq_hz": f,
                    "tau_s": tau,
                }
            )
    truth = pd.DataFrame(rows).sort_values("time_s").reset_index(drop=True)
    chans = (
        Channel.from_array(x[0], fs, "acc_ts", role="acceleration", side="TS"),
        Channel.from_array(x[1], fs, "acc_ats", role="acceleration", side="ATS"),
    )
    rec = Recording(chans, RecordingMeta(engine=None, speed_rpm=rpm, source_file="synthetic"))
    return Synthetic(rec, KnownAngle(t, deg), truth, fs)


def match_events(detected: np.ndarray, truth: np.ndarray, tol: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """One-to-one matching of detected to true times, nearest first, within ``tol``.

    Returns (index into detected or -1 for each truth, onset error for each
    matched truth).
    """
    det = np.asarray(detected, dtype=np.float64)
    tr = np.asarray(truth, dtype=np.float64)
    pairs = []
    for i, t in enumerate(tr):
        for j in np.flatnonzero(np.abs(det - t) <= tol):
            pairs.append((abs(det[j] - t), i, j))
    pairs.sort()
    which = np.full(tr.size, -1)
    used = set()
    for _, i, j in pairs:
        if which[i] < 0 and j not in used:
            which[i] = j
            used.add(j)
    err = np.array([det[which[i]] - tr[i] for i in range(tr.size) if which[i] >= 0])
    return which, err


# --------------------------------------------------- the generator's claims
def test_event_snr_is_band_power_ratio():
    # one event, no other sources: its band-power maximum over the noise's mean is the SNR asked for
    s = make_synthetic(12.0, seed=3, tones=False, combustion=False, knock=False, duration=0.2)
    x = s.rec["acc_ts"].data
    clean = np.random.default_rng(3).normal(0.0, 1.0, x.size)  # the same noise draw
    bp_sig = band_power(x - clean, s.fs, decimate=1)
    bp_noise = np.mean(band_power(clean, s.fs, decimate=8)[50:-50])
    first = s.truth[s.truth["side"] == "TS"].iloc[0]
    i0 = int(first["time_s"] * s.fs)
    win = slice(i0 - int(1e-3 * s.fs), i0 + int(3e-3 * s.fs))
    # the ATS event's cross-talk may overlap, so compare against the TS event's own maximum window
    assert 10 * np.log10(np.max(bp_sig[win]) / bp_noise) == pytest.approx(12.0, abs=0.5)


def test_angle_fluctuates_and_cycles_are_complete():
    s = make_synthetic(10.0, seed=1, duration=0.3)
    t = np.arange(s.rec["acc_ts"].n) / s.fs
    rate = np.gradient(s.ca.angle(t), t) / 6.0
    assert rate.max() - rate.min() > 0.06 * 3500  # +-3 % and +-1.5 % at the first two cycle orders
    cyc = s.ca.cycles
    assert len(cyc) >= 7
    np.testing.assert_allclose(s.ca.angle(cyc["t_start_s"].to_numpy()), cyc["cycle"].to_numpy() * 720.0, atol=1e-9)
    # six events per cycle at their angles (+- jitter)
    ph = np.mod(s.truth["crank_deg"].to_numpy(), 720.0)
    d = np.min(np.abs(ph[:, None] - np.array(EVENT_ANGLES)[None, :]), axis=1)
    assert np.all(d < 10)


def test_match_events_is_one_to_one():
    which, err = match_events(np.array([1.0, 1.0004, 2.5]), np.array([1.0002, 2.0, 2.5001]), tol=1e-3)
    assert list(which) == [0, -1, 2] or list(which) == [1, -1, 2]
    assert len(err) == 2
