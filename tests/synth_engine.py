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


# ------------------------------------------------------------ a running engine's block signals
# A generator of block accelerometer and microphone signals shaped like a running engine, for the
# event detector's tests: events that ring longer than the gaps between them, classes that repeat
# at an angle every cycle, stationary tones, hum, combustion, knock and broadband noise.  Written
# from the physics, not from the detector: each event is a force pulse through the block's modes
# (exact at any sub-sample onset), seen by the other side's accelerometer later and weaker through
# another mix of the same modes, and by the microphones after the acoustic delay with a reflection.


@dataclass(frozen=True)
class Mode:
    """A block mode: natural frequency in Hz and damping ratio."""

    freq_hz: float
    damping: float


@dataclass(frozen=True)
class EventClass:
    """Events that repeat at one crank angle every cycle.

    ``side`` is the side struck (``TS``/``ATS``) or ``both`` (a valve event,
    alike on both sides); ``amplitude`` the mean peak acceleration (m/s^2) on
    the struck side's accelerometer; ``spread`` the relative amplitude
    scatter (uniform +-); ``presence`` the chance that a cycle holds it.
    ``weights`` are the complex participations of the modes (struck side),
    ``cross_weights`` those seen by the other side.
    """

    crank_deg: float
    side: str
    kind: str
    amplitude: float
    modes: tuple[Mode, ...]
    weights: tuple[complex, ...]
    cross_weights: tuple[complex, ...]
    jitter_deg: float = 0.5
    spread: float = 0.3
    presence: float = 1.0
    name: str = ""


def pulse_response(t: np.ndarray, modes, weights, rise_s: float) -> np.ndarray:
    """Acceleration of modes ``weights`` driven by a half-sine force pulse
    rising over ``rise_s`` (lasting ``2 rise_s``) that starts at ``t = 0``;
    zero before.  Closed form (convolution of the pulse with each mode's
    ``Im exp(s t)`` impulse response), exact at any ``t``."""
    t = np.asarray(t, dtype=np.float64)
    T = 2.0 * rise_s
    c = np.pi / T
    out = np.zeros_like(t)
    on = t >= 0
    tt = t[on]
    u = np.minimum(tt, T)
    for m, w in zip(modes, weights, strict=True):
        wn = 2 * np.pi * m.freq_hz
        s = complex(-m.damping * wn, wn * np.sqrt(1 - m.damping**2))
        f = ((np.exp((1j * c - s) * u) - 1) / (1j * c - s) - (np.exp((-1j * c - s) * u) - 1) / (-1j * c - s)) / 2j
        out[on] += np.imag(w * np.exp(s * tt) * f)
    return out


def _unit_peak(modes, weights, rise_s: float, fs: float) -> float:
    t = np.arange(0.0, 0.03, 1.0 / (8 * fs))
    return float(np.max(np.abs(pulse_response(t, modes, weights, rise_s))))


@dataclass(frozen=True)
class BusyEngine:
    """A recording plan: speed, cycles, event classes and background (SI units).

    ``snr_db`` sets the broadband noise so that the median event has that
    in-band SNR (peak of the event alone, band-passed 450-3500 Hz, over the
    band-passed noise RMS: the shared cases' definition).  ``event_scale``
    scales the events in the signals only (0: the same record's background
    alone, for false-alarm rates); the background has random numbers of its
    own, so it does not change with the events.
    """

    classes: tuple[EventClass, ...]
    rpm: float = 3000.0
    n_cycles: int = 8
    fluct: float = 0.01
    cycle_var: float = 0.003
    fs: float = 51200.0
    rise_s: float = 0.15e-3
    cross_delay_s: float = 0.15e-3
    cross_ratio: float = 0.35
    mic_distance: float = 1.0
    mic_reflection: tuple[float, float] = (2.5e-3, 0.4)
    tones: tuple[tuple[float, float], ...] = ((1400.0, 1.5),)
    hum: float = 1.0
    combustion: float = 3.0
    knock: tuple[int, float, float] = (0, 6800.0, 0.0)
    snr_db: float = 18.0
    start_deg: float = 100.0
    ppr: int = 60
    missing_teeth: int = 0
    seed: int = 0
    event_scale: float = 1.0


def _band_rms(x: np.ndarray, fs: float) -> float:
    from scipy import signal as _sig

    sos = _sig.butter(4, [450.0, 3500.0], btype="band", fs=fs, output="sos")
    return float(np.sqrt(np.mean(_sig.sosfiltfilt(sos, x) ** 2)))


