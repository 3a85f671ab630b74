"""What the block carries besides the events: combustion, tones, knock, mains.

All on the generator's extended time grid (pre-roll included), in m/s^2 of
the block surface, except :func:`mains` (volts of pickup) and the knock's
pressure oscillation (Pa).

- Combustion, low frequency: the gas force ``(p - p_crankcase) A_bore``
  through the block's low modes, each a resonator ``omega s / (s^2 + 2 zeta
  omega s + omega^2)`` (bilinear transform), scaled to ``combustion_peak``
  (assumed shape: the block's rigid-body and low modes answer the pressure
  rise; seed 004 section 8 puts the combustion response below the slap band).
- Combustion noise, in band: white noise shaped by the positive
  pressure-rise rate ``max(dp/dt, 0)`` (its maximum 1), through the same
  block modes the slaps excite, scaled so that its RMS where the shape
  exceeds 1/2 is ``combustion_noise``.
- Stationary tones: sines of fixed frequency and random phase.
- Knock: in a fraction of the cycles, a ringing of the chamber's first
  acoustic mode (``knock_hz``) starting 3-10 deg after that cycle's peak
  pressure, on the pressure and on both accelerometers.
- Mains: 50 Hz pickup with odd harmonics to the 9th (1/k) and even ones (0.2/k).
"""

from __future__ import annotations

import numpy as np
import scipy.signal as sps

from slapsig.synthetic.bursts import ModalExcitation, event_peaks, poles, synthesise
from slapsig.synthetic.spec import EngineSignalSpec

__all__ = ["combustion", "combustion_noise", "tones", "knock", "mains"]

#: Impact duration that starts a knock ringing, s (assumed: the end-gas auto-ignites
#: within a few tens of microseconds).
KNOCK_RISE_S = 5e-5


def combustion(spec: EngineSignalSpec, force: np.ndarray, span: slice) -> np.ndarray:
    """The block's low-frequency response to the gas force ``force`` (N), peak ``combustion_peak`` over ``span``."""
    out = np.zeros(force.size)
    if spec.combustion_peak == 0.0 or not spec.combustion_modes:
        return out
    x = force - force[0]  # start at rest
    for f, z in spec.combustion_modes:
        w = 2.0 * np.pi * f
        b, a = sps.bilinear([w, 0.0], [1.0, 2.0 * z * w, w * w], fs=spec.fs)
        out += sps.lfilter(b, a, x)
    peak = float(np.abs(out[span]).max())
    return out * (spec.combustion_peak / peak) if peak > 0 else out


def combustion_noise(
    spec: EngineSignalSpec,
    rng: np.random.Generator,
    pressure: np.ndarray,
    block_f: np.ndarray,
    block_zeta: np.ndarray,
    span: slice,
) -> dict[str, np.ndarray]:
    """In-band combustion noise on the TS and ATS sides (module docstring)."""
    n = pressure.size
    if spec.combustion_noise == 0.0:
        return {"TS": np.zeros(n), "ATS": np.zeros(n)}
    rate = np.gradient(pressure) * spec.fs
    shape = np.clip(rate, 0.0, None)
    shape = np.convolve(shape, np.ones(16) / 16.0, mode="same")  # 0.3 ms: the burn is smooth
    shape /= max(float(shape[span].max()), 1e-300)
    drive = rng.standard_normal(n) * shape
    loud = shape[span] > 0.5
    drive_c = drive.astype(np.complex128)
    # one source, two paths: each side its own modal weights
    weights = {s: rng.uniform(0.3, 1.0, block_f.size) * rng.choice([-1.0, 1.0], block_f.size) for s in ("TS", "ATS")}
    out = {"TS": np.zeros(n), "ATS": np.zeros(n)}
    for i, p in enumerate(poles(block_f, block_zeta, spec.fs)):
        y = sps.lfilter([1.0], [1.0, -p], drive_c).imag
        for side in out:
            out[side] += weights[side][i] * y
    for y in out.values():
        rms = float(np.sqrt(np.mean(y[span][loud] ** 2))) if loud.any() else 0.0
        if rms > 0:
            y *= spec.combustion_noise / rms
    return out


def tones(spec: EngineSignalSpec, rng: np.random.Generator, t: np.ndarray) -> dict[str, np.ndarray]:
    """The stationary tones on the TS and ATS sides."""
    out = {"TS": np.zeros(t.size), "ATS": np.zeros(t.size)}
    for f, a in spec.tones:
        for side, gain in (("TS", 1.0), ("ATS", float(rng.uniform(0.6, 1.2)))):
            out[side] += a * gain * np.sin(2.0 * np.pi * f * t + rng.uniform(0.0, 2.0 * np.pi))
    return out


def knock(
    spec: EngineSignalSpec, rng: np.random.Generator, onsets_s: np.ndarray, n: int, t_start: float
) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """Knock ringing starting at ``onsets_s``: TS and ATS (m/s^2), pressure (Pa) and each knock's factor."""
    k = onsets_s.size
    factor = rng.uniform(0.5, 1.5, k)
    if k == 0:
        return {"TS": np.zeros(n), "ATS": np.zeros(n)}, np.zeros(n), factor

    def ring(peak: np.ndarray) -> np.ndarray:
        unit = ModalExcitation(
            np.arange(k),
            onsets_s,
            np.full(k, KNOCK_RISE_S),
            np.full(k, spec.knock_hz),
            np.full(k, spec.knock_damping),
            np.zeros(k, dtype=np.int64),
            np.ones(k),
        )
        raw, _ = event_peaks(unit, k, spec.fs, spec.band_hz)
        return synthesise(unit.scaled(peak / raw), n, spec.fs, t_start)

    acc = {side: ring(spec.knock_amplitude * factor * rng.uniform(0.7, 1.3, k)) for side in ("TS", "ATS")}
    return acc, ring(spec.knock_bar * 1e5 * factor), factor


def mains(spec: EngineSignalSpec, rng: np.random.Generator, t: np.ndarray, names: list[str]) -> dict[str, np.ndarray]:
    """Mains pickup in volts on each channel of ``names`` (module docstring); each draws its own phases."""
    if spec.mains_v == 0.0:
        return {nm: np.zeros(t.size) for nm in names}
    ks = [k for k in range(1, 10) if k * spec.mains_hz < spec.fs / 2.0]
    amp = np.array([spec.mains_v * ((1.0 / k) if k % 2 else (0.2 / k)) for k in ks])
    coefs = {nm: amp * np.exp(1j * rng.uniform(0.0, 2.0 * np.pi, len(ks))) for nm in names}
    base = np.exp(2j * np.pi * spec.mains_hz * t)
    z = base.copy()
    out = {nm: np.zeros(t.size) for nm in names}
    for i in range(len(ks)):  # e^(i k w t) by products: one complex exponential for all harmonics
        if i:
            z *= base
        for nm in names:
            c = coefs[nm][i]
            out[nm] += c.real * z.imag + c.imag * z.real  # Im(c e^(i k w t))
    return out
