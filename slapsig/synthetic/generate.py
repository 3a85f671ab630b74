"""The generator: :func:`generate` makes a :class:`SyntheticRecording`.

Steps (each in its module): the crank angle from the speed profile
(:mod:`~slapsig.synthetic.motion`); the events, their classes and modes
(:mod:`~slapsig.synthetic.plan`); each event's own burst, scaled to its
amplitude, and its in-band peak (:mod:`~slapsig.synthetic.bursts`); the
cylinder pressure (``model.cylinder_pressure.synthetic_pressure``),
combustion, tones, knock (:mod:`~slapsig.synthetic.background`); the
broadband noise from the requested SNR; microphones, encoder and index
(:mod:`~slapsig.synthetic.transducers`); stored volts.  Everything is made
on a grid that starts :data:`PRE_S` before the record and ends
:data:`POST_S` after it, so that the ringing of earlier events, the filters'
start-up and the microphones' delays are as on a running engine; the record
is the middle.  Each source draws from its own stream of one
``numpy.random.SeedSequence(seed)``, so that changing one knob (say, knock)
leaves the others' draws as they were.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from slapsig.errors import SignalError
from slapsig.events.schema import to_events_table
from slapsig.synthetic import background as bg
from slapsig.synthetic.bursts import ModalExcitation, event_peaks, scaled_noise, synthesise
from slapsig.synthetic.motion import ShaftMotion, shaft_motion
from slapsig.synthetic.plan import EventPlan, plan_events
from slapsig.synthetic.spec import EngineSignalSpec
from slapsig.synthetic.transducers import encoder_signal, index_signal, microphone_paths, radiate

__all__ = ["SyntheticRecording", "generate", "CHANNELS", "TDMS_GROUP", "PRE_S", "POST_S"]

#: Map name -> (role, side, TDMS channel) of the stored channels, in order.
CHANNELS = {
    "acc_ts": ("acceleration", "TS", "Dev1/ai0"),
    "acc_ats": ("acceleration", "ATS", "Dev1/ai1"),
    "mic_ts": ("sound_pressure", "TS", "Dev1/ai2"),
    "mic_ats": ("sound_pressure", "ATS", "Dev1/ai3"),
    "pressure": ("cylinder_pressure", None, "Dev1/ai4"),
    "encoder": ("encoder", None, "Dev1/ai5"),
    "index": ("encoder_index", None, "Dev1/ai6"),
}
TDMS_GROUP = "Measurement"
#: Pre-roll and post-roll of the generator's grid, s (the pre-roll outlasts 7 time
#: constants of the slowest mode the spec allows in the default band: 1 % at 800 Hz).
PRE_S = 0.15
POST_S = 0.03
#: Gain of the combustion response on ATS relative to TS (assumed: the thrust side
#: carries the larger side force during the power stroke).
ATS_COMBUSTION_GAIN = 0.8
_STREAMS = (
    "start",
    "motion",
    "plan",
    "noise_ts",
    "noise_ats",
    "mic_ts",
    "mic_ats",
    "tones",
    "combustion",
    "knock",
    "pressure",
    "encoder",
    "index",
    "mains",
)


@dataclass(frozen=True, eq=False)
class SyntheticRecording:
    """A synthetic recording and its ground truth.

    Attributes
    ----------
    spec : EngineSignalSpec
    volts : dict
        Map name -> stored samples (float32 volts: sensitivity x SI + mains pickup).
    si : dict
        Map name -> the physical signal before the DAQ (m/s^2, Pa; encoder and index in V).
    components : dict
        ``acc_ts``/``acc_ats`` -> their parts (``events``, ``noise``, ``tones``,
        ``combustion``, ``combustion_noise``, ``knock``), m/s^2.
    crank_deg : ndarray
        True unwrapped crank angle at each sample, deg (0 = firing TDC).
    events : DataFrame
        Ground truth in the events schema (``source = "reference"``), one row
        per event with onset in the record; extra columns ``kind``, ``name``,
        ``amplitude`` (m/s^2 peak of the burst on its own side),
        ``inband_peak`` (m/s^2), ``rise_time_ms``, ``klass``.
    modes : DataFrame
        One row per (event, sensor, mode): ``event`` (row of ``events``),
        ``channel``, ``onset_s`` (arrival on that sensor), ``f_hz`` (natural
        frequency), ``zeta``, ``amplitude`` (signed, m/s^2, of the impulse
        response ``a e^(-zeta w t) sin(w_d t)``), ``rise_s``.
    truth : dict
        The content of ``truth.json`` (format of ../shared/cases).
    motion : ShaftMotion
        Crank angle against time (also before and after the record).
    noise_inband_rms : dict
        In-band RMS of the broadband noise of each vibration channel (SI).
    sensitivities_mv : dict
        Map name -> sensitivity (mV per SI unit, pressure mV/bar) of the analog channels.
    """

    spec: EngineSignalSpec
    volts: dict[str, np.ndarray]
    si: dict[str, np.ndarray]
    components: dict[str, dict[str, np.ndarray]]
    crank_deg: np.ndarray
    events: pd.DataFrame
    modes: pd.DataFrame
    truth: dict
    motion: ShaftMotion
    noise_inband_rms: dict[str, float]
    sensitivities_mv: dict[str, float]

    @property
    def fs(self) -> float:
        return self.spec.fs

    @property
    def n(self) -> int:
        return int(self.crank_deg.size)

    @property
    def t(self) -> np.ndarray:
        """Sample times, s."""
        return np.arange(self.n) / self.fs

    def calibrated(self, name: str) -> np.ndarray:
        """What reading the stored channel through the channel map gives (SI; mains included)."""
        v = self.volts[name].astype(np.float64)
        if name in self.sensitivities_mv:
            si_per_v = 1e3 / self.sensitivities_mv[name]
            return v * (si_per_v * (1e5 if name == "pressure" else 1.0))
        return v

    def recording(self):
        """The recording as slapsig reads it from the written files, in memory
        (:class:`slapsig.Recording`, calibrated from the stored volts)."""
        from slapsig.io.recording import Channel, EncoderInfo, Recording, RecordingMeta

        chans = []
        for name, (role, side, _) in CHANNELS.items():
            if name not in self.volts:
                continue
            info: dict[str, Any] = {}  # extra ChannelInfo fields
            if role == "encoder":
                tdc = self.spec.tdc_offset_deg if self.spec.write_tdc_offset else None
                info["encoder"] = EncoderInfo(self.spec.ppr, self.spec.missing_teeth, tdc)
            chans.append(Channel.from_array(self.calibrated(name), self.fs, name, role=role, side=side, **info))
        meta = RecordingMeta(
            engine=self.spec.engine,
            speed_rpm=self.spec.rpm,
            source_file="synthetic",
            extra={"description": "SYNTHETIC recording made by slapsig.synthetic"},
        )
        return Recording(tuple(chans), meta)


def _streams(seed: int) -> dict[str, np.random.Generator]:
    seqs = np.random.SeedSequence(seed).spawn(len(_STREAMS))
    return {k: np.random.default_rng(s) for k, s in zip(_STREAMS, seqs, strict=True)}


def _event_tables(
    spec: EngineSignalSpec,
    plan: EventPlan,
    sensors: dict[str, ModalExcitation],
    inband_peak: np.ndarray,
    noise_rms: float,
    duration: float,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    tab = plan.table
    inside = np.flatnonzero((tab["time_s"].to_numpy() >= 0.0) & (tab["time_s"].to_numpy() < duration))
    sub = tab.iloc[inside].reset_index(drop=True)
    amp = sub["amplitude"].to_numpy()
    valve = sub["kind"].to_numpy() == "valve"
    classes = plan.classes
    dom = np.array([classes[k].modes[int(np.argmax(classes[k].shares))] for k in sub["klass"]], dtype=np.int64)
    all_f = np.concatenate([plan.block.f_hz, plan.valve.f_hz])
    all_z = np.concatenate([plan.block.zeta, plan.valve.zeta])
    sigma = 2.0 * np.pi * all_f[dom] * all_z[dom]
    ev = pd.DataFrame(
        {
            "cycle": sub["cycle"].to_numpy(),
            "time_s": sub["time_s"].to_numpy(),
            "crank_deg": sub["crank_deg_unwrapped"].to_numpy() - 720.0 * sub["cycle"].to_numpy(),
            "channel": np.where(valve, "", np.where(sub["side"].to_numpy() == "ATS", "acc_ats", "acc_ts")),
            "side": sub["side"].to_numpy(),
            "peak_freq_hz": all_f[dom] * np.sqrt(1.0 - all_z[dom] ** 2),
            "power_db": 20.0 * np.log10(amp / 1e-6),
            "snr_db": 20.0 * np.log10(inband_peak[inside] / noise_rms),
            "duration_ms": 1e3 * np.log(10.0) / sigma,  # the dominant mode's fall by 20 dB
            "label": np.where(valve, "valve-coincident", "slap"),
            "power_ref": "1e-6 m/s^2 (peak of the burst on its own side)",
            "crank_deg_unwrapped": sub["crank_deg_unwrapped"].to_numpy(),
            "kind": sub["kind"].to_numpy(),
            "name": sub["name"].to_numpy(),
            "amplitude": amp,
            "inband_peak": inband_peak[inside],
            "rise_time_ms": 1e3 * sub["rise_s"].to_numpy(),
            "klass": sub["klass"].to_numpy(),
        }
    )
    events = to_events_table(ev, "reference", method="synthetic")
    row_of = np.full(len(tab), -1, dtype=np.int64)
    row_of[inside] = np.arange(inside.size)
    parts = []
    for side, exc in sensors.items():
        keep = row_of[exc.event] >= 0
        parts.append(
            pd.DataFrame(
                {
                    "event": row_of[exc.event[keep]],
                    "channel": "acc_ts" if side == "TS" else "acc_ats",
                    "onset_s": exc.onset_s[keep],
                    "f_hz": exc.f_hz[keep],
                    "zeta": exc.zeta[keep],
                    "amplitude": exc.coef[keep],
                    "rise_s": exc.rise_s[keep],
                }
            )
        )
    modes = pd.concat(parts, ignore_index=True).sort_values(["event", "channel"], kind="stable")
    return events, modes.reset_index(drop=True)


def _knock_onsets(spec, rng, motion, ptrace, deg_range, t_range) -> np.ndarray:
    if spec.knock_fraction == 0.0:
        return np.zeros(0)
    c = np.arange(int(np.floor(deg_range[0] / 720.0)), int(np.floor(deg_range[1] / 720.0)) + 1)
    hit = c[rng.random(c.size) < spec.knock_fraction]
    if hit.size == 0:
        return np.zeros(0)
    peak_deg = ptrace.crank_deg[np.argmax(ptrace.pressure[np.mod(hit, ptrace.n_cycles)], axis=1)]
    t = motion.time(720.0 * hit + peak_deg + rng.uniform(3.0, 10.0, hit.size))
    return t[(t > t_range[0]) & (t < t_range[1])]


def _truth(spec, rec_events, start_deg, span_deg, knock_t, peak_bar, noise_rms, valve_timing, duration) -> dict:
    evs = []
    for r in rec_events.itertuples(index=False):
        e = {
            "cycle": int(r.cycle),
            "crank_deg": float(r.crank_deg),
            "time_s": float(r.time_s),
            "side": r.side,
            "kind": r.kind,
        }
        if r.kind == "valve":
            e["name"] = r.name
        e.update(amplitude=float(r.amplitude), snr_db=float(r.snr_db))
        evs.append(e)
    return {
        "synthetic": True,
        "generator": "slapsig.synthetic",
        "seed": spec.seed,
        "start_deg": float(start_deg),
        "rpm": spec.rpm,
        "fs": spec.fs,
        "duration_s": duration,
        "n_cycles": int(np.floor(span_deg / 720.0 + 1e-9)),
        "snr_db": spec.snr_db,
        "valve": {v: float(valve_timing[v]) for v in spec.valves},
        "index_offset_deg": spec.tdc_offset_deg,
        "ppr": spec.ppr,
        "missing_teeth": spec.missing_teeth,
        "tone_hz": float(spec.tones[0][0]) if spec.tones else None,
        "tones_hz": [float(f) for f, _ in spec.tones],
        "knock": bool(knock_t.size),
        "knock_times_s": [float(x) for x in knock_t],
        "peak_pressure_bar": peak_bar,
        "noise_inband_rms": noise_rms,
        "band_hz": list(spec.band_hz),
        "spec": spec.as_dict(),
        "events": evs,
    }


@dataclass(frozen=True)
class _Grid:
    """The generator's time grid: the record (``rec``) inside a pre- and post-roll."""

    fs: float
    n: int  # samples of the record
    t: np.ndarray  # times of the whole grid, s
    rec: slice  # the record within it

    @property
    def duration(self) -> float:
        return self.n / self.fs


