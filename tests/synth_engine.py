"""Synthetic engine signals with known ground truth for the angle, encoder and
pressure tests (not a test module: helpers only).

The shaft angle is an analytic function of time, so the true angle, speed
and angular acceleration are known at every instant.  Encoder pulse trains
are band-limited square waves in angle (``tanh(K sin)``: edges of finite
rise time, as behind a DAQ anti-alias filter), so edges carry sub-sample
timing information.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from model.spec import Geometry

#: Honda CRF450R cranktrain (seed 004 Table 1: bore, stroke); the rod length
#: and compression ratio are assumed (typical values) for synthetic traces.
GEOMETRY = Geometry(bore=0.096, stroke=0.0621, conrod_length=0.1075, compression_ratio=12.0)


@dataclass(frozen=True)
class Motion:
    """Shaft angle theta(t) = theta0 + w0 t + sum_k a_k sin(W_k t + p_k), in degrees.

    ``fluct`` holds (relative speed amplitude, multiple of the cycle
    frequency rpm/120, phase) triples.
    """

    rpm: float = 3500.0
    theta0_deg: float = 1.3
    fluct: tuple[tuple[float, float, float], ...] = ()

    @property
    def w0(self) -> float:  # deg/s
        return self.rpm * 6.0

    def _terms(self):
        fc = self.rpm / 120.0
        for eps, k, ph in self.fluct:
            big_w = 2 * np.pi * fc * k
            yield eps * self.w0 / big_w, big_w, ph  # amplitude in deg

    def theta(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        out = self.theta0_deg + self.w0 * t
        for a, big_w, ph in self._terms():
            out = out + a * (np.sin(big_w * t + ph) - np.sin(ph))
        return out

    def speed_rad_s(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        out = np.full_like(t, self.w0)
        for a, big_w, ph in self._terms():
            out = out + a * big_w * np.cos(big_w * t + ph)
        return np.radians(out)

    def accel_rad_s2(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        out = np.zeros_like(t)
        for a, big_w, ph in self._terms():
            out = out - a * big_w**2 * np.sin(big_w * t + ph)
        return np.radians(out)

    def time_of(self, theta: np.ndarray) -> np.ndarray:
        """Invert theta(t) by Newton iterations (theta increasing)."""
        theta = np.asarray(theta, dtype=np.float64)
        t = (theta - self.theta0_deg) / self.w0
        for _ in range(30):
            t = t - (self.theta(t) - theta) / np.degrees(self.speed_rad_s(t))
        return t


def encoder_signal(
    motion: Motion,
    t: np.ndarray,
    ppr: int = 60,
    *,
    missing_teeth: int = 0,
    drop: tuple[int, ...] = (),
    extra: tuple[int, ...] = (),
    jitter_deg: float = 0.0,
    noise: float = 0.0,
    sharpness: float = 2.5,
    seed: int = 0,
) -> np.ndarray:
    """A 0-5 V tooth pulse train; rising edges at shaft angles k*360/ppr (+ jitter).

    Teeth ``0 .. missing_teeth-1`` of every revolution are absent (their gap
    is the reference: tooth ``missing_teeth`` is the first after it, at shaft
    angle ``missing_teeth*360/ppr``); ``drop`` removes tooth numbers
    (global, counted from angle 0); ``extra`` adds a narrow spike in the
    low half of each of these (global) tooth numbers.
    """
    rng = np.random.default_rng(seed)
    pitch = 360.0 / ppr
    theta = motion.theta(t)
    if jitter_deg:
        kmax = int(theta[-1] / pitch) + 3
        edge_ang = np.arange(-2, kmax) * pitch + rng.normal(0.0, jitter_deg, kmax + 2)
        q = np.interp(theta, edge_ang, np.arange(-2, kmax).astype(float))
    else:
        q = theta / pitch
    s = np.sin(2 * np.pi * q)
    tooth = np.floor(q).astype(np.int64)
    absent = np.isin(tooth % ppr, np.arange(missing_teeth)) | np.isin(tooth, np.asarray(drop, dtype=np.int64))
    u = np.where(absent, -np.tanh(sharpness * np.abs(s)), np.tanh(sharpness * s))
    v = 2.5 + 2.5 * u / np.tanh(sharpness)
    fs = 1.0 / (t[1] - t[0])
    for k in extra:
        te = motion.time_of(np.array([(k + 0.75) * pitch]))[0]
        v = v + 5.0 * np.exp(-0.5 * ((t - te) * fs / 0.7) ** 2)
    if noise:
        v = v + rng.normal(0.0, noise, t.size)
    return v


def index_signal(motion: Motion, t: np.ndarray, angle_deg: float = 100.0, width_deg: float = 6.0) -> np.ndarray:
    """Once-per-revolution 0-5 V pulse whose rising edge is at shaft angle ``angle_deg``."""
    u = np.mod(motion.theta(t) - angle_deg + 180.0, 360.0) - 180.0
    w = 0.6  # transition over ~1.5 samples at 3500 rpm and 51.2 kHz (band-limited edge)
    return 2.5 * (np.tanh(u / w) - np.tanh((u - width_deg) / w))


def slider_volume(crank_deg: np.ndarray, g: Geometry = GEOMETRY) -> np.ndarray:
    """Cylinder volume from the slider-crank (independent of slapsig's)."""
    r, l = g.stroke / 2, g.conrod_length
    a = np.pi * g.bore**2 / 4
    th = np.radians(crank_deg)
    x = r * (1 - np.cos(th)) + l - np.sqrt(l**2 - (r * np.sin(th)) ** 2)
    return a * g.stroke / (g.compression_ratio - 1) + a * x


def fired_pressure(
    crank_deg: np.ndarray,
    g: Geometry = GEOMETRY,
    *,
    p_intake: float = 0.9e5,
    p_exhaust: float = 1.1e5,
    gamma: float = 1.33,
    q_in: float = 900.0,
    soc_deg: float = -12.0,
    duration_deg: float = 55.0,
    ivc_deg: float = 570.0,
    evo_deg: float = 140.0,
) -> np.ndarray:
    """Single-zone fired cycle with a Wiebe heat release (0 = firing TDC).

    Adiabatic polytropic compression from IVC, heat ``q_in`` J released with
    a Wiebe function (a = 5, m = 2) from ``soc_deg``, polytropic expansion
    to EVO, constant pressures during exhaust and intake (linear blow-down
    from EVO to BDC, and back to intake from 360 to 380).  Returns p in Pa
    at each crank angle (any real values, taken modulo 720).
    """
    th = np.mod(np.asarray(crank_deg, dtype=np.float64), 720.0)
    # integrate dp/dth = -gamma p/V dV/dth + (gamma-1)/V dQ/dth on a fine grid from IVC
    step = 0.05
    grid = np.arange(ivc_deg - 720.0, evo_deg + step / 2, step)
    vol = slider_volume(grid, g)
    dv = np.gradient(vol, step)
    x = np.clip((grid - soc_deg) / duration_deg, 0, None)
    xb = 1 - np.exp(-5.0 * x**3)
    dq = q_in * np.gradient(xb, step)
    p = np.empty_like(grid)
    p[0] = p_intake
    a_ = -gamma * dv / vol
    b_ = (gamma - 1) * dq / vol
    for i in range(grid.size - 1):  # Heun's method on the fine step
        k1 = a_[i] * p[i] + b_[i]
        k2 = a_[i + 1] * (p[i] + step * k1) + b_[i + 1]
        p[i + 1] = p[i] + 0.5 * step * (k1 + k2)
    closed = np.interp(np.where(th >= ivc_deg, th - 720.0, th), grid, p)
    p_evo = p[-1]
    out = np.where((th >= ivc_deg) | (th <= evo_deg), closed, np.nan)
    blow = (th > evo_deg) & (th <= 180.0)
    out[blow] = p_evo + (p_exhaust - p_evo) * (th[blow] - evo_deg) / (180.0 - evo_deg)
    exh = (th > 180.0) & (th <= 360.0)
    out[exh] = p_exhaust
    ind = (th > 360.0) & (th < ivc_deg)
    out[ind] = np.where(th[ind] < 380.0, p_exhaust + (p_intake - p_exhaust) * (th[ind] - 360.0) / 20.0, p_intake)
    return out


def engine_recording(
    motion: Motion,
    *,
    duration_s: float = 0.4,
    fs: float = 51200.0,
    tdc_shaft_deg: float = 250.0,
    ppr: int = 60,
    missing_teeth: int = 0,
    index_deg: float | None = 100.0,
    tdc_offset_deg: float | None = None,
    pressure=None,
    pressure_noise_pa: float = 0.0,
    encoder: bool = True,
    speed_rpm: float | None = None,
    engine: str | None = None,
    seed: int = 0,
):
    """A Recording of a single-cylinder engine with known crank angle.

    Firing TDC is at shaft angle ``tdc_shaft_deg`` (+ 720 k), so the crank
    angle is ``motion.theta(t) - tdc_shaft_deg`` plus the whole cycles that
    put the first sample's angle in [0, 720) (slapsig's numbering: cycle 0
    is the one the recording starts in).  ``pressure`` is a
    ``model.cylinder_pressure.PressureTrace`` (or None for no pressure channel).
    Returns ``(recording, crank(t) function)``.
    """
    from slapsig import Channel, Recording
    from slapsig.io.recording import EncoderInfo, RecordingMeta

    t = np.arange(0.0, duration_s, 1.0 / fs)
    chans = []
    if encoder:
        info = EncoderInfo(ppr, missing_teeth, tdc_offset_deg)
        chans.append(
            Channel.from_array(
                encoder_signal(motion, t, ppr, missing_teeth=missing_teeth, seed=seed),
                fs,
                "encoder",
                role="encoder",
                encoder=info,
            )
        )
        if index_deg is not None and missing_teeth == 0:
            chans.append(Channel.from_array(index_signal(motion, t, index_deg), fs, "index", role="encoder_index"))

    whole = 720.0 * np.floor((motion.theta(0.0) - tdc_shaft_deg) / 720.0)

    def crank(tt):
        return motion.theta(tt) - tdc_shaft_deg - whole

    if pressure is not None:
        p = pressure.at(crank(t))
        if pressure_noise_pa:
            p = p + np.random.default_rng(seed + 1).normal(0.0, pressure_noise_pa, t.size)
        chans.append(Channel.from_array(p, fs, "pressure", role="cylinder_pressure"))
    # an accelerometer at another rate and start, to check angles of other channels
    ta = 0.0013 + np.arange(0.0, duration_s - 0.003, 1.0 / 25600.0)
    chans.append(
        Channel.from_array(np.sin(np.radians(crank(ta))), 25600.0, "acc_ts", role="acceleration", side="TS", t0=0.0013)
    )
    meta = RecordingMeta(engine=engine, speed_rpm=speed_rpm, source_file="synthetic")
    return Recording(tuple(chans), meta), crank
