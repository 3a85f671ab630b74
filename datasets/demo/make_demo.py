"""Generate the bundled SYNTHETIC demo recording of slapsig.

A made-up 1 s test-cell recording of a single-cylinder Honda CRF450R at a
nominal 3500 rpm / 40 Nm, sampled at 51.2 kHz and stored the way a DAQ
stores it: every transducer channel in VOLTS (float32), so that the channel
map's sensitivities are exercised.  Nothing in it was measured.

    python datasets/demo/make_demo.py [OUT_DIR]

writes ``demo.tdms``, ``demo_channels.toml`` and ``demo_events.csv`` (the
ground truth) into OUT_DIR (default: this folder).  The output depends only
on :data:`SEED` and the constants below (legacy ``RandomState`` streams,
which NumPy keeps stable across versions).

What is in the signals (crank angle 0 = firing TDC, cycle [0, 720)):

- crank angle theta(t) from dtheta/dt = omega: mean 3500 rpm with a 1.2 %
  once-per-cycle fluctuation (faster in the power stroke) and a 0.3 % slow
  drift; the record starts at :data:`THETA0`;
- ``Crank/Encoder A``: 60 pulses/rev TTL square wave (0/5 V), rising edges
  at multiples of 6 deg; ``Crank/Index``: one 3-deg pulse per revolution
  whose rising edge is at :data:`TDC_OFFSET_DEG` after firing TDC (and after
  the gas-exchange TDC, 360 deg later);
- ``Cylinder/Pcyl``: cylinder pressure from a single-zone model written
  here (motored polytropic compression plus Wiebe heat release, blow-down
  after EVO; cycle-to-cycle variation of the heat released), recorded
  through a 16 pC/bar transducer and a 2 mV/pC charge amplifier with a
  +0.150 V output offset.  ``model.cylinder_pressure.synthetic_pressure`` was not
  committed when this was written, and the demo must not drift when the
  model changes, so the trace is made here;
- ``Block/Accel TS`` / ``Block/Accel ATS`` (10.2 / 9.95 mV/(m/s^2)): piston
  slap bursts (damped sines, 1.3-2.4 kHz) at known crank angles on the side
  they come from, reaching the other side 0.15 ms later at 0.4 of the
  amplitude; valve-closure impulses at EVC and IVC (same on both sides);
  combustion noise (band-limited noise shaped by the pressure-rise rate);
  stationary in-band tones (1250 Hz on both, 2900 Hz on ATS); broadband
  noise;
- ``Acoustic/Mic TS`` / ``Acoustic/Mic ATS`` (50.0 / 48.6 mV/Pa): the block
  vibration radiated over 0.5 m (1.46 ms) and 0.6 m, plus room noise;
- ``Truth/crank_angle_deg``: the true unwrapped crank angle (deg), for
  checking angle decoding.  It is not in the channel map.

The ground truth ``demo_events.csv`` has one row per slap or valve event
with DESIGN.md's events columns: onset ``time_s`` and ``crank_deg`` on the
channel of the side it comes from, ``power_db`` = peak amplitude in dB re
1e-6 m/s^2 (ISO 1683), ``snr_db`` = peak amplitude over sqrt(2) x the
in-band (450-3500 Hz) RMS of the broadband noise, ``duration_ms`` = time for
the envelope to fall by 20 dB; plus the amplitude, frequency and the delay
and amplitude ratio on the other side.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SEED = 20240521
FS = 51200.0
N = 51200  # 1.0 s
RPM = 3500.0
TORQUE_NM = 40.0
ENGINE = "honda-crf450r"
THETA0 = 250.0  # crank angle of the first sample, deg
PPR = 60
TDC_OFFSET_DEG = 36.0
TTL_HIGH = 5.0

# Geometry of the CRF450R as bundled in datasets/engines/honda-crf450r.toml
# (seed 004 Table 1): bore, stroke, conrod length, compression ratio.
BORE, STROKE, CONROD, CR = 0.096, 0.0621, 0.1087, 12.0
# Valve timing of that spec (deg, 0 = firing TDC).
IVO, IVC, EVO, EVC = 345.0, 590.0, 125.0, 385.0

# Pressure model constants (assumed: a plausible WOT-ish SI cycle)
P_INTAKE = 0.98e5  # Pa at IVC
P_EXHAUST = 1.05e5  # Pa during the exhaust stroke
GAMMA = 1.32  # polytropic exponent
Q_TOTAL = 1050.0  # J per cycle (mean): peak near 64 bar at 14.5 deg, net IMEP near 12 bar
# (40 Nm is a BMEP of 11.2 bar for 449.5 cm^3)
Q_COV = 0.04  # cycle-to-cycle variation of Q
BURN_START, BURN_DURATION, WIEBE_A, WIEBE_M = -18.0, 50.0, 5.0, 2.0

# Transducers (stored volts = sensitivity x SI quantity [+ offset])
SENS_ACC = {"TS": 10.2e-3, "ATS": 9.95e-3}  # V per m/s^2
SENS_MIC = {"TS": 50.0e-3, "ATS": 48.6e-3}  # V per Pa
P_CHARGE_PC_PER_BAR, P_GAIN_MV_PER_PC, P_OFFSET_V = 16.0, 2.0, 0.150

# Slap events per cycle: (crank angle in the cycle, side, frequency Hz, amplitude m/s^2)
SLAPS = (
    (10.0, "TS", 2400.0, 50.0),
    (175.0, "ATS", 1600.0, 18.0),
    (365.0, "TS", 2000.0, 15.0),
    (545.0, "ATS", 1300.0, 10.0),
    (700.0, "ATS", 1800.0, 22.0),
)
VALVE_EVENTS = ((EVC + 2.0, "EVC", 3200.0, 12.0), (IVC + 2.0, "IVC", 2800.0, 10.0))
TAU_S = 0.4e-3  # burst decay time constant
CROSS_DELAY_S, CROSS_RATIO = 0.15e-3, 0.4
ANGLE_JITTER_DEG, AMP_JITTER = 0.5, 0.15
NOISE_RMS = 1.5  # broadband block noise, m/s^2
TONES = ((1250.0, {"TS": 4.0, "ATS": 3.0}), (2900.0, {"TS": 0.0, "ATS": 2.0}))
COMBUSTION_PEAK = 6.0  # m/s^2 peak envelope of combustion noise
MIC_DIST = {"TS": 0.5, "ATS": 0.6}  # m
SOUND_SPEED = 343.0
MIC_GAIN_NEAR, MIC_GAIN_FAR = 0.04, 0.012  # Pa per m/s^2 of the near/far block side
MIC_NOISE_RMS = 0.03  # Pa

CHANNELS = {  # map name -> (TDMS group, TDMS channel)
    "acc_ts": ("Block", "Accel TS"),
    "acc_ats": ("Block", "Accel ATS"),
    "mic_ts": ("Acoustic", "Mic TS"),
    "mic_ats": ("Acoustic", "Mic ATS"),
    "pressure": ("Cylinder", "Pcyl"),
    "encoder": ("Crank", "Encoder A"),
    "index": ("Crank", "Index"),
}
LABEL = "SYNTHETIC demo recording generated by datasets/demo/make_demo.py; not measured data"


@dataclass
class Demo:
    """Everything the generator makes: stored volts, SI truth, events."""

    t: np.ndarray
    theta: np.ndarray  # true unwrapped crank angle, deg
    volts: dict[str, np.ndarray]  # map name -> stored float32 volts
    si: dict[str, np.ndarray]  # map name -> true SI signal (before the DAQ)
    bursts: dict[str, np.ndarray]  # "TS"/"ATS" -> slap and valve bursts alone, m/s^2
    events: object  # pandas DataFrame, DESIGN events columns + extras


def crank_angle(n: int = N, fs: float = FS, theta0: float = THETA0) -> np.ndarray:
    """Integrate dtheta/dt = omega(theta, t) with RK4 on the sample grid."""
    w0 = RPM * 6.0  # deg/s

    def omega(th: float, t: float) -> float:
        # faster in the power stroke (0-180 deg) than in compression
        cyc = 0.012 * np.sin(np.deg2rad(th) / 2.0 + 0.3)
        return w0 * (1.0 + cyc + 0.003 * np.sin(2 * np.pi * 0.8 * t))

    dt = 1.0 / fs
    th = np.empty(n)
    th[0] = theta0
    x = theta0
    for i in range(1, n):
        t = (i - 1) * dt
        k1 = omega(x, t)
        k2 = omega(x + 0.5 * dt * k1, t + 0.5 * dt)
        k3 = omega(x + 0.5 * dt * k2, t + 0.5 * dt)
        k4 = omega(x + dt * k3, t + dt)
        x = x + dt * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
        th[i] = x
    return th


def volume(psi_deg: np.ndarray) -> np.ndarray:
    """Cylinder volume at crank angle psi (deg, 0 = TDC), slider crank."""
    r = STROKE / 2.0
    area = np.pi * BORE**2 / 4.0
    vc = area * STROKE / (CR - 1.0)
    ps = np.deg2rad(psi_deg)
    x = r * (1 - np.cos(ps)) + CONROD - np.sqrt(CONROD**2 - (r * np.sin(ps)) ** 2)
    return vc + area * x


def pressure_cycles(q: np.ndarray, step: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Pressure traces (Pa) on psi in [-360, 360) for heat releases ``q`` (J).

    Single-zone first law with a polytropic exponent:
    dp = -gamma p dV / V + (gamma - 1) dQ / V, Wiebe burn fraction
    x_b = 1 - exp(-a ((psi - psi_s) / dpsi)^(m + 1)).
    """
    psi = np.arange(-360.0, 360.0, step)
    p = np.empty((q.size, psi.size))
    ivc = IVC - 720.0
    i_ivc = int(round((ivc + 360.0) / step))
    i_evo = int(round((EVO + 360.0) / step))
    v = volume(psi)
    xb = np.where(
        psi > BURN_START,
        1 - np.exp(-WIEBE_A * (np.clip(psi - BURN_START, 0, None) / BURN_DURATION) ** (WIEBE_M + 1)),
        0.0,
    )
    cur = np.full(q.size, P_INTAKE)
    p[:, i_ivc] = cur
    for i in range(i_ivc, i_evo):
        dv = v[i + 1] - v[i]
        dq = q * (xb[i + 1] - xb[i])
        vm = 0.5 * (v[i] + v[i + 1])
        # trapezoid-like step of the first law
        cur = (cur * (vm - 0.5 * GAMMA * dv) + (GAMMA - 1) * dq) / (vm + 0.5 * GAMMA * dv)
        p[:, i + 1] = cur
    p_evo = p[:, i_evo][:, None]
    after = psi[i_evo:]
    p[:, i_evo:] = P_EXHAUST + (p_evo - P_EXHAUST) * np.exp(-(after - EVO) / 15.0)
    before = psi[:i_ivc]
    blend = 0.5 * (1 - np.tanh((before + 340.0) / 8.0))
    p[:, :i_ivc] = P_INTAKE + (P_EXHAUST - P_INTAKE) * blend
    return psi, p