def _grid(spec: EngineSignalSpec) -> _Grid:
    fs, n = spec.fs, int(round(spec.duration_s * spec.fs))
    if n < 64:
        raise SignalError(f"EngineSignalSpec.duration_s = {spec.duration_s!r}: fewer than 64 samples")
    n_pre, n_post = int(round(PRE_S * fs)), int(round(POST_S * fs))
    return _Grid(fs, n, (np.arange(n_pre + n + n_post) - n_pre) / fs, slice(n_pre, n_pre + n))


def _scaled_events(spec, plan: EventPlan, grid: _Grid) -> tuple[dict[str, ModalExcitation], np.ndarray, float]:
    """Impacts scaled to each event's amplitude, each event's in-band peak, and the noise's in-band RMS."""
    n_ev = len(plan.table)
    raw, inband = event_peaks(plan.source, n_ev, grid.fs, spec.band_hz)
    scale = np.divide(plan.table["amplitude"].to_numpy(), raw, out=np.zeros(n_ev), where=raw > 0)
    inband_peak = inband * scale
    t_on = plan.table["time_s"].to_numpy()
    in_rec = (t_on >= 0.0) & (t_on < grid.duration)
    ref = inband_peak[in_rec] if in_rec.any() else inband_peak
    noise_rms = float(np.median(ref) if ref.size else spec.slap_amplitude) / 10.0 ** (spec.snr_db / 20.0)
    return {s: e.scaled(scale) for s, e in plan.sensors.items()}, inband_peak, noise_rms


