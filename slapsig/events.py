"""Slap events of a recording: detection per channel, TS/ATS attribution,
valve labels and per-cycle repeatability.

Per channel (:func:`detect_array`, :func:`detect_channel`) the layers of
:mod:`slapsig.detect` run on the CWT band power (:func:`slapsig.cwt.band_power`,
decimated exactly): robust background, hysteresis triggers, AIC onsets on
the full-resolution waveform, SNR against the noise around each event, and
the peak frequency from the CWT power at the band-power maximum.

Across channels (:func:`detect`) detections coincide when their onsets lie
within ``coincidence_s`` (microphone onsets first moved back by the acoustic
path ``microphone_distance / sound_speed``), as ObsPy's
``coincidence_trigger``.  A coincidence group is one event; its side is that
of the louder sensor when the two sides differ by ``power_margin_db`` or
more, else that of the earlier arrival (``arrival_margin_s``), else the
louder.  Accelerometers decide when they saw the event (structure-borne,
sharp onsets), microphones otherwise.

Events within ``valve_tolerance_deg`` of a valve event of the engine spec
(IVO, IVC, EVO, EVC) are labelled ``valve-coincident``, the others ``slap``.
Events are clustered by crank angle in the cycle per side
(:func:`repeatability`): mean angle, spread and the fraction of complete
cycles in which the cluster appears.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from slapsig import cwt as _cwt
from slapsig import detect as _det
from slapsig.errors import ChannelError, SignalError
from slapsig.filters import check_band
from slapsig.progress import progress
from slapsig.recording import Channel, Recording
from slapsig.spl import reference_for

__all__ = [
    "EVENT_COLUMNS",
    "DETECTION_COLUMNS",
    "CLUSTER_COLUMNS",
    "DetectSettings",
    "ChannelDetections",
    "EventsResult",
    "onset_filter",
    "peak_frequencies",
    "detect_array",
    "detect_channel",
    "coincidence",
    "valve_labels",
    "repeatability",
    "detect",
]

#: Columns of the events table (DESIGN.md), then slapsig's own.
EVENT_COLUMNS: tuple[str, ...] = (
    "cycle", "time_s", "crank_deg", "channel", "side", "peak_freq_hz", "power_db", "snr_db", "duration_ms", "label",
    "event", "valve", "attribution", "n_channels", "channels", "cluster",
)

#: Columns of the per-channel detections.
DETECTION_COLUMNS: tuple[str, ...] = (
    "channel", "role", "sensor_side", "time_s", "crank_deg", "cycle", "peak_time_s", "end_time_s",
    "peak_freq_hz", "band_power", "power_db", "snr_db", "ratio_db", "duration_ms", "aligned_time_s", "event",
)

#: Columns of the repeatability table.
CLUSTER_COLUMNS: tuple[str, ...] = (
    "cluster", "side", "mean_deg", "spread_deg", "n_events", "n_cycles_present", "fraction_of_cycles", "label",
)

_EVENT_ROLES = ("acceleration", "sound_pressure")


@dataclass(frozen=True)
class DetectSettings:
    """Settings of the detector (all times in s, angles in deg, levels in dB).

    Attributes
    ----------
    band : (float, float)
        Band of the characteristic function, Hz (seed 004 section 7).
    omega0 : float
        Morlet omega0 (seed 004's m = 8).
    voices_per_octave : float
        Scale spacing of the band power.
    decimate : int or None
        Decimation of the band power; default the largest exact one
        (:func:`slapsig.cwt.max_decimation`), at most 16.
    on_db, off_db : float
        Hysteresis thresholds on ``band power / background`` (the background
        tracks the 20 % quantile, 1.7-1.9 dB below the mean of noise; white
        noise alone exceeds 7 dB a few times a second, noise with stationary
        tones of as much power hardly ever).
    prominence_db : float
        How far a maximum must stand out to be an event of its own.
    min_separation_s : float
        Closest two events on one channel (the larger survives).
    background_s : float
        Running window of the background.
    quantile : float
        Quantile the background tracks.
    floor_window_s : float
        Angle window of the per-angle floor, in s of the mean speed.
    min_cycles : int
        Fewest complete cycles for a per-angle floor.
    mask_pad_s : float
        The events of the first pass, widened by this on both sides, are
        left out of the second pass's background (their tails included).
    aic_pre_s : float
        Noise before the trigger window that the AIC picker sees.
    aic_lead_s : float
        Longest time an onset may precede its band-power maximum (the
        wavelet at 450 Hz spreads power about 2 ms); bounds the AIC window so
        that an earlier event merged into the same trigger window is not
        picked instead.
    noise_s : float
        Window of the noise estimate for the SNR.
    coincidence_s : float
        Largest onset difference of one event on two channels.
    power_margin_db, arrival_margin_s : float
        Attribution margins (module notes).
    sound_speed : float
        Speed of sound in m/s for the microphones' acoustic delay (air at
        20 degC; assumed).
    microphone_distance : float or None
        Microphone distance from the block in m; default the engine spec's,
        else 1 m (seed 004 section 6).
    valve_tolerance_deg : float
        Events this close to a valve event are ``valve-coincident``.
    cluster_gap_deg : float
        Events of one side closer than this in the cycle form a cluster.
    peak_voices_per_octave : float
        Frequency resolution of the peak-frequency CWT.
    """

    band: tuple[float, float] = (450.0, 3500.0)
    omega0: float = 8.0
    voices_per_octave: float = 8.0
    decimate: int | None = None
    on_db: float = 7.0
    off_db: float = 3.0
    prominence_db: float = 3.0
    min_separation_s: float = 1e-3
    background_s: float = 0.03
    quantile: float = 0.2
    floor_window_s: float = 12e-3
    min_cycles: int = 3
    mask_pad_s: float = 2e-3
    passes: int = 2
    aic_pre_s: float = 1e-3
    aic_lead_s: float = 2e-3
    noise_s: float = 0.03
    coincidence_s: float = 1.5e-3
    power_margin_db: float = 3.0
    arrival_margin_s: float = 5e-5
    sound_speed: float = 343.0
    microphone_distance: float | None = None
    valve_tolerance_deg: float = 5.0
    cluster_gap_deg: float = 15.0
    peak_voices_per_octave: float = 24.0

    def __post_init__(self) -> None:
        lo, hi = self.band
        if not (0 < lo < hi):
            raise SignalError(f"band {lo!r}-{hi!r} Hz is not a band; expected 0 < low < high (e.g. 450 3500)")
        if not self.off_db < self.on_db:
            raise SignalError(f"off_db {self.off_db!r} must lie below on_db {self.on_db!r} (hysteresis)")
        for name in ("min_separation_s", "background_s", "floor_window_s", "aic_pre_s", "aic_lead_s", "noise_s", "coincidence_s",
                     "sound_speed", "cluster_gap_deg"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise SignalError(f"detector setting {name} = {v!r} must be a positive number")


@dataclass(frozen=True)
class ChannelDetections:
    """Detections on one channel and the layers behind them.

    Attributes
    ----------
    table : DataFrame
        One row per detection (:data:`DETECTION_COLUMNS` but ``event``).
    cf : ndarray
        Characteristic function (band power, SI unit squared).
    background : Background
        Its background.
    fs_cf : float
        Sample rate of ``cf`` in Hz.
    t0 : float
        Time of ``cf[0]`` in s.
    """

    table: pd.DataFrame
    cf: np.ndarray
    background: _det.Background
    fs_cf: float
    t0: float

    @property
    def times(self) -> np.ndarray:
        """Times of the ``cf`` samples in s."""
        return self.t0 + np.arange(self.cf.size) / self.fs_cf

    @property
    def ratio_db(self) -> np.ndarray:
        """``10 log10(cf / background)``."""
        return 10.0 * np.log10(np.maximum(self.cf, 1e-300) / self.background.level)


@dataclass(frozen=True)
class EventsResult:
    """Slap events of a recording.

    Attributes
    ----------
    events : DataFrame
        One row per event (coincidence group), :data:`EVENT_COLUMNS`; the
        first ten are the events table of DESIGN.md.
    detections : DataFrame
        One row per detection on a channel (:data:`DETECTION_COLUMNS`).
    clusters : DataFrame
        Per-cycle repeatability (:data:`CLUSTER_COLUMNS`).
    channels : dict of str to ChannelDetections
        The layers per channel (for figures and diagnostics).
    settings : DetectSettings
    n_cycles : int
        Complete cycles analysed.
    valves : dict of str to float
        Valve timing used (deg), empty without an engine spec.
    """

    events: pd.DataFrame
    detections: pd.DataFrame
    clusters: pd.DataFrame
    channels: dict[str, ChannelDetections]
    settings: DetectSettings
    n_cycles: int
    valves: dict[str, float] = field(default_factory=dict)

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


# ---------------------------------------------------------------- channel
def onset_filter(x: np.ndarray, fs: float, low: float = 450.0, high: float = 3500.0) -> np.ndarray:
    """The waveform the AIC picker reads: causal high-pass, zero-phase low-pass.

    A zero-phase band-pass (the one the band power and the figures use)
    rings at its low edge *before* an abrupt onset, for milliseconds at
    450 Hz, and pulls AIC picks early by 0.1-0.3 ms at 15-20 dB.  A causal
    high-pass has no precursor and removes the combustion response below the
    band (8th-order Butterworth at ``low``); the zero-phase low-pass at twice
    ``high`` (4th order, below 0.45 fs) removes broadband noise while its
    precursor stays within about 0.05 ms.
    """
    import scipy.signal as sps

    hp = sps.butter(8, low, "highpass", fs=fs, output="sos")
    y = sps.sosfilt(hp, np.asarray(x, dtype=np.float64))
    f_lp = min(2.0 * high, 0.45 * fs)
    if f_lp > high:
        lp = sps.butter(4, f_lp, "lowpass", fs=fs, output="sos")
        y = sps.sosfiltfilt(lp, y)
    return y


def peak_frequencies(
    x: np.ndarray,
    fs: float,
    centres: np.ndarray,
    *,
    band: tuple[float, float] = (450.0, 3500.0),
    omega0: float = 8.0,
    voices_per_octave: float = 24.0,
    chunk: int = 128,
) -> np.ndarray:
    """Frequency of the largest CWT power at sample indices ``centres``.

    The Torrence-Compo power (whose labels are Fourier frequencies, so a
    tone's power peaks at its own frequency) is computed on segments of
    ``+-4`` largest scales around each centre, laid end to end in one
    transform; the maximum over frequency is refined by a parabola in
    log-frequency.
    """
    centres = np.asarray(centres, dtype=np.int64)
    if centres.size == 0:
        return np.empty(0)
    f = _cwt.frequencies(band[0], band[1], voices_per_octave=voices_per_octave)
    D = max(1, min(_cwt.max_decimation(fs, f, omega0=omega0), 16))
    half = int(math.ceil(4.0 * float(np.max(_cwt.scales_for(f, omega0))) * fs / D)) * D
    seg = 2 * half + D
    offs = np.arange(-half, half + D)
    out = np.empty(centres.size)
    lf = np.log(f)
    for a in range(0, centres.size, chunk):
        c = centres[a:a + chunk]
        idx = c[:, None] + offs[None, :]
        valid = (idx >= 0) & (idx < x.size)
        segs = np.where(valid, x[np.clip(idx, 0, x.size - 1)], 0.0).ravel()
        res = _cwt.cwt(segs, fs, f, omega0=omega0, decimate=D, output="power")
        p = np.asarray(res.power, dtype=np.float64)[:, (half // D)::(seg // D)][:, : c.size]
        j = np.argmax(p, axis=0)
        lp = np.log(np.maximum(p, 1e-300))
        jm, jp = np.clip(j - 1, 0, f.size - 1), np.clip(j + 1, 0, f.size - 1)
        cols = np.arange(c.size)
        y0, y1, y2 = lp[jm, cols], lp[j, cols], lp[jp, cols]
        den = y0 - 2 * y1 + y2
        inner = (j > 0) & (j < f.size - 1) & (den < 0)
        shift = np.where(inner, 0.5 * (y0 - y2) / np.where(inner, den, 1.0), 0.0)
        step = (lf[-1] - lf[0]) / (f.size - 1) if f.size > 1 else 0.0
        out[a:a + chunk] = np.exp(lf[j] + shift * step)
    return out


def _choose_decimation(fs: float, settings: DetectSettings) -> int:
    if settings.decimate is not None:
        return int(settings.decimate)
    f = _cwt.frequencies(settings.band[0], settings.band[1], voices_per_octave=settings.voices_per_octave)
    return max(1, min(_cwt.max_decimation(fs, f, omega0=settings.omega0), 16))


def detect_array(
    x: np.ndarray,
    fs: float,
    *,
    t0: float = 0.0,
    angle: Callable[[np.ndarray], np.ndarray] | None = None,
    ref: float = 1.0,
    settings: DetectSettings | None = None,
    name: str = "signal",
) -> ChannelDetections:
    """Detect events on one signal.

    Parameters
    ----------
    x : ndarray
        Samples in SI units.
    fs : float
        Sample rate in Hz.
    t0 : float
        Time of the first sample in s.
    angle : callable, optional
        Unwrapped crank angle (deg, 0 = firing TDC) at times in s, e.g.
        ``CrankAngle.angle``; enables the per-angle floor and the angle and
        cycle columns.
    ref : float
        Reference for ``power_db`` (SI; e.g. 20e-6 Pa).
    settings : DetectSettings, optional
    name : str
        For error messages.

    Returns
    -------
    ChannelDetections
    """
    st = settings or DetectSettings()
    lo, hi = st.band
    check_band(fs, lo, hi, what=name)
    x = np.asarray(x, dtype=np.float64)
    D = _choose_decimation(fs, st)
    cf = np.asarray(_cwt.band_power(x, fs, lo, hi, omega0=st.omega0, voices_per_octave=st.voices_per_octave,
                                    decimate=D), dtype=np.float64)
    cf = np.maximum(cf, 0.0)  # float32 round-off can leave tiny negatives
    fcf = fs / D
    tcf = t0 + np.arange(cf.size) / fcf
    a_cf = angle(tcf) if angle is not None else None
    min_sep = max(1, int(round(st.min_separation_s * fcf)))

    def run(crank: np.ndarray | None, mask: np.ndarray | None) -> tuple[_det.Background, _det.Picks]:
        bg = _det.background(cf, fcf, crank_deg=crank, mask=mask, window_s=st.background_s, quantile=st.quantile,
                             floor_window_s=st.floor_window_s, min_cycles=st.min_cycles)
        ratio = 10.0 * np.log10(np.maximum(cf, 1e-300) / bg.level)
        return bg, _det.pick_events(ratio, on_db=st.on_db, off_db=st.off_db, prominence_db=st.prominence_db,
                                    min_separation=min_sep)

    # pass 1 on the running quantile alone; pass 2 adds the per-angle floor
    # of the band power outside pass 1's events (module notes of slapsig.detect)
    bg, picks = run(None, None)
    pad = int(round(st.mask_pad_s * fcf))
    for _ in range(st.passes - 1):
        bg, picks = run(a_cf, _windows_mask(cf.size, picks, pad))
    n = len(picks)
    if n == 0:
        return ChannelDetections(_empty_detections(), cf, bg, fcf, t0)
    # AIC on the full-resolution waveform, from a little noise before the
    # trigger window to just after the band-power maximum, but never more
    # than aic_lead_s before that maximum nor before the previous one
    y = onset_filter(x, fs, lo, hi)
    peak_full = picks.peak * D
    lo_i = np.maximum(picks.start * D - int(round(st.aic_pre_s * fs)), peak_full - int(round(st.aic_lead_s * fs)))
    lo_i = np.maximum(lo_i, np.concatenate([[0], peak_full[:-1]]))
    lo_i = np.maximum(lo_i, 0)
    hi_i = np.minimum(peak_full + D, x.size)
    onset = _det.refine_onsets(y, lo_i, np.maximum(hi_i, lo_i + 5))
    # noise around each event with every triggered sample masked out
    mask = _windows_mask(cf.size, picks)
    noise = bg.shape * _det.masked_running_mean(cf / bg.shape, mask, max(3, int(round(st.noise_s * fcf))))
    pk_power = cf[picks.peak]
    nz = noise[picks.peak]
    tiny = np.finfo(np.float64).tiny
    snr_db = 10.0 * np.log10(np.maximum(pk_power - nz, tiny) / np.maximum(nz, tiny))
    time_s = t0 + onset / fs
    table = pd.DataFrame({
        "time_s": time_s,
        "peak_time_s": tcf[picks.peak],
        "end_time_s": t0 + np.minimum(picks.stop * D, x.size - 1) / fs,
        "peak_freq_hz": peak_frequencies(x, fs, peak_full, band=st.band, omega0=st.omega0,
                                         voices_per_octave=st.peak_voices_per_octave),
        "band_power": pk_power,
        "power_db": 10.0 * np.log10(np.maximum(pk_power, tiny) / ref**2),
        "snr_db": snr_db,
        "ratio_db": picks.ratio_db,
    })
    table["duration_ms"] = (table["end_time_s"] - table["time_s"]) * 1e3
    if angle is not None:
        ang = np.asarray(angle(time_s), dtype=np.float64)
        table["crank_deg"] = ang
        table["cycle"] = np.floor(ang / 720.0).astype(np.int64)
    else:
        table["crank_deg"] = np.nan
        table["cycle"] = pd.array([pd.NA] * n, dtype="Int64")
    return ChannelDetections(table, cf, bg, fcf, t0)


def _windows_mask(n: int, picks: _det.Picks, pad: int = 0) -> np.ndarray:
    """True inside the ``[start - pad, stop + pad)`` extents of ``picks``."""
    d = np.zeros(n + 1, dtype=np.int64)
    np.add.at(d, np.clip(picks.start - pad, 0, n), 1)
    np.add.at(d, np.clip(picks.stop + pad, 0, n), -1)
    return np.cumsum(d[:-1]) > 0


def _empty_detections() -> pd.DataFrame:
    return pd.DataFrame({c: pd.Series(dtype="float64") for c in (
        "time_s", "peak_time_s", "end_time_s", "peak_freq_hz", "band_power", "power_db", "snr_db", "ratio_db",
        "duration_ms", "crank_deg")}).assign(cycle=pd.Series(dtype="Int64"))


def detect_channel(
    channel: Channel,
    *,
    angle: Callable[[np.ndarray], np.ndarray] | None = None,
    settings: DetectSettings | None = None,
) -> ChannelDetections:
    """:func:`detect_array` on a channel (``power_db`` re the ISO 1683
    reference of its role, e.g. 20 uPa for sound pressure)."""
    try:
        ref = reference_for(channel.role)
    except SignalError:
        ref = 1.0
    if channel.n < 16:
        raise ChannelError(f"channel {channel.name!r}: {channel.n} samples are too few to detect events")
    x = channel.data
    if not np.all(np.isfinite(x)):
        raise ChannelError(
            f"channel {channel.name!r}: NaN or inf samples; read with nonfinite='interpolate' or crop them out"
        )
    det = detect_array(x, channel.fs, t0=channel.t0, angle=angle, ref=ref, settings=settings,
                       name=f"channel {channel.name!r}")
    tab = det.table.copy()
    tab.insert(0, "channel", channel.name)
    tab.insert(1, "role", channel.role)
    tab.insert(2, "sensor_side", channel.side if channel.side else "")
    return dataclasses.replace(det, table=tab)


# ---------------------------------------------------------- across channels
def coincidence(detections: pd.DataFrame, *, window_s: float = 1.5e-3) -> np.ndarray:
    """Group detections of different channels whose (aligned) onsets lie
    within ``window_s`` of a group's first onset.

    ``detections`` needs ``aligned_time_s`` and ``channel``; a channel joins
    a group at most once (a second detection on it starts a new group).

    Returns
    -------
    ndarray of int
        Group number of each row (in time order of the groups).
    """
    n = len(detections)
    group = np.full(n, -1, dtype=np.int64)
    if n == 0:
        return group
    t = detections["aligned_time_s"].to_numpy(dtype=np.float64)
    ch = detections["channel"].to_numpy()
    order = np.argsort(t, kind="stable")
    g = -1
    g_start = -np.inf
    members: set[Any] = set()
    for i in order:
        if t[i] - g_start > window_s or ch[i] in members:
            g += 1
            g_start = t[i]
            members = set()
        group[i] = g
        members.add(ch[i])
    return group


def _attribute(rows: pd.DataFrame, st: DetectSettings) -> tuple[int, str, str]:
    """Index (into rows) of the reference detection, the side and how it was decided."""
    sided = rows[rows["sensor_side"].isin(("TS", "ATS"))]
    if sided.empty:
        i = int(rows["time_s"].to_numpy().argmin())
        return i, "", "no sided channel"
    acc = sided[sided["role"] == "acceleration"]
    use = acc if not acc.empty else sided
    best: dict[str, pd.Series] = {}
    for side, part in use.groupby("sensor_side"):
        best[str(side)] = part.loc[part["power_db"].idxmax()]
    if len(best) == 1:
        (side, r), = best.items()
        return int(rows.index.get_loc(r.name)), side, "one side"
    ts, ats = best["TS"], best["ATS"]
    dp = float(ts["power_db"] - ats["power_db"])
    dt = float(ts["aligned_time_s"] - ats["aligned_time_s"])
    if abs(dp) >= st.power_margin_db:
        side, how = ("TS" if dp > 0 else "ATS"), "power"
    elif abs(dt) >= st.arrival_margin_s:
        side, how = ("TS" if dt < 0 else "ATS"), "arrival"
    else:
        side, how = ("TS" if dp >= 0 else "ATS"), "power"
    r = best[side]
    return int(rows.index.get_loc(r.name)), side, how


def valve_labels(crank_deg: np.ndarray, valves: Mapping[str, float], tolerance_deg: float = 5.0
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Label crank angles near a valve event.

    Returns
    -------
    label : ndarray of str
        ``"valve-coincident"`` within ``tolerance_deg`` (in the cycle, modulo
        720) of a valve event, else ``"slap"`` (``"slap"`` where the angle is
        unknown).
    valve : ndarray of str
        Name of the nearest valve event within tolerance, else ``""``.
    """
    a = np.asarray(crank_deg, dtype=np.float64)
    label = np.full(a.shape, "slap", dtype=object)
    valve = np.full(a.shape, "", dtype=object)
    if not valves or a.size == 0:
        return label, valve
    names = list(valves)
    ang = np.array([valves[k] for k in names], dtype=np.float64)
    d = np.abs((a[:, None] - ang[None, :] + 360.0) % 720.0 - 360.0)
    j = np.argmin(d, axis=1)
    near = np.isfinite(a) & (d[np.arange(a.size), j] <= tolerance_deg)
    label[near] = "valve-coincident"
    valve[near] = np.array(names, dtype=object)[j[near]]
    return label, valve


def repeatability(
    events: pd.DataFrame,
    complete_cycles: Sequence[int] | np.ndarray,
    *,
    gap_deg: float = 15.0,
) -> tuple[pd.DataFrame, np.ndarray]:
    """Cluster events of each side by crank angle in the cycle.

    Angles ``crank_deg mod 720`` are sorted on the circle and cut where two
    neighbours are more than ``gap_deg`` apart (the cut is placed across
    the largest gap, so a cluster may straddle 0/720).

    Parameters
    ----------
    events : DataFrame
        With ``crank_deg``, ``cycle``, ``side`` and ``label``.
    complete_cycles : sequence of int
        Cycles wholly inside the record; ``fraction_of_cycles`` counts the
        ones among them that hold an event of the cluster.

    Returns
    -------
    clusters : DataFrame
        :data:`CLUSTER_COLUMNS`; mean angle is the circular mean, spread the
        circular standard deviation, both in deg.
    cluster : ndarray of int
        Cluster of each event (-1 where the angle is unknown).
    """
    cl = np.full(len(events), -1, dtype=np.int64)
    rows: list[dict[str, Any]] = []
    complete = set(int(c) for c in complete_cycles)
    n_complete = len(complete)
    if events.empty or events["crank_deg"].isna().all():
        return pd.DataFrame(columns=list(CLUSTER_COLUMNS)), cl
    nxt = 0
    sides = events["side"].fillna("").to_numpy()
    for side in sorted(set(sides)):
        sel = np.flatnonzero((sides == side) & events["crank_deg"].notna().to_numpy())
        if sel.size == 0:
            continue
        ph = np.mod(events["crank_deg"].to_numpy(dtype=np.float64)[sel], 720.0)
        order = np.argsort(ph)
        ps = ph[order]
        gaps = np.diff(np.concatenate([ps, [ps[0] + 720.0]]))
        start = (int(np.argmax(gaps)) + 1) % ps.size
        rolled = np.roll(np.arange(ps.size), -start)
        unwrapped = ps[rolled].copy()
        unwrapped[unwrapped < unwrapped[0]] += 720.0
        cuts = np.flatnonzero(np.diff(unwrapped) > gap_deg) + 1
        for part in np.split(np.arange(ps.size), cuts):
            members = sel[order[rolled[part]]]
            rad = np.deg2rad(np.mod(events["crank_deg"].to_numpy(dtype=np.float64)[members], 720.0) / 2.0)
            z = np.mean(np.exp(1j * rad))
            mean = float(np.mod(np.rad2deg(np.angle(z)) * 2.0, 720.0))
            spread = float(np.rad2deg(np.sqrt(max(-2.0 * np.log(max(abs(z), 1e-300)), 0.0))) * 2.0)
            cyc = events["cycle"].to_numpy()[members]
            present = {int(c) for c in cyc if not pd.isna(c) and int(c) in complete}
            labels = events["label"].to_numpy()[members]
            vals, counts = np.unique(labels.astype(str), return_counts=True)
            rows.append({
                "cluster": nxt, "side": side, "mean_deg": mean, "spread_deg": spread, "n_events": int(members.size),
                "n_cycles_present": len(present),
                "fraction_of_cycles": len(present) / n_complete if n_complete else np.nan,
                "label": str(vals[np.argmax(counts)]),
            })
            cl[members] = nxt
            nxt += 1
    out = pd.DataFrame(rows, columns=list(CLUSTER_COLUMNS))
    if not out.empty:
        # number clusters in cycle order, so that tables read from 0 to 720 deg
        out = out.sort_values(["mean_deg", "side"]).reset_index(drop=True)
        remap = {int(old): new for new, old in enumerate(out["cluster"])}
        out["cluster"] = np.arange(len(out))
        cl = np.array([remap.get(int(c), -1) for c in cl], dtype=np.int64)
    return out, cl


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


def detect(
    rec: Recording,
    ca: Any = None,
    *,
    spec: Any = None,
    band: tuple[float, float] = (450.0, 3500.0),
    channels: Sequence[str] | None = None,
    settings: DetectSettings | None = None,
    **overrides: Any,
) -> EventsResult:
    """Detect, attribute, label and cluster the slap events of a recording.

    Parameters
    ----------
    rec : Recording
    ca : CrankAngle, optional
        Crank angle (:func:`slapsig.angle.crank_angle`); anything with
        ``angle(t)`` and a ``cycles`` table works.  Without it, events get
        times only (no angle, cycle, valve labels or clusters).
    spec : EngineSpec, optional
        Engine: valve timing for labels and the microphone distance.
    band : (float, float)
        Band in Hz (overrides ``settings.band``).
    channels : sequence of str, optional
        Channels to use; default every accelerometer and microphone.
    settings : DetectSettings, optional
    **overrides
        Fields of :class:`DetectSettings` to change.

    Returns
    -------
    EventsResult
    """
    st = settings or DetectSettings()
    st = dataclasses.replace(st, band=(float(band[0]), float(band[1])), **overrides)
    chans = _channels_to_use(rec, channels)
    for c in chans:
        check_band(c.fs, st.band[0], st.band[1], what=f"channel {c.name!r}")
    angle = ca.angle if ca is not None else None
    mic_d = st.microphone_distance
    if mic_d is None:
        mic_d = float(getattr(getattr(spec, "structure", None), "microphone_distance", 1.0) or 1.0)
    per: dict[str, ChannelDetections] = {}
    tables = []
    for c in progress(chans, total=len(chans), desc="events"):
        det = detect_channel(c, angle=angle, settings=st)
        per[c.name] = det
        tables.append(det.table)
    dets = pd.concat([t for t in tables if not t.empty], ignore_index=True) if any(
        not t.empty for t in tables) else pd.concat(tables, ignore_index=True)
    if dets.empty:
        dets = pd.DataFrame(columns=list(DETECTION_COLUMNS))
    delay = np.where(dets["role"].to_numpy() == "sound_pressure", mic_d / st.sound_speed, 0.0) if len(dets) else 0.0
    dets["aligned_time_s"] = dets["time_s"].astype(float) - delay
    dets["event"] = coincidence(dets, window_s=st.coincidence_s)
    valves = dict(spec.valves.as_dict()) if spec is not None and getattr(spec, "valves", None) is not None else {}
    complete = _complete_cycles(ca)
    rows = []
    for g, part in dets.groupby("event", sort=True):
        i, side, how = _attribute(part, st)
        r = part.iloc[i]
        rows.append({
            "cycle": r["cycle"], "time_s": float(r["time_s"]), "crank_deg": float(r["crank_deg"]),
            "channel": r["channel"], "side": side, "peak_freq_hz": float(r["peak_freq_hz"]),
            "power_db": float(r["power_db"]), "snr_db": float(r["snr_db"]), "duration_ms": float(r["duration_ms"]),
            "event": int(g), "attribution": how, "n_channels": int(len(part)),
            "channels": ";".join(part.sort_values("aligned_time_s")["channel"].astype(str)),
        })
    events = pd.DataFrame(rows)
    if events.empty:
        events = pd.DataFrame(columns=list(EVENT_COLUMNS))
        clusters = pd.DataFrame(columns=list(CLUSTER_COLUMNS))
    else:
        lab, valve = valve_labels(events["crank_deg"].to_numpy(dtype=np.float64), valves, st.valve_tolerance_deg)
        events["label"] = lab
        events["valve"] = valve
        clusters, cl = repeatability(events, complete, gap_deg=st.cluster_gap_deg)
        events["cluster"] = cl
        events["cycle"] = events["cycle"].astype("Int64")
        events = events[list(EVENT_COLUMNS)].sort_values("time_s").reset_index(drop=True)
    dets = dets[list(DETECTION_COLUMNS)].sort_values(["time_s", "channel"]).reset_index(drop=True)
    return EventsResult(events, dets, clusters, per, st, len(complete), valves)


def _complete_cycles(ca: Any) -> np.ndarray:
    if ca is None:
        return np.empty(0, dtype=np.int64)
    cyc = getattr(ca, "cycles", None)
    if cyc is not None and len(cyc) and "cycle" in cyc:
        return np.asarray(cyc["cycle"], dtype=np.int64)
    return np.empty(0, dtype=np.int64)