def _burst(t: np.ndarray, t0: float, f: float, amp: float) -> tuple[slice, np.ndarray]:
    """Damped sine starting at t0, over 12 time constants."""
    i0 = int(np.ceil(t0 * FS))
    i1 = min(t.size, int(np.ceil((t0 + 12 * TAU_S) * FS)))
    if i0 >= t.size or i1 <= max(i0, 0):
        return slice(0, 0), np.empty(0)
    i0 = max(i0, 0)
    tt = t[i0:i1] - t0
    return slice(i0, i1), amp * np.exp(-tt / TAU_S) * np.sin(2 * np.pi * f * tt)


def generate(seed: int = SEED) -> Demo:
    """Make the demo signals and the ground-truth events table."""
    import pandas as pd
    from scipy.signal import butter, sosfilt

    rs = np.random.RandomState(seed)
    t = np.arange(N) / FS
    theta = crank_angle()

    # -- cylinder pressure: combustion event j is centred on theta = 720 j
    j_all = np.round(theta / 720.0).astype(int)
    js = np.arange(j_all.min(), j_all.max() + 1)
    q = Q_TOTAL * (1.0 + Q_COV * rs.standard_normal(js.size))
    psi_grid, traces = pressure_cycles(q)
    psi = theta - 720.0 * j_all
    p_true = np.empty(N)
    for k, j in enumerate(js):
        sel = j_all == j
        p_true[sel] = np.interp(psi[sel], psi_grid, traces[k])
    p_true += 0.02e5 * rs.standard_normal(N)  # transducer/amplifier noise, 0.02 bar rms

    # -- block vibration per side
    acc = {s: np.zeros(N) for s in ("TS", "ATS")}
    slap_only = {s: np.zeros(N) for s in ("TS", "ATS")}
    rows = []
    band_noise = NOISE_RMS * np.sqrt((3500.0 - 450.0) / (FS / 2))
    other = {"TS": "ATS", "ATS": "TS"}
    k_first = int(np.floor(theta[0] / 720.0))
    k_last = int(np.floor(theta[-1] / 720.0))
    # slaps on their side, reaching the other later and weaker; valve closures alike on both sides
    sources = [(ang, f, amp, side, "slap", "") for ang, side, f, amp in SLAPS]
    sources += [(ang, f, amp, "", "valve-coincident", name) for ang, name, f, amp in VALVE_EVENTS]
    for k in range(k_first, k_last + 1):
        for ang, f, amp, side, label, name in sources:
            th_e = 720.0 * k + ang + ANGLE_JITTER_DEG * rs.standard_normal()
            a = amp * (1.0 + AMP_JITTER * rs.uniform(-1, 1))
            if not (theta[0] <= th_e and th_e + 12 * TAU_S * RPM * 6 <= theta[-1]):
                continue
            t_e = float(np.interp(th_e, theta, t))
            if side:
                arrivals = ((side, t_e, a), (other[side], t_e + CROSS_DELAY_S, a * CROSS_RATIO))
            else:
                arrivals = (("TS", t_e, a), ("ATS", t_e, a))
            for s, tt, aa in arrivals:
                sl, b = _burst(t, tt, f, aa)
                acc[s][sl] += b
                slap_only[s][sl] += b
            rows.append(
                dict(
                    cycle=k,
                    time_s=t_e,
                    crank_deg=th_e,
                    channel=f"acc_{(side or 'TS').lower()}",
                    side=side,
                    peak_freq_hz=f,
                    power_db=20 * np.log10(a / 1e-6),
                    snr_db=20 * np.log10(a / (np.sqrt(2) * band_noise)),
                    duration_ms=TAU_S * np.log(10.0) * 1e3,
                    label=label,
                    amplitude_m_s2=a,
                    other_side_delay_ms=CROSS_DELAY_S * 1e3 if side else 0.0,
                    other_side_ratio=CROSS_RATIO if side else 1.0,
                    source=name,
                )
            )

    # combustion noise: band-limited noise shaped by the pressure-rise rate
    sos = butter(4, [800.0, 6000.0], btype="bandpass", fs=FS, output="sos")
    dpdt = np.gradient(np.convolve(p_true, np.ones(25) / 25, mode="same"), 1 / FS)
    env = np.clip(dpdt, 0, None)
    env = env / np.percentile(env, 99.9)
    env = np.clip(env, 0, 1.0)
    for s in ("TS", "ATS"):
        nb = sosfilt(sos, rs.standard_normal(N))
        nb /= np.std(nb)
        acc[s] += COMBUSTION_PEAK * env * nb / 3.0
        for f, amps in TONES:
            if amps[s]:
                acc[s] += amps[s] * np.sin(2 * np.pi * f * t + rs.uniform(0, 2 * np.pi))
        acc[s] += NOISE_RMS * rs.standard_normal(N)

    # microphones: block vibration of the near and far side, delayed by the air path
    mic = {}
    for s in ("TS", "ATS"):
        d_near = int(round(MIC_DIST[s] / SOUND_SPEED * FS))
        d_far = d_near + int(round(0.1 / SOUND_SPEED * FS))
        m = np.zeros(N)
        m[d_near:] += MIC_GAIN_NEAR * acc[s][: N - d_near]
        m[d_far:] += MIC_GAIN_FAR * acc[other[s]][: N - d_far]
        mic[s] = m + MIC_NOISE_RMS * rs.standard_normal(N)

    # encoder and index (TTL)
    enc = np.where(np.mod(theta, 360.0 / PPR) < 180.0 / PPR, TTL_HIGH, 0.0) + 0.02 * rs.standard_normal(N)
    idx = np.where(np.mod(theta - TDC_OFFSET_DEG, 360.0) < 3.0, TTL_HIGH, 0.0) + 0.02 * rs.standard_normal(N)

    p_sens = P_CHARGE_PC_PER_BAR * P_GAIN_MV_PER_PC * 1e-3 / 1e5  # V per Pa
    si = {
        "acc_ts": acc["TS"],
        "acc_ats": acc["ATS"],
        "mic_ts": mic["TS"],
        "mic_ats": mic["ATS"],
        "pressure": p_true,
        "encoder": enc,
        "index": idx,
    }
    volts = {
        "acc_ts": SENS_ACC["TS"] * acc["TS"],
        "acc_ats": SENS_ACC["ATS"] * acc["ATS"],
        "mic_ts": SENS_MIC["TS"] * mic["TS"],
        "mic_ats": SENS_MIC["ATS"] * mic["ATS"],
        "pressure": p_sens * p_true + P_OFFSET_V,
        "encoder": enc,
        "index": idx,
    }
    volts = {k: v.astype(np.float32) for k, v in volts.items()}
    cols = [
        "cycle",
        "time_s",
        "crank_deg",
        "channel",
        "side",
        "peak_freq_hz",
        "power_db",
        "snr_db",
        "duration_ms",
        "label",
        "amplitude_m_s2",
        "other_side_delay_ms",
        "other_side_ratio",
        "source",
    ]
    events = pd.DataFrame(rows, columns=cols).sort_values("time_s", kind="stable").reset_index(drop=True)
    return Demo(t=t, theta=theta, volts=volts, si=si, bursts=slap_only, events=events)