def _block(spec, rng, eng, plan, sensors, motion, theta, grid: _Grid, noise_rms: float):
    """Pressure, and each block side's mechanical signal and its parts (with the sensor noise)."""
    from model.cylinder_pressure import synthetic_pressure

    ptrace = synthetic_pressure(
        eng,
        spec.rpm,
        peak_pressure=None if spec.peak_pressure_bar is None else spec.peak_pressure_bar * 1e5,
        step_deg=0.1,
        cycles=int(np.floor(theta[-1] / 720.0) - np.floor(theta[0] / 720.0)) + 1,
        cov_imep=spec.cov_imep,
        seed=int(rng["pressure"].integers(2**31)),
    )
    p = ptrace.at(theta)
    t, rec = grid.t, grid.rec
    force = (p - eng.operating.crankcase_pressure) * np.pi * eng.geometry.bore**2 / 4.0
    comb = bg.combustion(spec, force, rec)
    cnoise = bg.combustion_noise(spec, rng["combustion"], p, plan.block.f_hz, plan.block.zeta, rec)
    tones = bg.tones(spec, rng["tones"], t)
    knock_t = _knock_onsets(spec, rng["knock"], motion, ptrace, (theta[0], theta[-1]), (t[0] + 0.005, t[-1]))
    knock_acc, knock_p, _ = bg.knock(spec, rng["knock"], knock_t, t.size, float(t[0]))
    mech, comps = {}, {}
    for side, gain in (("TS", 1.0), ("ATS", ATS_COMBUSTION_GAIN)):
        parts = {
            "events": synthesise(sensors[side], t.size, grid.fs, float(t[0])),
            "tones": tones[side],
            "combustion": gain * comb,
            "combustion_noise": cnoise[side],
            "knock": knock_acc[side],
        }
        mech[side] = sum(parts.values())
        parts["noise"] = scaled_noise(rng[f"noise_{side.lower()}"], t.size, grid.fs, spec.band_hz, noise_rms, rec)
        comps[f"acc_{side.lower()}"] = {k: v[rec].copy() for k, v in parts.items()}
    return p + knock_p, mech, comps, knock_t