def busy_engine(plan: BusyEngine, *, with_snr: bool = True):
    """The recording of ``plan`` and its ground truth.

    Returns ``(recording, truth, crank)``: a Recording with channels acc_ts,
    acc_ats, mic_ts, mic_ats (SI), pressure, encoder (and index without
    missing teeth), engine ``honda-crf450r``; a DataFrame with one row per
    event (cycle, crank_deg in the cycle, time_s, side, kind, name,
    amplitude, snr_db, label); and the crank angle as a function of time.
    """
    import pandas as pd
    from scipy import signal as _sig

    from slapsig import Channel, Recording
    from slapsig.io.recording import EncoderInfo, RecordingMeta

    rng = np.random.default_rng(plan.seed)
    fs = plan.fs
    w0 = plan.rpm * 6.0
    cyc_s = 720.0 / w0
    duration = plan.n_cycles * cyc_s
    # speed: once per revolution (+-fluct) and a slow cycle-to-cycle drift
    motion = Motion(
        rpm=plan.rpm,
        theta0_deg=0.0,
        fluct=((plan.fluct, 2.0, rng.uniform(0, 2 * np.pi)), (plan.cycle_var, 0.37, rng.uniform(0, 2 * np.pi))),
    )
    tdc_shaft = -plan.start_deg  # the record starts start_deg after firing TDC
    n = int(round(duration * fs))
    t = np.arange(n) / fs

    def crank(tt):
        return motion.theta(tt) - tdc_shaft

    acc = {"TS": np.zeros(n), "ATS": np.zeros(n)}
    rows = []
    a_end = crank(t[-1])
    k_cycles = range(int(np.floor(crank(0.0) / 720.0)), int(np.ceil(a_end / 720.0)) + 1)
    for cl in plan.classes:
        peak1 = _unit_peak(cl.modes, cl.weights, plan.rise_s, fs)
        for k in k_cycles:
            if rng.uniform() > cl.presence:
                continue
            ang = 720.0 * k + cl.crank_deg + rng.normal(0.0, cl.jitter_deg)
            amp = cl.amplitude * (1.0 + rng.uniform(-cl.spread, cl.spread))
            if not (crank(0.0) < ang < a_end):
                continue
            t0 = float(motion.time_of(np.array([ang + tdc_shaft]))[0])
            i0 = max(0, int(np.floor(t0 * fs)))
            i1 = min(n, i0 + int(0.15 * fs))
            tt = t[i0:i1] - t0
            own = amp / peak1 * pulse_response(tt, cl.modes, cl.weights, plan.rise_s)
            g = plan.event_scale
            if cl.side == "both":
                acc["TS"][i0:i1] += g * own
                other = amp / peak1 * pulse_response(tt, cl.modes, cl.cross_weights, plan.rise_s)
                acc["ATS"][i0:i1] += g * other
            else:
                far = "ATS" if cl.side == "TS" else "TS"
                acc[cl.side][i0:i1] += g * own
                acc[far][i0:i1] += (
                    g
                    * plan.cross_ratio
                    * amp
                    / peak1
                    * pulse_response(tt - plan.cross_delay_s, cl.modes, cl.cross_weights, plan.rise_s)
                )
            src = own
            rows.append(
                {
                    "cycle": int(np.floor(ang / 720.0)),
                    "crank_deg": float(ang - 720.0 * np.floor(ang / 720.0)),
                    "time_s": t0,
                    "side": cl.side,
                    "kind": cl.kind,
                    "name": cl.name,
                    "amplitude": amp,
                    "_i0": i0,
                    "_src": src if with_snr else None,
                }
            )
    # background common to both accelerometers (each with its own noise)
    rng = np.random.default_rng([plan.seed, 1])
    crank_t = crank(t)
    pres = fired_pressure(crank_t)
    # combustion: the block's response to the pressure rise, a 300 Hz structure resonance
    # (damping 0.15) driven by dp/dt; the pressure smoothed over 0.3 ms first, because the
    # single-zone trace has kinks (EVO, the exhaust-intake ramps) a real cylinder does not
    from scipy import ndimage as _nd

    dp = np.gradient(_nd.gaussian_filter1d(pres, 0.3e-3 * fs), 1.0 / fs)
    wr = 2 * np.pi * 300.0
    b, a = _sig.bilinear([wr**2], [1.0, 2 * 0.15 * wr, wr**2], fs)
    comb = _sig.lfilter(b, a, dp)
    comb *= plan.combustion / max(np.max(np.abs(comb)), 1e-30)
    bg = comb + plan.hum * sum(np.sin(2 * np.pi * 50.0 * h * t + rng.uniform(0, 6.3)) / h for h in (1, 2, 3, 4))
    for f, amp in plan.tones:
        bg = bg + amp * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
    every, fk, ak = plan.knock
    if every and ak:
        for k in k_cycles:
            if k % every:
                continue
            t0 = float(motion.time_of(np.array([720.0 * k + 12.0 + rng.uniform(0, 10) + tdc_shaft]))[0])
            if not 0 < t0 < duration - 0.01:
                continue
            i0 = int(t0 * fs)
            tt = t[i0 : i0 + int(0.01 * fs)] - t0
            burst = ak * np.exp(-tt / 1.2e-3) * np.sin(2 * np.pi * fk * tt) * (1 - np.exp(-tt / 0.1e-3))
            bg[i0 : i0 + tt.size] += burst
    # broadband noise for the nominal median SNR
    unit_noise = rng.normal(0.0, 1.0, n)
    band_unit = _band_rms(unit_noise, fs)
    peaks = []
    if with_snr:
        sos = _sig.butter(4, [450.0, 3500.0], btype="band", fs=fs, output="sos")
        for r in rows:
            peaks.append(float(np.max(np.abs(_sig.sosfiltfilt(sos, np.pad(r["_src"], 2048))))))
    else:
        peaks = [r["amplitude"] for r in rows]
    peaks = np.asarray(peaks)
    sigma = float(np.median(peaks)) / 10 ** (plan.snr_db / 20.0) / band_unit if peaks.size else 1.0
    noise_band = sigma * band_unit
    out = {}
    for sd in ("TS", "ATS"):
        out[sd] = acc[sd] + bg + sigma * (unit_noise if sd == "TS" else rng.normal(0.0, 1.0, n))
    # microphones: the near side's surface, and the far side's weaker, after the acoustic
    # delay, with one reflection; Pa per m/s^2 assumed 0.01 (1 m away)
    delay = plan.mic_distance / 343.0
    mics = {}
    for sd, far in (("TS", "ATS"), ("ATS", "TS")):
        src = acc[sd] + 0.5 * acc[far]
        p = np.zeros(n)
        for dl, g in ((delay, 1.0), (delay + plan.mic_reflection[0], plan.mic_reflection[1])):
            sh = int(round(dl * fs))
            p[sh:] += g * src[: n - sh]
        mics[sd] = 0.01 * p + 0.01 * sigma * rng.normal(0.0, 1.0, n)
    truth = pd.DataFrame(rows)
    if not truth.empty:
        truth["snr_db"] = 20.0 * np.log10(peaks / noise_band)
        truth = truth.drop(columns=["_i0", "_src"]).sort_values("time_s").reset_index(drop=True)
        truth["label"] = np.where(truth["kind"] == "valve", "valve-coincident", "slap")
    # the encoder's reference: the index at shaft angle 0 (+360 k), or the first tooth after the gap ...
    enc = encoder_signal(motion, t, plan.ppr, missing_teeth=plan.missing_teeth, seed=plan.seed)
    chans = [
        Channel.from_array(out["TS"], fs, "acc_ts", role="acceleration", side="TS"),
        Channel.from_array(out["ATS"], fs, "acc_ats", role="acceleration", side="ATS"),
        Channel.from_array(mics["TS"], fs, "mic_ts", role="sound_pressure", side="TS"),
        Channel.from_array(mics["ATS"], fs, "mic_ats", role="sound_pressure", side="ATS"),
        Channel.from_array(pres, fs, "pressure", role="cylinder_pressure"),
    ]
    # ... which is tdc_offset after firing TDC: crank = shaft - tdc_shaft
    tdc_off = float(np.mod(-tdc_shaft + plan.missing_teeth * 360.0 / plan.ppr, 360.0))
    edges_info = EncoderInfo(plan.ppr, plan.missing_teeth, tdc_off)
    chans.append(Channel.from_array(enc, fs, "encoder", role="encoder", encoder=edges_info))
    if plan.missing_teeth == 0:
        chans.append(Channel.from_array(index_signal(motion, t, 0.0), fs, "index", role="encoder_index"))
    meta = RecordingMeta(engine="honda-crf450r", speed_rpm=plan.rpm, source_file="synthetic busy engine")
    return Recording(tuple(chans), meta), truth, crank