def channel_map_text() -> str:
    """The demo's channel map (TOML)."""
    g = {k: f"{a}/{b}" for k, (a, b) in CHANNELS.items()}
    return f'''# Channel map of the SYNTHETIC demo recording demo.tdms (made by make_demo.py;
# not measured data).  Stored channels are volts; the sensitivities below
# calibrate them to SI.

[recording]
engine = "{ENGINE}"
speed_rpm = {RPM:g}
torque_nm = {TORQUE_NM:g}

[channels.acc_ts]
source = "{g["acc_ts"]}"
role = "acceleration"
side = "TS"
sensitivity = {SENS_ACC["TS"] * 1e3:g}
sensitivity_unit = "mV/(m/s^2)"

[channels.acc_ats]
source = "{g["acc_ats"]}"
role = "acceleration"
side = "ATS"
sensitivity = {SENS_ACC["ATS"] * 1e3:g}
sensitivity_unit = "mV/(m/s^2)"

[channels.mic_ts]
source = "{g["mic_ts"]}"
role = "sound_pressure"
side = "TS"
sensitivity = {SENS_MIC["TS"] * 1e3:g}
sensitivity_unit = "mV/Pa"

[channels.mic_ats]
source = "{g["mic_ats"]}"
role = "sound_pressure"
side = "ATS"
sensitivity = {SENS_MIC["ATS"] * 1e3:g}
sensitivity_unit = "mV/Pa"

[channels.pressure]
source = "{g["pressure"]}"
role = "cylinder_pressure"
sensitivity = {P_CHARGE_PC_PER_BAR:g}
sensitivity_unit = "pC/bar"
charge_gain = {P_GAIN_MV_PER_PC:g}
charge_gain_unit = "mV/pC"
offset = {P_OFFSET_V:g}              # V, charge-amplifier output offset

[channels.encoder]
source = "{g["encoder"]}"
role = "encoder"
pulses_per_rev = {PPR}
missing_teeth = 0
tdc_offset_deg = {TDC_OFFSET_DEG:g}      # index pulse after firing TDC

[channels.index]
source = "{g["index"]}"
role = "encoder_index"
'''