def _channels(spec, rng, eng, mech, comps, pressure, theta, grid: _Grid, noise_rms: float):
    """The physical signal of every channel over the record, and the vibration channels' noise levels."""
    rec, n = grid.rec, grid.n
    st = eng.structure
    paths = microphone_paths(
        spec,
        st.microphone_distance if spec.mic_distance_m is None else spec.mic_distance_m,
        st.block_diameter,
        st.air_density,
        st.radiation_efficiency,
    )
    mics = radiate(spec, mech, paths)
    si = {f"acc_{s.lower()}": mech[s][rec] + comps[f"acc_{s.lower()}"]["noise"] for s in ("TS", "ATS")}
    noise_inband = {"acc_ts": noise_rms, "acc_ats": noise_rms}
    for side in ("TS", "ATS"):
        name = f"mic_{side.lower()}"
        mic_rms = paths[side][0][2] * noise_rms * 10.0 ** (spec.mic_noise_db / 20.0)
        si[name] = mics[side][rec] + scaled_noise(rng[name], n, grid.fs, spec.band_hz, mic_rms, slice(0, n))
        noise_inband[name] = mic_rms
    si["pressure"] = pressure[rec] + rng["pressure"].normal(0.0, spec.pressure_noise_bar * 1e5, n)
    si["encoder"] = encoder_signal(spec, rng["encoder"], theta[rec])
    if spec.has_index:
        si["index"] = index_signal(spec, rng["index"], theta[rec])
    return si, noise_inband


