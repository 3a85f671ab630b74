"""Slap events of a recording: the detector's orchestrator and its settings.

:func:`detect` runs the layers of :mod:`slapsig.events`:

1. **Characteristic functions** per channel (:mod:`~slapsig.events.cf`):
   tones removed, the band-passed record ``y`` and the AR prediction error
   ``e``.
2. **Classes** (:mod:`~slapsig.events.classes`): with a crank angle and at
   least ``min_cycles`` complete cycles, the cycle-synchronous averages of
   ``e`` give the onsets of the event classes that repeat at an angle, and
   every class is fitted in every cycle against the average of ``y``;
   its events are the cycles where the fit stands ``class_z`` above the
   noise.
3. **Free triggers** (:mod:`~slapsig.events.trigger`): events away from the
   classes' (not repeating, or no crank angle) picked on ``e`` with a
   stricter ``free_z``, grouped across channels
   (:func:`~slapsig.events.attribution.coincidence`).
4. **Attribution** (:mod:`~slapsig.events.attribution`), **labels**
   (:mod:`~slapsig.events.labels`), **features**
   (:mod:`~slapsig.events.features`: peak frequency from the CWT) and the
   **repeatability** table (:func:`~slapsig.events.classes.repeatability`).

Why these layers (measured; the numbers are in the commit log and the
issue's closing note)
----------------------------------------------------------------------
The detector it replaces ran a hysteresis trigger on the CWT band power
over a 30 ms running 20 % quantile background with a per-angle floor pooled
over cycles.  On records where the block rings for 5-15 ms past the next
event it found 0-11 % of the events within 3 deg.  Each suspected cause was
tested on the shared cases and on generated ones:

- the running-quantile background sits on the ringing of a busy record: the
  20 % quantile of the band power of dense3000 is 6-10 dB above the
  broadband noise, so an 8 dB trigger rarely fires;
- hysteresis merges events whose tails overlap and the 1 ms separation
  drops the second of two close events: most of the misses are events
  within 2 ms of a stronger one;
- the per-angle floor, pooled over cycles, takes in events that come back at
  the same angle every cycle: a class present in every cycle raises its own
  floor.

What replaced them, and what each method gave:

- **Cycle-synchronous averaging** turns the repeatability from a problem
  into the strongest cue: an event present in every cycle adds up in the
  average while the noise falls; the class onsets found there, and every
  cycle's onset by aligning the cycle to the average, reach recall 0.84-0.92
  and a median onset error of 0.1-0.4 deg when the class onsets are known.
- **AR prewhitening** (linear prediction, Sawalhi & Randall 2007) of the
  average is what locates the class onsets: the ringing of earlier events is
  predicted, the prediction error changes variance where a new event starts
  (the AR-AIC criterion).  Applied to a single cycle it does not separate
  weak events: an event of 12 dB peak in-band SNR has a prediction-error
  energy of only 2-5 times the noise, because most of the event's energy is
  its ringing, which the filter removes with the tails.
- **Matched filtering** with the block's response identified from the record
  itself: the cycle average *is* each class's response, tails of the
  earlier classes included, read at each cycle's own angles; the
  least-squares fit over the window gathers the ringing's energy, which the
  prewhitened pick throws away.
- **Onsets from new energy arriving**: the lead-over-trail energy ratio of
  the free trigger and the AIC of the prediction error; the level of an
  energy function (the old trigger) marks the tails of strong events.
- **Minimum entropy deconvolution** (Wiggins 1978; Endo & Randall 2007) and
  the **spectral-kurtosis band** (Antoni 2006) are in
  :mod:`slapsig.signal.prewhiten` and were measured as replacements of the
  prewhitening and of the fixed band (``characteristic`` setting); see the
  closing note for their numbers.

The CWT stays the tool for scalograms and the peak frequency.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from slapsig.errors import ChannelError, SignalError
from slapsig.events import classes as _cl
from slapsig.events.attribution import acoustic_delay, attribute, coincidence
from slapsig.events.cf import ChannelSignals, channel_signals, envelope_power
from slapsig.events.features import durations, peak_frequencies
from slapsig.events.labels import valve_labels
from slapsig.events.schema import SCHEMA_COLUMNS
from slapsig.events.trigger import free_picks
from slapsig.io.recording import Channel, Recording
from slapsig.progress import StepBar
from slapsig.signal.filters import check_band
from slapsig.signal.levels import reference_for

__all__ = [
    "EVENT_COLUMNS",
    "DETECTION_COLUMNS",
    "DetectSettings",
    "ChannelSummary",
    "EventsResult",
    "detect",
]

#: Columns of the events table: the schema's (slapsig.events.schema), then the detector's own.
EVENT_COLUMNS: tuple[str, ...] = (
    *SCHEMA_COLUMNS,
    "event",
    "valve",
    "attribution",
    "ratio_db",
    "z",
    "n_channels",
    "channels",
    "klass",
    "cluster",
)

#: Columns of the per-channel detections.
DETECTION_COLUMNS: tuple[str, ...] = (
    "channel",
    "role",
    "sensor_side",
    "time_s",
    "crank_deg",
    "cycle",
    "amplitude",
    "snr_db",
    "z",
    "method",
    "klass",
    "event",
)

_EVENT_ROLES = ("acceleration", "sound_pressure")
_UNITS = {"acceleration": "m/s^2", "sound_pressure": "Pa"}


@dataclass(frozen=True)
class DetectSettings:
    """Settings of the detector (times in s, angles in deg, levels in dB).

    Attributes
    ----------
    band : (float, float)
        Band in Hz (seed 004 section 7).
    remove_tones, tone_threshold_db, tone_frame_s
        Stationary tones removed first (:func:`slapsig.signal.tones.remove_tones`).
    ar_order, ar_load
        Prewhitening model (:func:`slapsig.signal.prewhiten.prewhiten`).
    edge_s : float
        Onsets this close to either end of a record are filter transients,
        not events.
    classes : bool
        Cycle-synchronous classes (needs a crank angle).
    min_cycles : int
        Fewest complete cycles for classes.
    candidate_z : float
        A class candidate's envelope over the median of the averaged
        prediction error (:func:`slapsig.events.classes.class_candidates`).
    look_s, class_separation_s
        Window of a candidate's onset before its maximum; candidates of
        several channels closer than this are one.
    max_lag_s, pre_s, min_window_s, max_window_s
        Per-cycle fit: lag range, window before the onset, window after it
        (to the next class, within these bounds).
    class_z : float
        A cycle holds a class's event when the fit stands this many noise
        standard deviations up on one accelerometer.
    min_presence : float
        A class is kept when its events are in at least this fraction of the
        cycles fitted.
    ghost_separation_s, ghost_amplitude_corr, ghost_lag_corr
        :func:`slapsig.events.classes.merge_ghosts`.
    free, free_z, free_rise, free_exclude_s
        Free triggers (:mod:`slapsig.events.trigger`); picks within
        ``free_exclude_s`` of a class event are that event.
    coincidence_s : float
        Free picks of several channels within this are one event.
    power_margin_db, arrival_margin_s
        Attribution margins (:mod:`slapsig.events.attribution`).
    sound_speed, microphone_distance
        Acoustic delay without enough repeating events to measure it
        (distance default the engine spec's, else 1 m, seed 004 section 6).
    valve_tolerance_deg, valve_max_ratio_db
        :mod:`slapsig.events.labels`.
    cluster_gap_deg : float
        Repeatability clusters (:func:`slapsig.events.classes.repeatability`).
    omega0, peak_voices_per_octave
        Peak-frequency CWT.
    """

    band: tuple[float, float] = (450.0, 3500.0)
    remove_tones: bool = True
    tone_threshold_db: float = 10.0
    tone_frame_s: float = 0.04
    ar_order: int = 32
    ar_load: float = 1e-3
    edge_s: float = 0.01
    classes: bool = True
    min_cycles: int = 3
    candidate_z: float = 6.0
    look_s: float = 0.6e-3
    class_separation_s: float = 0.25e-3
    min_rise: float = 2.0
    max_lag_s: float = 0.3e-3
    pre_s: float = 0.2e-3
    min_window_s: float = 0.5e-3
    max_window_s: float = 1.5e-3
    class_z: float = 4.0
    min_presence: float = 0.3
    ghost_separation_s: float = 3e-3
    ghost_amplitude_corr: float = 0.8
    ghost_lag_corr: float = 0.5
    free: bool = True
    free_z: float = 30.0
    free_rise: float = 3.0
    free_exclude_s: float = 1e-3
    coincidence_s: float = 0.5e-3
    power_margin_db: float = 3.0
    arrival_margin_s: float = 5e-5
    sound_speed: float = 343.0
    microphone_distance: float | None = None
    valve_tolerance_deg: float = 10.0
    valve_max_ratio_db: float = 6.0
    cluster_gap_deg: float = 15.0
    omega0: float = 8.0
    peak_voices_per_octave: float = 12.0

    @property
    def progress_steps(self) -> int:
        """Steps :func:`detect` reports per channel (its ``on_step`` calls):
        characteristic functions, fits, features."""
        return 3

    def __post_init__(self) -> None:
        lo, hi = self.band
        if not (0 < lo < hi):
            raise SignalError(f"band {lo!r}-{hi!r} Hz is not a band; expected 0 < low < high (e.g. 450 3500)")
        for name in ("edge_s", "max_lag_s", "min_window_s", "max_window_s", "coincidence_s", "sound_speed"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise SignalError(f"detector setting {name} = {v!r} must be a positive number")
        if self.min_window_s > self.max_window_s:
            raise SignalError(f"min_window_s {self.min_window_s!r} must not exceed max_window_s {self.max_window_s!r}")


@dataclass(frozen=True)
class ChannelSummary:
    """What the detector measured of one channel: in-band noise RMS (SI),
    robust scale of the prediction error (SI), tones removed, role, side."""

    name: str
    role: str
    side: str
    noise_rms: float
    e_scale: float
    n_tones: int


@dataclass(frozen=True)
class EventsResult:
    """Slap events of a recording.

    Attributes
    ----------
    events : DataFrame
        One row per event, :data:`EVENT_COLUMNS` (the events schema first).
    detections : DataFrame
        One row per detection on a channel (:data:`DETECTION_COLUMNS`).
    clusters : DataFrame
        Per-cycle repeatability (:data:`slapsig.events.classes.CLUSTER_COLUMNS`).
    channels : dict of str to ChannelSummary
    settings : DetectSettings
    n_cycles : int
        Complete cycles analysed.
    valves : dict of str to float
        Valve timing used (deg), empty without an engine spec.
    acoustic_delays : dict of str to float
        Delay of each microphone behind the accelerometers (s).
    """

    events: pd.DataFrame
    detections: pd.DataFrame
    clusters: pd.DataFrame
    channels: dict[str, ChannelSummary]
    settings: DetectSettings
    n_cycles: int
    valves: dict[str, float] = field(default_factory=dict)
    acoustic_delays: dict[str, float] = field(default_factory=dict)

    def to_csv(self, path: Any) -> None:
        """Write the events table as CSV."""
        self.events.to_csv(path, index=False)

    def counts(self) -> pd.DataFrame:
        """Events per cycle and side (columns cycle, TS, ATS, none, total)."""
        ev = self.events
        if ev.empty:
            return pd.DataFrame(columns=["cycle", "TS", "ATS", "none", "total"])
        side = ev["side"].fillna("none").replace("", "none")
        tab = pd.crosstab(ev["cycle"], side)
        for s in ("TS", "ATS", "none"):
            if s not in tab:
                tab[s] = 0
        tab = tab[["TS", "ATS", "none"]]
        tab["total"] = tab.sum(axis=1)
        return tab.reset_index()


# ----------------------------------------------------------------- helpers
def _channels_to_use(rec: Recording, channels: Sequence[str] | None) -> list[Channel]:
    if channels is not None:
        chans = [rec[c] for c in channels]
        bad = [c.name for c in chans if c.role not in _EVENT_ROLES]
        if bad:
            raise ChannelError(
                f"channel(s) {', '.join(map(repr, bad))} are not accelerometers or microphones; "
                f"events are detected on roles {', '.join(_EVENT_ROLES)}"
            )
        return chans
    chans = [c for c in rec if c.role in _EVENT_ROLES]
    if not chans:
        raise ChannelError(
            f"no accelerometer or microphone channel in {rec.meta.source_file or 'recording'} "
            f"(channels: {', '.join(rec.names)}); give roles in a channel map (--channels MAP.toml)"
        )
    return chans


def _signals_of(channel: Channel, st: DetectSettings) -> ChannelSignals:
    """The characteristic functions of a channel, its samples read for this call only."""
    if channel.n < 64:
        raise ChannelError(f"channel {channel.name!r}: {channel.n} samples are too few to detect events")
    x = channel.read()
    if not np.all(np.isfinite(x)):
        raise ChannelError(
            f"channel {channel.name!r}: NaN or inf samples; read with nonfinite='interpolate' or crop them out"
        )
    return channel_signals(
        x,
        channel.fs,
        name=channel.name,
        role=channel.role,
        side=channel.side or "",
        t0=channel.t0,
        band=st.band,
        tones=st.remove_tones,
        tone_threshold_db=st.tone_threshold_db,
        tone_frame_s=st.tone_frame_s,
        ar_order=st.ar_order,
        ar_load=st.ar_load,
    )


def _complete_cycles(ca: Any) -> np.ndarray:
    cyc = getattr(ca, "cycles", None) if ca is not None else None
    if cyc is not None and len(cyc) and "cycle" in cyc:
        return np.asarray(cyc["cycle"], dtype=np.int64)
    return np.empty(0, dtype=np.int64)


def _sided(sigs: Mapping[str, ChannelSignals], role: str) -> tuple[list[str], list[str]]:
    ts = [n for n, s in sigs.items() if s.role == role and s.side == "TS"]
    ats = [n for n, s in sigs.items() if s.role == role and s.side == "ATS"]
    return ts, ats


def _ratio_db(amp: Mapping[str, np.ndarray], ts: list[str], ats: list[str], n: int) -> np.ndarray:
    """TS over ATS level (the louder sensor of each side), dB; NaN without both."""
    if not ts or not ats:
        return np.full(n, np.nan)
    a = np.max(np.vstack([amp[c] for c in ts]), axis=0)
    b = np.max(np.vstack([amp[c] for c in ats]), axis=0)
    tiny = np.finfo(np.float64).tiny
    return 20.0 * np.log10(np.maximum(a, tiny) / np.maximum(b, tiny))


# ----------------------------------------------------------------- classes
@dataclass
class _Events:
    """Columns of events under construction (one entry per event)."""

    time_s: list = field(default_factory=list)
    channel: list = field(default_factory=list)
    z: list = field(default_factory=list)
    amplitude: list = field(default_factory=list)
    noise: list = field(default_factory=list)
    ratio_db: list = field(default_factory=list)
    arrival_s: list = field(default_factory=list)
    mic_ratio_db: list = field(default_factory=list)
    method: list = field(default_factory=list)
    klass: list = field(default_factory=list)
    duration_ms: list = field(default_factory=list)
    channels: list = field(default_factory=list)
    per_channel: list = field(default_factory=list)  # dict channel -> (time_s, amplitude, z)


def _class_stage(sigs, ca, st, delays):
    """Fitted classes (module notes, step 2), or [] where classes cannot be made."""
    acc = [n for n, s in sigs.items() if s.role == "acceleration"] or list(sigs)
    ref = sigs[acc[0]]
    same = {n: s for n, s in sigs.items() if s.n == ref.n and s.fs == ref.fs and s.t0 == ref.t0}
    edge = int(round(st.edge_s * ref.fs))
    t_first, t_last = ref.t0 + edge / ref.fs, ref.t0 + (ref.n - 1 - edge) / ref.fs
    span = (float(ca.angle(t_first)), float(ca.angle(t_last)))
    if span[1] - span[0] < 720.0 * st.min_cycles:
        return [], None, {}
    grid = _cl.cycle_grid(ca.time, span, ref.n, ref.fs, ref.t0, edge=edge)
    y_avg = {n: _cl.cycle_average(s.y, grid)[0] for n, s in same.items()}
    e_avg = {n: _cl.cycle_average(s.e, grid)[0] for n, s in same.items()}
    step_s = grid.step / grid.deg_per_s
    acc_env = np.sum([envelope_power(np.tile(y_avg[n], 3))[grid.theta.size : 2 * grid.theta.size] for n in acc], axis=0)
    for n, s in same.items():
        if s.role == "sound_pressure" and n in acc:
            continue
        if s.role == "sound_pressure":
            env = envelope_power(np.tile(y_avg[n], 3))[grid.theta.size : 2 * grid.theta.size]
            delays[n] = acoustic_delay(env, acc_env, step_s)
    cands = _cl.class_candidates(
        {n: e_avg[n] for n in acc},
        grid,
        st.band,
        z=st.candidate_z,
        look_s=st.look_s,
        separation_s=st.class_separation_s,
        y_averages={n: y_avg[n] for n in acc},
        min_rise=st.min_rise,
    )
    fits = _cl.fit_classes(
        cands,
        same,
        y_avg,
        e_avg,
        grid,
        ca.angle,
        lag_channels=acc,
        max_lag_s=st.max_lag_s,
        pre_s=st.pre_s,
        min_window_s=st.min_window_s,
        max_window_s=st.max_window_s,
        bandwidth_hz=st.band[1] - st.band[0],
        delays_s={n: d for n, d in delays.items() if n in same},
    )
    fits = [f for f in fits if np.mean(f.best_z(acc) >= st.class_z) >= st.min_presence]
    fits = _cl.merge_ghosts(
        fits,
        acc,
        z=st.class_z,
        max_separation_s=st.ghost_separation_s,
        amplitude_corr=st.ghost_amplitude_corr,
        lag_corr=st.ghost_lag_corr,
        deg_per_s=grid.deg_per_s,
    )
    return fits, grid, y_avg


def _class_durations(fit: _cl.ClassFit, y_avg: dict[str, np.ndarray], grid: _cl.CycleGrid, ch: str) -> float:
    """Duration (ms) of a class: its average's envelope from the onset to 20 dB below its maximum."""
    j = int(round(fit.theta / grid.step))
    w = grid.samples(0.02)
    idx = np.arange(j, j + w) % grid.theta.size
    env = envelope_power(np.tile(y_avg[ch], 3))[grid.theta.size : 2 * grid.theta.size][idx]
    k = int(np.argmax(env))
    below = np.flatnonzero(env[k:] < env[k] * 0.01)
    return float((k + (below[0] if below.size else env.size - k)) * grid.step / grid.deg_per_s * 1e3)


def _add_class_events(ev: _Events, fits, sigs, st, y_avg, grid) -> None:
    acc = [n for n, s in sigs.items() if s.role == "acceleration"] or list(sigs)
    ts, ats = _sided(sigs, "acceleration")
    mts, mats = _sided(sigs, "sound_pressure")
    for k, f in enumerate(fits):
        names = [n for n in f.z if n in sigs]
        zmat = np.vstack([f.z[n] for n in acc])
        keep = np.max(zmat, axis=0) >= st.class_z
        if not np.any(keep):
            continue
        best = np.array(acc)[np.argmax(zmat, axis=0)]
        ratio = _ratio_db(f.amplitude, [c for c in ts if c in f.z], [c for c in ats if c in f.z], f.cycles.size)
        mic = _ratio_db(f.amplitude, [c for c in mts if c in f.z], [c for c in mats if c in f.z], f.cycles.size)
        arr = np.nan
        if ts and ats and ts[0] in f.arrival_s and ats[0] in f.arrival_s:
            arr = f.arrival_s[ts[0]] - f.arrival_s[ats[0]]
        dur = _class_durations(f, y_avg, grid, str(best[keep][0]))
        for i in np.flatnonzero(keep):
            ch = str(best[i])
            ev.time_s.append(float(f.onset_s[i]))
            ev.channel.append(ch)
            ev.z.append(float(f.z[ch][i]))
            ev.amplitude.append(float(f.amplitude[ch][i]))
            ev.noise.append(sigs[ch].noise_rms)
            ev.ratio_db.append(float(ratio[i]))
            ev.arrival_s.append(float(arr))
            ev.mic_ratio_db.append(float(mic[i]))
            ev.method.append("class")
            ev.klass.append(k)
            ev.duration_ms.append(dur)
            seen = [n for n in names if f.z[n][i] >= st.class_z]
            ev.channels.append(seen)
            ev.per_channel.append({n: (float(f.onset_s[i]), float(f.amplitude[n][i]), float(f.z[n][i])) for n in seen})


# ----------------------------------------------------------------- free picks
def _add_free_events(ev: _Events, sigs, st, delays) -> None:
    taken = np.sort(np.asarray(ev.time_s, dtype=np.float64))
    rows = []
    for n, s in sigs.items():
        p = free_picks(s.e, s.fs, z=st.free_z, rise=st.free_rise, edge=int(round(st.edge_s * s.fs)))
        t = s.t0 + p.onset / s.fs
        t_al = t - delays.get(n, 0.0)
        if taken.size:
            j = np.clip(np.searchsorted(taken, t_al), 1, taken.size) - 1
            near = np.minimum(np.abs(taken[j] - t_al), np.abs(taken[np.minimum(j + 1, taken.size - 1)] - t_al))
            ok = near > st.free_exclude_s
        else:
            ok = np.ones(t.size, dtype=bool)
        rows += [(n, float(t[i]), float(t_al[i]), float(p.z[i])) for i in np.flatnonzero(ok)]
    if not rows:
        return
    names = np.array([r[0] for r in rows])
    t_al = np.array([r[2] for r in rows])
    zs = np.array([r[3] for r in rows])
    group = coincidence(t_al, names, zs, window_s=st.coincidence_s)
    acc = [n for n, s in sigs.items() if s.role == "acceleration"]
    ts, ats = _sided(sigs, "acceleration")
    mts, mats = _sided(sigs, "sound_pressure")
    for g in range(group.max() + 1):
        idx = np.flatnonzero(group == g)
        pool = [i for i in idx if names[i] in acc] or list(idx)
        r = max(pool, key=lambda i: zs[i])
        t_on = float(t_al[r])
        amp = {n: np.array([_peak_after(s, t_on + delays.get(n, 0.0))]) for n, s in sigs.items()}
        onsets = {names[i]: t_al[i] for i in idx}
        arr = onsets[ts[0]] - onsets[ats[0]] if ts and ats and ts[0] in onsets and ats[0] in onsets else np.nan
        ch = str(names[r])
        ev.time_s.append(float(rows[r][2]))  # a microphone's onset moved back by its acoustic delay
        ev.channel.append(ch)
        ev.z.append(float(zs[r]))
        ev.amplitude.append(float(amp[ch][0]))
        ev.noise.append(sigs[ch].noise_rms)
        ev.ratio_db.append(float(_ratio_db(amp, ts, ats, 1)[0]))
        ev.arrival_s.append(float(arr))
        ev.mic_ratio_db.append(float(_ratio_db(amp, mts, mats, 1)[0]))
        ev.method.append("free")
        ev.klass.append(-1)
        ev.duration_ms.append(
            float(
                durations(sigs[ch].y, sigs[ch].fs, np.array([int(round((rows[r][1] - sigs[ch].t0) * sigs[ch].fs))]))[0]
            )
        )
        ev.channels.append([str(names[i]) for i in idx])
        ev.per_channel.append({str(names[i]): (rows[i][1], float(amp[names[i]][0]), float(zs[i])) for i in idx})


def _peak_after(s: ChannelSignals, t: float, window_s: float = 1e-3) -> float:
    """In-band peak of ``s.y`` over ``window_s`` from ``t``."""
    a = int(round((t - s.t0) * s.fs))
    b = a + int(round(window_s * s.fs))
    a, b = max(0, a), min(s.n, b)
    return float(np.max(np.abs(s.y[a:b]))) if b > a else np.nan


# ----------------------------------------------------------------- tables
def _power_ref(role: str) -> tuple[float, str]:
    try:
        ref = reference_for(role)
    except SignalError:
        return 1.0, f"1 {_UNITS.get(role, 'SI')}"
    return ref, f"{ref:g} {_UNITS.get(role, 'SI')}"


def _events_table(ev: _Events, sigs, ca, st, valves) -> tuple[pd.DataFrame, list[dict]]:
    """The events table (sorted by time, those above their noise) and the
    per-channel entries of its rows."""
    n = len(ev.time_s)
    if n == 0:
        return pd.DataFrame(columns=list(EVENT_COLUMNS)), []
    t = np.asarray(ev.time_s, dtype=np.float64)
    amp = np.asarray(ev.amplitude, dtype=np.float64)
    noise = np.asarray(ev.noise, dtype=np.float64)
    tiny = np.finfo(np.float64).tiny
    side, how = attribute(
        np.asarray(ev.ratio_db),
        np.asarray(ev.arrival_s),
        np.asarray(ev.mic_ratio_db),
        power_margin_db=st.power_margin_db,
        arrival_margin_s=st.arrival_margin_s,
    )
    refs = [_power_ref(sigs[c].role) for c in ev.channel]
    unwrapped = np.asarray(ca.angle(t), dtype=np.float64) if ca is not None else np.full(n, np.nan)
    cycle = np.floor(unwrapped / 720.0)
    order_ch = [";".join(sorted(d, key=lambda k: d[k][0])) for d in ev.per_channel]
    df = pd.DataFrame(
        {
            "cycle": pd.array(np.where(np.isfinite(cycle), cycle, 0).astype(np.int64), dtype="Int64"),
            "time_s": t,
            "crank_deg": unwrapped - 720.0 * cycle,
            "channel": ev.channel,
            "side": side,
            "peak_freq_hz": np.nan,
            "power_db": 20.0 * np.log10(np.maximum(amp, tiny) / np.array([r[0] for r in refs])),
            "snr_db": 20.0 * np.log10(np.maximum(amp, tiny) / np.maximum(noise, tiny)),
            "duration_ms": ev.duration_ms,
            "label": "slap",
            "source": "detected",
            "method": ev.method,
            "power_ref": [r[1] for r in refs],
            "crank_deg_unwrapped": unwrapped,
            "attribution": how,
            "ratio_db": ev.ratio_db,
            "z": ev.z,
            "n_channels": [len(c) for c in ev.channels],
            "channels": order_ch,
            "klass": ev.klass,
        }
    )
    if ca is None:
        df["cycle"] = pd.array([pd.NA] * n, dtype="Int64")
    lab, valve = valve_labels(
        df["crank_deg"].to_numpy(dtype=np.float64),
        valves,
        st.valve_tolerance_deg,
        ratio_db=df["ratio_db"].to_numpy(dtype=np.float64),
        max_ratio_db=st.valve_max_ratio_db,
    )
    df["label"] = lab
    df["valve"] = valve
    # a detection below its own noise estimate is not an event
    df = df[df["snr_db"] > 0.0].sort_values("time_s", kind="stable")
    per = [ev.per_channel[i] for i in df.index]
    df = df.reset_index(drop=True)
    df["event"] = np.arange(len(df))
    return df, per


def _peak_freqs(df: pd.DataFrame, sigs, st) -> np.ndarray:
    out = np.full(len(df), np.nan)
    for ch, idx in df.groupby("channel").indices.items():
        s = sigs[ch]
        # the band power of an event peaks within about a wavelet scale of its onset
        c = np.round((df["time_s"].to_numpy()[idx] - s.t0 + 0.5e-3) * s.fs).astype(np.int64)
        c = np.clip(c, 0, s.n - 1)
        out[idx] = peak_frequencies(
            s.y, s.fs, c, band=st.band, omega0=st.omega0, voices_per_octave=st.peak_voices_per_octave
        )
    return out


def _detections_table(ev: pd.DataFrame, per_channel: list[dict], sigs, ca) -> pd.DataFrame:
    rows = []
    for e, d in zip(ev.itertuples(index=False), per_channel, strict=True):
        for ch, (t, a, z) in d.items():
            s = sigs[ch]
            rows.append(
                (
                    ch,
                    s.role,
                    s.side,
                    t,
                    a,
                    20.0 * np.log10(max(a, 1e-300) / max(s.noise_rms, 1e-300)),
                    z,
                    e.method,
                    e.klass,
                    e.event,
                )
            )
    if not rows:
        return pd.DataFrame(columns=list(DETECTION_COLUMNS))
    det = pd.DataFrame(
        rows,
        columns=["channel", "role", "sensor_side", "time_s", "amplitude", "snr_db", "z", "method", "klass", "event"],
    )
    if ca is not None:
        a = np.asarray(ca.angle(det["time_s"].to_numpy(dtype=np.float64)), dtype=np.float64)
        det["cycle"] = pd.array(np.floor(a / 720.0).astype(np.int64), dtype="Int64")
        det["crank_deg"] = a - 720.0 * np.floor(a / 720.0)
    else:
        det["cycle"] = pd.array([pd.NA] * len(det), dtype="Int64")
        det["crank_deg"] = np.nan
    return det[list(DETECTION_COLUMNS)].sort_values(["time_s", "channel"]).reset_index(drop=True)


# ----------------------------------------------------------------- detect
def detect(
    rec: Recording,
    ca: Any = None,
    *,
    spec: Any = None,
    band: tuple[float, float] = (450.0, 3500.0),
    channels: Sequence[str] | None = None,
    settings: DetectSettings | None = None,
    on_step: Callable[[], None] | None = None,
    **overrides: Any,
) -> EventsResult:
    """Detect, attribute, label and cluster the slap events of a recording
    (module notes).

    Parameters
    ----------
    rec : Recording
    ca : CrankAngle, optional
        Crank angle (:func:`slapsig.crank.angle.crank_angle`); anything with
        ``angle(t)``, ``time(deg)`` and a ``cycles`` table works.  Without
        it events get times only (no classes, angles, valve labels).
    spec : EngineSpec, optional
        Valve timing for labels, microphone distance.
    band : (float, float)
        Band in Hz (overrides ``settings.band``).
    channels : sequence of str, optional
        Channels to use; default every accelerometer and microphone.
    settings : DetectSettings, optional
    on_step : callable, optional
        Called after each step of each channel (``settings.progress_steps``
        per channel); without it a bar of its own advances.
    **overrides
        Fields of :class:`DetectSettings` to change.
    """
    st = dataclasses.replace(settings or DetectSettings(), band=(float(band[0]), float(band[1])), **overrides)
    chans = _channels_to_use(rec, channels)
    for c in chans:
        check_band(c.fs, st.band[0], st.band[1], what=f"channel {c.name!r}")
    mic_d = st.microphone_distance
    if mic_d is None:
        mic_d = float(getattr(getattr(spec, "structure", None), "microphone_distance", 1.0) or 1.0)
    bar = StepBar(len(chans) * st.progress_steps, "events") if on_step is None else None
    step = on_step or bar
    try:
        sigs: dict[str, ChannelSignals] = {}
        for c in chans:
            sigs[c.name] = _signals_of(c, st)
            step()
        delays = {n: (mic_d / st.sound_speed if s.role == "sound_pressure" else 0.0) for n, s in sigs.items()}
        complete = _complete_cycles(ca)
        ev = _Events()
        if st.classes and ca is not None and complete.size >= st.min_cycles:
            fits, grid, y_avg = _class_stage(sigs, ca, st, delays)
            _add_class_events(ev, fits, sigs, st, y_avg, grid)
        for _ in chans:
            step()
        if st.free:
            _add_free_events(ev, sigs, st, delays)
        valves = dict(spec.valves.as_dict()) if spec is not None and getattr(spec, "valves", None) is not None else {}
        events, per = _events_table(ev, sigs, ca, st, valves)
        if len(events):
            events["peak_freq_hz"] = _peak_freqs(events, sigs, st)
            clusters, cl = _cl.repeatability(events, complete, gap_deg=st.cluster_gap_deg)
            events["cluster"] = cl
        else:
            clusters = pd.DataFrame(columns=list(_cl.CLUSTER_COLUMNS))
            events["cluster"] = pd.Series(dtype=np.int64)
        for _ in chans:
            step()
        detections = _detections_table(events, per, sigs, ca)
    finally:
        if bar is not None:
            bar.close()
    summaries = {n: ChannelSummary(n, s.role, s.side, s.noise_rms, s.e_scale, s.n_tones) for n, s in sigs.items()}
    events = events[list(EVENT_COLUMNS)] if len(events) else pd.DataFrame(columns=list(EVENT_COLUMNS))
    return EventsResult(
        events,
        detections,
        clusters,
        summaries,
        st,
        int(complete.size),
        valves,
        {n: d for n, d in delays.items() if sigs[n].role == "sound_pressure"},
    )
