"""Slap events of a recording: detection per channel, TS/ATS attribution,
valve labels and per-cycle repeatability.

Per channel (:func:`detect_array`, :func:`detect_channel`) stationary tones
are first removed (:func:`slapsig.signal.tones.remove_tones`), then the layers of
:mod:`slapsig.events.layers` run on the CWT band power (:func:`slapsig.signal.wavelets.band_power`,
decimated exactly): robust background, hysteresis triggers, picks split
where the band-passed envelope shows two events the band power merged, AIC
onsets on the full-resolution waveform, SNR against the noise around each
event, and the peak frequency from the CWT power at the band-power maximum.

Across channels (:func:`detect`) detections coincide when their onsets lie
within ``coincidence_s`` (microphone onsets first moved back by their
acoustic delay, :func:`acoustic_delays`), as in ObsPy's
``coincidence_trigger``, strongest detection first, nearest partner per
channel (:func:`coincidence`).  A coincidence group is one event; its side is that
of the louder sensor (the event's power above each channel's background)
when the two sides differ by ``power_margin_db`` or more, else that of the
earlier arrival (``arrival_margin_s``), else none
(``attribution`` = ``"ambiguous"``: a valve closure heard alike on both
sides, say).  Accelerometers decide when they saw the event (structure-borne,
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

from slapsig.errors import ChannelError, SignalError
from slapsig.events import layers as _det
from slapsig.io.recording import Channel, Recording
from slapsig.progress import StepBar
from slapsig.signal import wavelets as _cwt
from slapsig.signal.filters import bandpass, check_band
from slapsig.signal.levels import reference_for
from slapsig.signal.tones import remove_tones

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
    "acoustic_delays",
    "valve_labels",
    "repeatability",
    "detect",
]

#: Columns of the events table (DESIGN.md), then slapsig's own.
EVENT_COLUMNS: tuple[str, ...] = (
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
    "event",
    "valve",
    "attribution",
    "n_channels",
    "channels",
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
    "peak_time_s",
    "end_time_s",
    "peak_freq_hz",
    "band_power",
    "power_db",
    "excess_db",
    "snr_db",
    "ratio_db",
    "duration_ms",
    "aligned_time_s",
    "aligned_peak_s",
    "event",
)

#: Columns of the repeatability table.
CLUSTER_COLUMNS: tuple[str, ...] = (
    "cluster",
    "side",
    "mean_deg",
    "spread_deg",
    "n_events",
    "n_cycles_present",
    "fraction_of_cycles",
    "label",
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
    n_bands : int
        Sub-bands of the whitened band power (1: the plain band power).
    remove_tones, tone_threshold_db, tone_frame_s
        Remove stationary tones (spectral lines standing ``tone_threshold_db``
        above their neighbourhood, in frames of ``tone_frame_s``) from each
        channel before anything else (:func:`slapsig.signal.tones.remove_tones`):
        a tone masks weak events near its frequency and misleads the AIC
        onset picker.
    decimate : int or None
        Decimation of the band power; default the largest exact one
        (:func:`slapsig.signal.wavelets.max_decimation`), at most 16.
    on_db, off_db : float
        Hysteresis thresholds on ``band power / background`` (the background
        tracks the 20 % quantile, 1.7-1.9 dB below the mean of noise; white
        noise alone exceeds 7 dB a few times a second, 8 dB about once).
    prominence_db : float
        How far a maximum must stand out to be an event of its own.
    split, split_smooth_s, split_separation_s, split_on_db, split_prominence_db
        Split picks of the (smooth) whitened band power where the squared
        Hilbert envelope of the band-passed channel, smoothed over
        ``split_smooth_s``, shows maxima at least ``split_separation_s``
        apart, each ``split_on_db`` over its background and standing out by
        ``split_prominence_db`` (:func:`slapsig.events.layers.split_picks`).  The
        envelope's background tracks its 20 % quantile, 6.5 dB below the
        mean of noise, so 16 dB is about 10 dB above the noise.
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
    aic_lead_s, aic_lead_scales : float
        Longest time an onset may precede its band-power maximum:
        ``aic_lead_scales`` wavelet scales at the event's peak frequency plus
        0.2 ms, at most ``aic_lead_s``.  Bounds the AIC window so that an
        earlier event merged into the same trigger window is not picked
        instead.
    aic_post_s : float
        The AIC window runs this far past the band-power maximum (never
        beyond half-way to the next): a burst shorter than a wavelet scale
        has its maximum at its onset.
    noise_s : float
        Window of the noise estimate for the SNR.
    coincidence_s : float
        Largest onset difference of one event on two channels (after the
        microphones' acoustic delay).
    power_margin_db, arrival_margin_s : float
        Attribution margins (module notes).
    sound_speed : float
        Speed of sound in m/s for the microphones' acoustic delay (air at
        20 degC; assumed).
    microphone_distance : float or None
        Microphone distance from the block in m; default the engine spec's,
        else 1 m (seed 004 section 6).
    valve_tolerance_deg : float
        Events this close to a valve event are ``valve-coincident``: spec
        timings are nominal ("about", seed 004 section 8.1), seating impacts
        follow them by a few degrees, and an onset 0.2 ms off is 4 deg at
        3500 rpm.
    cluster_gap_deg : float
        Events of one side closer than this in the cycle form a cluster.
    peak_voices_per_octave : float
        Frequency resolution of the peak-frequency CWT.
    """

    band: tuple[float, float] = (450.0, 3500.0)
    omega0: float = 8.0
    voices_per_octave: float = 8.0
    n_bands: int = 6
    remove_tones: bool = True
    tone_threshold_db: float = 10.0
    tone_frame_s: float = 0.04
    decimate: int | None = None
    on_db: float = 8.0
    off_db: float = 3.0
    prominence_db: float = 2.0
    split: bool = True
    split_smooth_s: float = 0.1e-3
    split_separation_s: float = 0.7e-3
    split_on_db: float = 16.0
    split_prominence_db: float = 6.0
    min_separation_s: float = 1e-3
    background_s: float = 0.03
    quantile: float = 0.2
    floor_window_s: float = 12e-3
    min_cycles: int = 3
    mask_pad_s: float = 2e-3
    passes: int = 2
    aic_pre_s: float = 1e-3
    aic_lead_s: float = 2e-3
    aic_lead_scales: float = 1.2
    aic_post_s: float = 0.5e-3
    noise_s: float = 0.03
    coincidence_s: float = 1e-3
    power_margin_db: float = 3.0
    arrival_margin_s: float = 5e-5
    sound_speed: float = 343.0
    microphone_distance: float | None = None
    valve_tolerance_deg: float = 10.0
    cluster_gap_deg: float = 15.0
    peak_voices_per_octave: float = 12.0

    @property
    def progress_steps(self) -> int:
        """Steps :func:`detect_array` reports per channel (its ``on_step`` calls):
        tones, band power, envelope, each pass, onsets, peak frequencies, noise."""
        return 6 + max(int(self.passes), 1)

    def __post_init__(self) -> None:
        lo, hi = self.band
        if not (0 < lo < hi):
            raise SignalError(f"band {lo!r}-{hi!r} Hz is not a band; expected 0 < low < high (e.g. 450 3500)")
        if not self.off_db < self.on_db:
            raise SignalError(f"off_db {self.off_db!r} must lie below on_db {self.on_db!r} (hysteresis)")
        for name in (
            "min_separation_s",
            "background_s",
            "floor_window_s",
            "aic_pre_s",
            "aic_lead_s",
            "noise_s",
            "coincidence_s",
            "sound_speed",
            "cluster_gap_deg",
        ):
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
        CWT band power of the whole band (SI unit squared).
    cfw : ndarray
        The characteristic function: whitened band power (the mean over
        sub-bands of each sub-band's power over its background).
    background : Background
        Background of ``cfw``.
    fs_cf : float
        Sample rate of ``cf`` in Hz.
    t0 : float
        Time of ``cf[0]`` in s.
    """

    table: pd.DataFrame
    cf: np.ndarray
    cfw: np.ndarray
    background: _det.Background
    fs_cf: float
    t0: float

    @property
    def times(self) -> np.ndarray:
        """Times of the ``cf`` samples in s."""
        return self.t0 + np.arange(self.cf.size) / self.fs_cf

    @property
    def ratio_db(self) -> np.ndarray:
        """``10 log10(cfw / background)``, what the triggers see."""
        return 10.0 * np.log10(np.maximum(self.cfw, 1e-300) / self.background.level)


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
    acoustic_delays : dict of str to float
        Delay in s subtracted from each microphone's onsets before the
        coincidence (:func:`acoustic_delays`).
    """

    events: pd.DataFrame
    detections: pd.DataFrame
    clusters: pd.DataFrame
    channels: dict[str, ChannelDetections]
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


# ---------------------------------------------------------------- channel
def onset_filter(x: np.ndarray, fs: float, low: float = 450.0, high: float = 3500.0) -> np.ndarray:
    """The waveform the AIC picker reads: causal, so nothing precedes an onset.

    A zero-phase band-pass (the one the band power and the figures use)
    rings at its low edge *before* an abrupt onset, for milliseconds at
    450 Hz, and pulls AIC picks early by 0.1-0.3 ms at 15-20 dB; even a
    zero-phase low-pass at 7 kHz leaks a few per cent of an onset 0.1 ms
    ahead, which the picker finds at 40 dB.  Here an 8th-order Butterworth
    high-pass at ``low`` removes the combustion response below the band and
    a 2nd-order low-pass at twice ``high`` (below 0.45 fs) the broadband
    noise above it, both causal; the output is advanced by the low-pass's
    group delay at low frequency, ``sqrt(2) / (2 pi f_c)`` (0.03 ms at
    7 kHz), so that picks need no correction.
    """
    import scipy.signal as sps

    hp = sps.butter(8, low, "highpass", fs=fs, output="sos")
    y = sps.sosfilt(hp, np.asarray(x, dtype=np.float64))
    f_lp = min(2.0 * high, 0.45 * fs)
    if f_lp > high:
        lp = sps.butter(2, f_lp, "lowpass", fs=fs, output="sos")
        y = sps.sosfilt(lp, y)
        shift = int(round(math.sqrt(2.0) / (2.0 * math.pi * f_lp) * fs))
        if shift:
            y = np.concatenate([y[shift:], np.zeros(shift)])
    return y


def peak_frequencies(
    x: np.ndarray,
    fs: float,
    centres: np.ndarray,
    *,
    band: tuple[float, float] = (450.0, 3500.0),
    omega0: float = 8.0,
    voices_per_octave: float = 12.0,
    chunk: int = 128,
) -> np.ndarray:
    """Frequency of the largest CWT power of the events at sample indices
    ``centres``, above each scale's background.

    The Torrence-Compo power (whose labels are Fourier frequencies, so a
    tone's power peaks at its own frequency) is computed on segments of
    ``+-3`` largest scales around each centre (the wavelet's weight beyond is
    below 1 %), laid end to end in one transform.
    At each centre the power above the segment's median power of
    the same scale is the event's own (a stationary tone, constant in time,
    drops out); its maximum over frequency is refined by a parabola in
    log-frequency.
    """
    centres = np.asarray(centres, dtype=np.int64)
    if centres.size == 0:
        return np.empty(0)
    f = _cwt.frequencies(band[0], band[1], voices_per_octave=voices_per_octave)
    D = _decimation(fs, f, omega0)
    half = int(math.ceil(3.0 * float(np.max(_cwt.scales_for(f, omega0))) * fs / D)) * D
    seg = 2 * half + D
    offs = np.arange(-half, half + D)
    out = np.empty(centres.size)
    lf = np.log(f)
    for a in range(0, centres.size, chunk):
        c = centres[a : a + chunk]
        idx = c[:, None] + offs[None, :]
        valid = (idx >= 0) & (idx < x.size)
        segs = np.where(valid, x[np.clip(idx, 0, x.size - 1)], 0.0).ravel()
        res = _cwt.cwt(segs, fs, f, omega0=omega0, decimate=D, output="power")
        pw = res.power[:, : c.size * (seg // D)].reshape(f.size, c.size, seg // D)
        # the median over the segment (np.median's value: the middle one of an odd count), sorted in the
        # transform's float32, which float64 holds exactly (a third of the time of np.median in float64)
        srt = np.sort(pw, axis=2)
        k = pw.shape[2] // 2
        med = srt[:, :, k].astype(np.float64)
        if pw.shape[2] % 2 == 0:
            med = (srt[:, :, k - 1].astype(np.float64) + med) / 2.0
        p = pw[:, :, half // D].astype(np.float64) - med
        p = np.maximum(p, 1e-300)
        j = np.argmax(p, axis=0)
        lp = np.log(np.maximum(p, 1e-300))
        jm, jp = np.clip(j - 1, 0, f.size - 1), np.clip(j + 1, 0, f.size - 1)
        cols = np.arange(c.size)
        y0, y1, y2 = lp[jm, cols], lp[j, cols], lp[jp, cols]
        den = y0 - 2 * y1 + y2
        inner = (j > 0) & (j < f.size - 1) & (den < 0)
        shift = np.where(inner, 0.5 * (y0 - y2) / np.where(inner, den, 1.0), 0.0)
        step = (lf[-1] - lf[0]) / (f.size - 1) if f.size > 1 else 0.0
        out[a : a + chunk] = np.exp(lf[j] + shift * step)
    return out


def _decimation(fs: float, freqs: np.ndarray, omega0: float) -> int:
    """The largest exact decimation of a CWT at ``freqs``
    (:func:`slapsig.signal.wavelets.max_decimation`), at most 16."""
    return max(1, min(_cwt.max_decimation(fs, freqs, omega0=omega0), 16))


def _choose_decimation(fs: float, settings: DetectSettings) -> int:
    if settings.decimate is not None:
        return int(settings.decimate)
    f = _cwt.frequencies(settings.band[0], settings.band[1], voices_per_octave=settings.voices_per_octave)
    return _decimation(fs, f, settings.omega0)


def detect_array(
    x: np.ndarray,
    fs: float,
    *,
    t0: float = 0.0,
    angle: Callable[[np.ndarray], np.ndarray] | None = None,
    ref: float = 1.0,
    settings: DetectSettings | None = None,
    name: str = "signal",
    on_step: Callable[[], None] | None = None,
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
    on_step : callable, optional
        Called after each of the ``settings.progress_steps`` steps (for a
        progress bar that advances within a long channel, :class:`StepBar`).

    Returns
    -------
    ChannelDetections
    """
    st = settings or DetectSettings()
    done = 0

    def step(upto: int | None = None) -> None:
        nonlocal done
        for _ in range(done, st.progress_steps if upto is None else min(upto, st.progress_steps)):
            done += 1
            if on_step is not None:
                on_step()

    lo, hi = st.band
    check_band(fs, lo, hi, what=name)
    x = np.asarray(x, dtype=np.float64)
    if st.remove_tones:
        x = remove_tones(
            x, fs, band=(0.5 * lo, min(2.0 * hi, 0.5 * fs)), frame_s=st.tone_frame_s, threshold_db=st.tone_threshold_db
        ).signal
    step(1)
    D = _choose_decimation(fs, st)
    # band power in n_bands contiguous sub-bands of one log-spaced scale grid:
    # their sum is the band power of the whole band
    f_all = _cwt.frequencies(lo, hi, voices_per_octave=st.voices_per_octave)
    groups = [g for g in np.array_split(f_all, max(1, min(st.n_bands, f_all.size))) if g.size]
    cfs = [
        np.maximum(np.asarray(_cwt.band_power(x, fs, freqs=g, omega0=st.omega0, decimate=D), dtype=np.float64), 0.0)
        for g in groups
    ]  # float32 round-off: tiny negatives
    cf = np.sum(cfs, axis=0)
    step(2)
    fcf = fs / D
    tcf = t0 + np.arange(cf.size) / fcf
    a_cf = angle(tcf) if angle is not None else None
    min_sep = max(1, int(round(st.min_separation_s * fcf)))
    bg_kw = {
        "window_s": st.background_s,
        "quantile": st.quantile,
        "floor_window_s": st.floor_window_s,
        "min_cycles": st.min_cycles,
    }
    tiny = np.finfo(np.float64).tiny

    # a sharper characteristic function, for splitting events that the
    # whitened band power merges: the band-passed envelope power smoothed
    # over split_smooth_s, on the grid of cf
    split = st.split
    if split:
        yb = bandpass(x, fs, lo, hi)
        cf_sharp = _det.envelope_power(yb, fs, smooth_s=st.split_smooth_s, decimate=D)[: cf.size]
        del yb
    step(3)

    def run(crank: np.ndarray | None, mask: np.ndarray | None):
        # whitened band power: each sub-band over its own background, averaged,
        # so that a stationary tone (constant power in its sub-band) does not
        # drown events in the others
        # the samples sorted by angle in the cycle once, for every per-angle floor of this pass
        phases = _det.cycle_phases(crank, mask) if crank is not None else None
        bgs = [_det.background(c, fcf, crank_deg=crank, mask=mask, phases=phases, **bg_kw) for c in cfs]
        cfw = np.mean([c / g.level for c, g in zip(cfs, bgs, strict=True)], axis=0)
        bgw = _det.background(cfw, fcf, mask=mask, **bg_kw)
        ratio = 10.0 * np.log10(np.maximum(cfw, tiny) / bgw.level)
        picks = _det.pick_events(
            ratio, on_db=st.on_db, off_db=st.off_db, prominence_db=st.prominence_db, min_separation=min_sep
        )
        if split:
            bsh = _det.background(cf_sharp, fcf, crank_deg=crank, mask=mask, phases=phases, **bg_kw)
            sharp = 10.0 * np.log10(np.maximum(cf_sharp, tiny) / bsh.level)
            picks = _det.split_picks(
                picks,
                ratio,
                sharp,
                on_db=st.on_db,
                sharp_on_db=st.split_on_db,
                prominence_db=st.split_prominence_db,
                min_separation=max(1, int(round(st.split_separation_s * fcf))),
            )
        return bgs, cfw, bgw, picks

    # pass 1 with per-angle floors from all samples (a low quantile over wide
    # windows keeps most events out), pass 2 with per-angle floors of
    # the band power outside pass 1's events (module notes of slapsig.events.layers)
    bgs, cfw, bgw, picks = run(a_cf, None)
    step(4)
    pad = int(round(st.mask_pad_s * fcf))
    for k in range(st.passes - 1):
        mask = _windows_mask(cf.size, picks, pad)
        del bgs, cfw, bgw  # the pass before is not needed any more (memory)
        bgs, cfw, bgw, picks = run(a_cf, mask)
        step(5 + k)
    n = len(picks)
    if n == 0:
        step()
        return ChannelDetections(_empty_detections(), cf, cfw, bgw, fcf, t0)
    # AIC on the full-resolution waveform, from a little noise before the
    # trigger window to just after the band-power maximum, but never more
    # than aic_lead_s before that maximum nor before the previous one
    y = onset_filter(x, fs, lo, hi)
    peak_full = picks.peak * D
    f_peak = peak_frequencies(
        x, fs, peak_full, band=st.band, omega0=st.omega0, voices_per_octave=st.peak_voices_per_octave
    )
    step(st.progress_steps - 2)
    # the band power of an event at f peaks within about one wavelet scale
    # (0.8 ms at 1.6 kHz, 2 ms at 600 Hz for omega0 = 8) after its onset
    scale = np.asarray(_cwt.scales_for(f_peak, st.omega0), dtype=np.float64)
    lead = np.minimum(st.aic_lead_s, st.aic_lead_scales * scale + 0.2e-3)
    lo_i = np.maximum(picks.start * D - int(round(st.aic_pre_s * fs)), peak_full - np.round(lead * fs).astype(np.int64))
    lo_i = np.maximum(lo_i, np.concatenate([[0], peak_full[:-1]]))
    # an event split from the one before it starts no earlier than the cut
    cut = np.concatenate([[False], picks.start[1:] == picks.stop[:-1]])
    lo_i = np.where(cut, np.maximum(lo_i, picks.start * D), lo_i)
    lo_i = np.maximum(lo_i, 0)
    # the band power of a short burst (decay below a wavelet scale) peaks at
    # its onset, so the window runs on past the maximum to hold the burst's
    # first cycles, but not into the next event's rise
    nxt = np.concatenate([peak_full[1:], [x.size]])
    hi_i = np.minimum(peak_full + max(D, int(round(st.aic_post_s * fs))), (peak_full + nxt) // 2 + D)
    hi_i = np.minimum(hi_i, x.size)
    onset = _det.refine_onsets(y, lo_i, np.maximum(hi_i, lo_i + 5))
    del y
    step(st.progress_steps - 1)
    # band-power noise around each event, every triggered sample masked out,
    # each sub-band following its own per-angle floor
    mask = _windows_mask(cf.size, picks)
    w_noise = max(3, int(round(st.noise_s * fcf)))
    noise = np.sum(
        [g.shape * _det.masked_running_mean(c / g.shape, mask, w_noise) for c, g in zip(cfs, bgs, strict=True)], axis=0
    )
    pk_power = cf[picks.peak]
    nz = noise[picks.peak]
    # the event's own power above the noise (at least 1e-3 of it: -30 dB)
    excess = np.maximum(pk_power - nz, 1e-3 * nz)
    snr_db = 10.0 * np.log10(np.maximum(excess, tiny) / np.maximum(nz, tiny))
    time_s = t0 + onset / fs
    table = pd.DataFrame(
        {
            "time_s": time_s,
            "peak_time_s": tcf[picks.peak],
            "end_time_s": t0 + np.minimum(picks.stop * D, x.size - 1) / fs,
            "peak_freq_hz": f_peak,
            "band_power": pk_power,
            "power_db": 10.0 * np.log10(np.maximum(pk_power, tiny) / ref**2),
            "excess_db": 10.0 * np.log10(np.maximum(excess, tiny) / ref**2),
            "snr_db": snr_db,
            "ratio_db": picks.ratio_db,
        }
    )
    table["duration_ms"] = (table["end_time_s"] - table["time_s"]) * 1e3
    if angle is not None:
        ang = np.asarray(angle(time_s), dtype=np.float64)
        table["crank_deg"] = ang
        table["cycle"] = np.floor(ang / 720.0).astype(np.int64)
    else:
        table["crank_deg"] = np.nan
        table["cycle"] = pd.array([pd.NA] * n, dtype="Int64")
    step()
    return ChannelDetections(table, cf, cfw, bgw, fcf, t0)


def _windows_mask(n: int, picks: _det.Picks, pad: int = 0) -> np.ndarray:
    """True inside the ``[start - pad, stop + pad)`` extents of ``picks``."""
    d = np.zeros(n + 1, dtype=np.int64)
    np.add.at(d, np.clip(picks.start - pad, 0, n), 1)
    np.add.at(d, np.clip(picks.stop + pad, 0, n), -1)
    return np.cumsum(d[:-1]) > 0


def _empty_detections() -> pd.DataFrame:
    return pd.DataFrame(
        {
            c: pd.Series(dtype="float64")
            for c in (
                "time_s",
                "peak_time_s",
                "end_time_s",
                "peak_freq_hz",
                "band_power",
                "power_db",
                "excess_db",
                "snr_db",
                "ratio_db",
                "duration_ms",
                "crank_deg",
            )
        }
    ).assign(cycle=pd.Series(dtype="Int64"))


def detect_channel(
    channel: Channel,
    *,
    angle: Callable[[np.ndarray], np.ndarray] | None = None,
    settings: DetectSettings | None = None,
    on_step: Callable[[], None] | None = None,
) -> ChannelDetections:
    """:func:`detect_array` on a channel (``power_db`` re the ISO 1683
    reference of its role, e.g. 20 uPa for sound pressure).  The samples are
    read for this call only (not kept in the channel), so that a recording's
    channels do not all stay in memory."""
    try:
        ref = reference_for(channel.role)
    except SignalError:
        ref = 1.0
    if channel.n < 16:
        raise ChannelError(f"channel {channel.name!r}: {channel.n} samples are too few to detect events")
    x = channel.read()
    if not np.all(np.isfinite(x)):
        raise ChannelError(
            f"channel {channel.name!r}: NaN or inf samples; read with nonfinite='interpolate' or crop them out"
        )
    det = detect_array(
        x,
        channel.fs,
        t0=channel.t0,
        angle=angle,
        ref=ref,
        settings=settings,
        name=f"channel {channel.name!r}",
        on_step=on_step,
    )
    tab = det.table.copy()
    tab.insert(0, "channel", channel.name)
    tab.insert(1, "role", channel.role)
    tab.insert(2, "sensor_side", channel.side if channel.side else "")
    return dataclasses.replace(det, table=tab)


# ---------------------------------------------------------- across channels
def coincidence(detections: pd.DataFrame, *, window_s: float = 1e-3) -> np.ndarray:
    """Group detections of different channels that see the same event.

    Strongest first (by ``ratio_db``): an ungrouped detection starts a
    group, and every other channel adds its ungrouped detection nearest in
    ``aligned_peak_s`` (band-power maximum, microphones' acoustic delay
    removed), if within ``window_s``.  Maxima rather than onsets, because
    the band power of one event peaks at nearly the same time on every
    channel, while the onset of a weak copy (the other side's) may be
    picked a millisecond off; nearest rather than first in the window, so
    that two events closer than the window on different sides stay two.

    Returns
    -------
    ndarray of int
        Group of each row, numbered in time order of the groups' strongest
        members.
    """
    n = len(detections)
    group = np.full(n, -1, dtype=np.int64)
    if n == 0:
        return group
    t = detections["aligned_peak_s"].to_numpy(dtype=np.float64)
    ch = detections["channel"].astype(str).to_numpy()
    strength = detections["ratio_db"].to_numpy(dtype=np.float64)
    per_ch = {c: np.flatnonzero(ch == c) for c in np.unique(ch)}
    per_ch = {c: idx[np.argsort(t[idx], kind="stable")] for c, idx in per_ch.items()}
    # each detection's candidates on every channel: those within the window
    # (sorted times), so that finding the nearest free one costs O(window)
    ranges = {
        c: (np.searchsorted(t[idx], t - window_s, side="left"), np.searchsorted(t[idx], t + window_s, side="right"))
        for c, idx in per_ch.items()
    }
    lead_time = []
    g = 0
    for i in np.argsort(-strength, kind="stable"):
        if group[i] >= 0:
            continue
        group[i] = g
        for c, idx in per_ch.items():
            if c == ch[i]:
                continue
            lo, hi = ranges[c][0][i], ranges[c][1][i]
            if hi <= lo:
                continue
            cand = idx[lo:hi]
            free = cand[group[cand] < 0]
            if free.size == 0:
                continue
            j = free[np.argmin(np.abs(t[free] - t[i]))]
            if abs(t[j] - t[i]) <= window_s:
                group[j] = g
        lead_time.append(t[i])
        g += 1
    order = np.argsort(np.argsort(np.asarray(lead_time), kind="stable"))
    return order[group]


def acoustic_delays(
    detections: pd.DataFrame, *, default_s: float, max_s: float = 6e-3, min_pairs: int = 3
) -> dict[str, float]:
    """Acoustic delay of each microphone behind the accelerometers.

    The delay is the mode of the differences between the band-power maxima
    of microphone and accelerometer detections that lie in ``[0, max_s]`` (histogram of 0.1 ms bins smoothed
    over three, then the median of the differences within 0.3 ms of the
    mode): the sound of a block event reaches a microphone one path length
    later, whatever the microphone's distance.  Without accelerometer
    detections, or with fewer than ``min_pairs`` differences near the mode,
    ``default_s`` (distance over sound speed).

    Returns
    -------
    dict
        Channel name to delay in s (0 for non-microphones).
    """
    out: dict[str, float] = {}
    if detections.empty:
        return out
    roles = detections.groupby("channel")["role"].first()
    acc_t = np.sort(detections.loc[detections["role"] == "acceleration", "peak_time_s"].to_numpy(dtype=np.float64))
    for ch, role in roles.items():
        if role != "sound_pressure":
            out[str(ch)] = 0.0
            continue
        out[str(ch)] = float(default_s)
        if acc_t.size == 0:
            continue
        mt = detections.loc[detections["channel"] == ch, "peak_time_s"].to_numpy(dtype=np.float64)
        lo = np.searchsorted(acc_t, mt - max_s, side="left")
        hi = np.searchsorted(acc_t, mt, side="right")
        diffs = np.concatenate([m - acc_t[a:b] for m, a, b in zip(mt, lo, hi, strict=True)]) if mt.size else np.empty(0)
        if diffs.size < min_pairs:
            continue
        edges = np.arange(0.0, max_s + 1e-4, 1e-4)
        hist, _ = np.histogram(diffs, bins=edges)
        smooth = np.convolve(hist, np.ones(3), mode="same")
        mode = 0.5 * (edges[np.argmax(smooth)] + edges[np.argmax(smooth) + 1])
        near = diffs[np.abs(diffs - mode) <= 3e-4]
        if near.size >= min_pairs:
            out[str(ch)] = float(np.median(near))
    return out


def _attribute(
    side: np.ndarray, is_acc: np.ndarray, excess_db: np.ndarray, t_aligned: np.ndarray, st: DetectSettings
) -> tuple[int, str, str]:
    """Reference detection (index into the arrays of one group), the event's
    side and how it was decided (module notes)."""
    sided = (side == "TS") | (side == "ATS")
    if not np.any(sided):
        return int(np.argmin(t_aligned)), "", "no sided channel"
    use = sided & is_acc if np.any(sided & is_acc) else sided
    best: dict[str, int] = {}
    for sd in ("TS", "ATS"):
        idx = np.flatnonzero(use & (side == sd))
        if idx.size:
            best[sd] = int(idx[np.argmax(excess_db[idx])])
    if len(best) == 1:
        ((sd, i),) = best.items()
        return i, sd, "one side"
    ts, ats = best["TS"], best["ATS"]
    # the event's power above each channel's background, not the band
    # power itself, which holds each side's own stationary tones
    dp = float(excess_db[ts] - excess_db[ats])
    dt = float(t_aligned[ts] - t_aligned[ats])
    if abs(dp) >= st.power_margin_db:
        sd, how = ("TS" if dp > 0 else "ATS"), "power"
    elif abs(dt) >= st.arrival_margin_s:
        sd, how = ("TS" if dt < 0 else "ATS"), "arrival"
    else:
        # as loud and as early on both sides (a valve closure, say): no side
        return (ts if dt <= 0 else ats), "", "ambiguous"
    return best[sd], sd, how


def valve_labels(
    crank_deg: np.ndarray, valves: Mapping[str, float], tolerance_deg: float = 5.0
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
    complete = {int(c) for c in complete_cycles}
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
            # abs: a single event has -2 log|z| = -0.0, whose root is -0.0
            spread = float(np.rad2deg(np.sqrt(abs(-2.0 * np.log(min(max(abs(z), 1e-300), 1.0))))) * 2.0)
            cyc = events["cycle"].to_numpy()[members]
            present = {int(c) for c in cyc if not pd.isna(c) and int(c) in complete}
            labels = events["label"].to_numpy()[members]
            vals, counts = np.unique(labels.astype(str), return_counts=True)
            rows.append(
                {
                    "cluster": nxt,
                    "side": side,
                    "mean_deg": mean,
                    "spread_deg": spread,
                    "n_events": int(members.size),
                    "n_cycles_present": len(present),
                    "fraction_of_cycles": len(present) / n_complete if n_complete else np.nan,
                    "label": str(vals[np.argmax(counts)]),
                }
            )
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
    on_step: Callable[[], None] | None = None,
    **overrides: Any,
) -> EventsResult:
    """Detect, attribute, label and cluster the slap events of a recording.

    Parameters
    ----------
    rec : Recording
    ca : CrankAngle, optional
        Crank angle (:func:`slapsig.crank.angle.crank_angle`); anything with
        ``angle(t)`` and a ``cycles`` table works.  Without it, events get
        times only (no angle, cycle, valve labels or clusters).
    spec : EngineSpec, optional
        Engine: valve timing for labels and the microphone distance.
    band : (float, float)
        Band in Hz (overrides ``settings.band``).
    channels : sequence of str, optional
        Channels to use; default every accelerometer and microphone.
    settings : DetectSettings, optional
    on_step : callable, optional
        Called after each step of each channel (``settings.progress_steps``
        per channel), for a caller's progress bar; without it a bar of its
        own (:class:`StepBar`, "events") advances within each channel.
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
    bar = StepBar(len(chans) * st.progress_steps, "events") if on_step is None else None
    try:
        for c in chans:
            det = detect_channel(c, angle=angle, settings=st, on_step=on_step or bar)
            per[c.name] = det
            tables.append(det.table)
    finally:
        if bar is not None:
            bar.close()
    dets = (
        pd.concat([t for t in tables if not t.empty], ignore_index=True)
        if any(not t.empty for t in tables)
        else pd.concat(tables, ignore_index=True)
    )
    if dets.empty:
        dets = pd.DataFrame(columns=list(DETECTION_COLUMNS))
    delays = acoustic_delays(dets, default_s=mic_d / st.sound_speed)
    shift = dets["channel"].map(delays).fillna(0.0).astype(float)
    dets["aligned_time_s"] = dets["time_s"].astype(float) - shift
    dets["aligned_peak_s"] = dets["peak_time_s"].astype(float) - shift
    dets["event"] = coincidence(dets, window_s=st.coincidence_s)
    if (dets["role"] == "acceleration").any():
        # with accelerometers, an event is something the block did: groups
        # heard only by microphones (other sources in the cell, or a block
        # event's second acoustic path) stay detections, not events
        ev_ = dets["event"].to_numpy(dtype=np.int64)
        keep = np.unique(ev_[dets["role"].to_numpy() == "acceleration"])
        new = np.full(ev_.max(initial=-1) + 1, -1, dtype=np.int64)
        new[keep] = np.arange(keep.size)
        dets["event"] = np.where(ev_ >= 0, new[np.maximum(ev_, 0)], -1)
    valves = dict(spec.valves.as_dict()) if spec is not None and getattr(spec, "valves", None) is not None else {}
    complete = _complete_cycles(ca)
    ev_id = dets["event"].to_numpy(dtype=np.int64)
    sides = dets["sensor_side"].astype(str).to_numpy()
    is_acc = dets["role"].to_numpy() == "acceleration"
    excess = dets["excess_db"].to_numpy(dtype=np.float64)
    t_al = dets["aligned_time_s"].to_numpy(dtype=np.float64)
    names = dets["channel"].astype(str).to_numpy()
    order = np.argsort(ev_id, kind="stable")
    bounds = np.searchsorted(ev_id[order], np.arange(ev_id.max(initial=-1) + 2))
    ref, ev_side, how_, n_ch, chans = [], [], [], [], []
    for g in range(ev_id.max(initial=-1) + 1):
        idx = order[bounds[g] : bounds[g + 1]]
        i, sd, how = _attribute(sides[idx], is_acc[idx], excess[idx], t_al[idx], st)
        ref.append(idx[i])
        ev_side.append(sd)
        how_.append(how)
        n_ch.append(idx.size)
        chans.append(";".join(names[idx[np.argsort(t_al[idx], kind="stable")]]))
    r = dets.iloc[np.asarray(ref, dtype=np.int64)].reset_index(drop=True)
    events = (
        pd.DataFrame(
            {
                "cycle": r["cycle"],
                "time_s": r["time_s"].astype(float),
                "crank_deg": r["crank_deg"].astype(float),
                "channel": r["channel"],
                "side": ev_side,
                "peak_freq_hz": r["peak_freq_hz"].astype(float),
                "power_db": r["power_db"].astype(float),
                "snr_db": r["snr_db"].astype(float),
                "duration_ms": r["duration_ms"].astype(float),
                "event": np.arange(len(r)),
                "attribution": how_,
                "n_channels": n_ch,
                "channels": chans,
            }
        )
        if ref
        else pd.DataFrame()
    )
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
    return EventsResult(events, dets, clusters, per, st, len(complete), valves, {k: v for k, v in delays.items() if v})


def _complete_cycles(ca: Any) -> np.ndarray:
    if ca is None:
        return np.empty(0, dtype=np.int64)
    cyc = getattr(ca, "cycles", None)
    if cyc is not None and len(cyc) and "cycle" in cyc:
        return np.asarray(cyc["cycle"], dtype=np.int64)
    return np.empty(0, dtype=np.int64)