def write(out_dir: Path, demo: Demo | None = None) -> dict[str, Path]:
    """Write demo.tdms, demo_channels.toml and demo_events.csv into ``out_dir``."""
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    demo = generate() if demo is None else demo
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    start = np.datetime64("2025-01-01T12:00:00.000000")
    root = RootObject(
        properties={
            "name": "slapsig demo recording (SYNTHETIC)",
            "description": LABEL,
            "synthetic": True,
            "engine": ENGINE,
            "speed_rpm": RPM,
            "torque_nm": TORQUE_NM,
            "generator": "datasets/demo/make_demo.py",
            "seed": SEED,
        }
    )
    objs = [root]
    groups = sorted({g for g, _ in CHANNELS.values()} | {"Truth"})
    objs += [GroupObject(g, properties={"description": "SYNTHETIC"}) for g in groups]
    for name, (g, c) in CHANNELS.items():
        props = {
            "wf_increment": 1.0 / FS,
            "wf_start_offset": 0.0,
            "wf_start_time": start,
            "wf_samples": N,
            "unit_string": "V",
            "daq_range_min": -10.0,
            "daq_range_max": 10.0,
            "description": f"SYNTHETIC {name}",
        }
        if name == "encoder":
            props["pulses_per_rev"] = PPR
        objs.append(ChannelObject(g, c, demo.volts[name], properties=props))
    objs.append(
        ChannelObject(
            "Truth",
            "crank_angle_deg",
            demo.theta.astype(np.float32),
            properties={
                "wf_increment": 1.0 / FS,
                "wf_start_offset": 0.0,
                "wf_start_time": start,
                "unit_string": "deg",
                "description": "SYNTHETIC ground truth: unwrapped crank angle, 0 = firing TDC",
            },
        )
    )
    paths = {
        "tdms": out_dir / "demo.tdms",
        "map": out_dir / "demo_channels.toml",
        "events": out_dir / "demo_events.csv",
    }
    with TdmsWriter(str(paths["tdms"])) as w:
        w.write_segment(objs)
    paths["map"].write_text(channel_map_text(), encoding="utf-8")
    with open(paths["events"], "w", encoding="utf-8", newline="") as f:
        f.write("# SYNTHETIC ground truth of datasets/demo/demo.tdms, made by make_demo.py (not measured).\n")
        f.write(
            "# time_s / crank_deg: onset on the channel of the side the event comes from; "
            "power_db: peak re 1e-6 m/s^2; snr_db: peak over sqrt(2) x in-band noise RMS.\n"
        )
        demo.events.to_csv(f, index=False, float_format="%.9g")
    return paths


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else Path(__file__).resolve().parent
    paths = write(out)
    for p in paths.values():
        print(f"wrote {p} ({p.stat().st_size / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