def _volts(spec, rng, si: dict[str, np.ndarray], t: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """Stored float32 volts (sensitivity x SI + mains pickup) and the sensitivities, mV per SI unit (bar)."""
    sens = {
        "acc_ts": spec.acc_sensitivity_mv[0],
        "acc_ats": spec.acc_sensitivity_mv[1],
        "mic_ts": spec.mic_sensitivity_mv[0],
        "mic_ats": spec.mic_sensitivity_mv[1],
        "pressure": spec.pressure_sensitivity_mv,
    }
    pickup = bg.mains(spec, rng["mains"], t, list(sens))
    volts = {}
    for name, x in si.items():
        if name in sens:
            per_si = sens[name] * 1e-3 * (1e-5 if name == "pressure" else 1.0)  # V per SI unit (pressure: mV/bar)
            x = x * per_si + pickup[name]
        volts[name] = x.astype(np.float32)
    return volts, sens


def generate(spec: EngineSignalSpec | None = None, events: pd.DataFrame | None = None) -> SyntheticRecording:
    """Make a synthetic recording (module docstring; the physics in each step's module).

    Parameters
    ----------
    spec : EngineSignalSpec, optional
        Every knob; default ``EngineSignalSpec()``.
    events : DataFrame, optional
        Slap events to use instead of drawn ones: ``crank_deg`` (in the
        cycle), ``side`` (TS/ATS), optionally ``amplitude`` (m/s^2) and
        ``cycle`` (then the rows are each cycle's events, placed exactly;
        cycle 0 is the one the record starts in); see
        :func:`slapsig.synthetic.plan.plan_events`.

    Returns
    -------
    SyntheticRecording

    Raises
    ------
    SignalError
        Events that cannot be placed as asked, a bad given table.
    SpecError
        An unknown engine.
    """
    from model.spec import load_engine

    spec = EngineSignalSpec() if spec is None else spec
    rng = _streams(spec.seed)
    eng = load_engine(spec.engine)
    timing = eng.valves.as_dict()
    grid = _grid(spec)
    start_deg = float(rng["start"].uniform(0.0, 720.0)) if spec.start_deg is None else float(spec.start_deg)
    motion = shaft_motion(spec, rng["motion"], start_deg, float(grid.t[0]), float(grid.t[-1]))
    theta = motion.angle(grid.t)
    plan = plan_events(spec, rng["plan"], motion, timing, (float(grid.t[0]) + 0.005, grid.duration), events)
    sensors, inband_peak, noise_rms = _scaled_events(spec, plan, grid)
    pressure, mech, comps, knock_t = _block(spec, rng, eng, plan, sensors, motion, theta, grid, noise_rms)
    si, noise_inband = _channels(spec, rng, eng, mech, comps, pressure, theta, grid, noise_rms)
    volts, sens = _volts(spec, rng, si, grid.t[grid.rec])
    ev_tab, modes = _event_tables(spec, plan, sensors, inband_peak, noise_rms, grid.duration)
    theta_rec = theta[grid.rec]
    truth = _truth(
        spec,
        ev_tab,
        start_deg,
        float(theta_rec[-1] - theta_rec[0]),
        knock_t[(knock_t >= 0) & (knock_t < grid.duration)],
        float(pressure[grid.rec].max() / 1e5),
        noise_inband,
        timing,
        grid.duration,
    )
    return SyntheticRecording(spec, volts, si, comps, theta_rec, ev_tab, modes, truth, motion, noise_inband, sens)