#: The valve events of the engine spec the generated recordings name (honda-crf450r), deg.
VALVES = {"EVO": 125.0, "IVO": 345.0, "EVC": 385.0, "IVC": 590.0}


def _modes(rng, k: int, lo: float, hi: float, damping: tuple[float, float]) -> tuple[Mode, ...]:
    f = np.sort(np.exp(rng.uniform(np.log(lo), np.log(hi), k)))
    return tuple(Mode(float(x), float(rng.uniform(*damping))) for x in f)


def _weights(rng, k: int, active: int) -> tuple[complex, ...]:
    w = np.zeros(k, dtype=complex)
    on = rng.choice(k, size=min(active, k), replace=False)
    w[on] = rng.choice([-1.0, 1.0], on.size) * rng.uniform(0.3, 1.0, on.size)
    return tuple(complex(x) for x in w)


def random_plan(
    seed: int,
    *,
    rpm: float | None = None,
    n_cycles: int = 8,
    events_per_cycle: int | None = None,
    n_modes: int | None = None,
    damping: tuple[float, float] = (0.01, 0.06),
    min_gap_s: float = 1e-3,
    snr_db: float | None = None,
    snr_spread_db: float = 8.0,
    valves: bool = True,
    tones: int | None = None,
    knock: bool | None = None,
    fluct: float | None = None,
    presence: float = 1.0,
    missing_teeth: int = 0,
) -> BusyEngine:
    """A random :class:`BusyEngine` in the ranges of issue 9's test matrix.

    Unset arguments are drawn: speed 1500-6000 rpm, 4-12 events per cycle
    (up to 4 of them valve events when ``valves``, at least 2 slaps), 2-4 block modes in
    0.8-3.2 kHz with ``damping``, slap angles at least ``min_gap_s`` apart
    (some at that gap), the median in-band SNR 6-22 dB with class means
    spread over +-``snr_spread_db / 2``, 0-2 in-band tones, knock in every
    third cycle half of the time, speed fluctuation up to 3 %.
    """
    rng = np.random.default_rng(seed)
    rpm = float(rng.uniform(1500, 6000) if rpm is None else rpm)
    n_ev = int(rng.integers(4, 13) if events_per_cycle is None else events_per_cycle)
    k = int(rng.integers(2, 5) if n_modes is None else n_modes)
    modes = _modes(rng, k, 800.0, 3200.0, damping)
    vmodes = _modes(rng, 2, 1500.0, 3200.0, damping)
    deg_per_s = rpm * 6.0
    gap_deg = min_gap_s * deg_per_s
    n_valve = min(4, n_ev - 2) if valves else 0
    n_slap = n_ev - n_valve
    valve_names = sorted(rng.choice(list(VALVES), size=n_valve, replace=False), key=list(VALVES).index)
    angles: list[float] = []
    taken = [VALVES[v] for v in valve_names]
    while len(angles) < n_slap:
        if angles and rng.uniform() < 0.3:  # a close pair: the second at 1-1.5 gaps
            a = angles[-1] + gap_deg * rng.uniform(1.0, 1.5)
        else:
            a = rng.uniform(0, 720)
        a = float(np.mod(a, 720.0))
        near = [abs((a - b + 360.0) % 720.0 - 360.0) for b in taken]
        # slaps keep 12 deg from the valve events (labels are decided by angle)
        vnear = [abs((a - VALVES[v] + 360.0) % 720.0 - 360.0) for v in valve_names]
        if min(near, default=1e9) >= gap_deg and min(vnear, default=1e9) >= 12.0:
            angles.append(a)
            taken.append(a)
    classes = []
    for i, a in enumerate(angles):
        side = "TS" if (i + rng.integers(0, 2)) % 2 == 0 else "ATS"
        classes.append(
            EventClass(
                a, side, "slap", float(10 ** (rng.uniform(-0.5, 0.5) * snr_spread_db / 20.0)), modes,
                _weights(rng, k, int(rng.integers(2, 4))), _weights(rng, k, k),
                jitter_deg=float(rng.uniform(0.2, 0.8)), presence=presence,
            )
        )
    for name in valve_names:
        w = _weights(rng, 2, 2)
        cross = tuple(complex(x * rng.uniform(0.8, 1.2)) for x in w)
        classes.append(
            EventClass(
                VALVES[name] + float(rng.uniform(-0.5, 1.5)), "both", "valve",
                float(0.6 * 10 ** (rng.uniform(-0.5, 0.5) * snr_spread_db / 20.0)), vmodes, w, cross,
                jitter_deg=0.3, presence=presence, name=name,
            )
        )
    n_tones = int(rng.integers(0, 3) if tones is None else tones)
    tone_list = tuple((float(rng.uniform(600, 3300)), float(rng.uniform(0.1, 0.6))) for _ in range(n_tones))
    kn = bool(rng.uniform() < 0.5) if knock is None else knock
    return BusyEngine(
        classes=tuple(classes),
        rpm=rpm,
        n_cycles=n_cycles,
        fluct=float(rng.uniform(0.0, 0.03) if fluct is None else fluct),
        cross_delay_s=float(rng.uniform(0.08e-3, 0.25e-3)),
        cross_ratio=float(rng.uniform(0.2, 0.5)),
        mic_distance=float(rng.uniform(0.5, 1.5)),
        tones=tone_list,
        hum=float(rng.uniform(0.1, 0.5)),
        combustion=float(rng.uniform(0.5, 3.0)),
        knock=(3, float(rng.uniform(5500, 8000)), float(rng.uniform(2.0, 4.0))) if kn else (0, 6800.0, 0.0),
        snr_db=float(rng.uniform(6, 22) if snr_db is None else snr_db),
        start_deg=float(rng.uniform(0, 720)),
        missing_teeth=missing_teeth,
        seed=seed,
    )
