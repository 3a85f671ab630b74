"""Automatic impact-hammer hit detection with double-hit and overload rejection.

A hit is a pulse of the force above a threshold (a multiple of the robust
noise level, or a fraction of the largest pulse, whichever is higher).
Pulses closer together than ``double_hit_s`` form one impact; an impact of
two or more pulses is a double hit.  Every hit gets a record (pre-trigger
plus a common record length); hits are rejected, with the reason kept, when
they are double hits, when the force or the response clips (flat top at the
channel's extreme or beyond a given range) within the record, or when the
record would run into the next hit or past the data.  Nothing is dropped
silently: rejected hits stay in :attr:`HitDetection.hits` with ``reason``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slapsig.errors import SignalError
from slapsig.io.quality import rails

__all__ = ["Hit", "HitDetection", "detect_hits", "clipped_runs"]


@dataclass(frozen=True)
class Hit:
    """One detected impact.

    Attributes
    ----------
    number : int
        Running number (1-based, over all records).
    record : int
        Which record (file) it is in, 0-based.
    start, peak, end : int
        First sample above the threshold, sample of the peak, last sample
        above it (of the first pulse of the impact).
    peak_force : float
        Force at the peak in N (signed).
    accepted : bool
    reason : str
        Why it was rejected; empty when accepted.
    record_start, record_stop : int
        Samples [record_start, record_stop) used for the FRF.
    fs : float
    """

    number: int
    record: int
    start: int
    peak: int
    end: int
    peak_force: float
    accepted: bool
    reason: str
    record_start: int
    record_stop: int
    fs: float

    @property
    def time_s(self) -> float:
        """Time of the threshold crossing from the start of its record, in s."""
        return self.start / self.fs

    @property
    def width_s(self) -> float:
        """Time above the threshold in s."""
        return (self.end - self.start + 1) / self.fs

    def as_dict(self) -> dict:
        """Plain data for tables and JSON (``reason`` empty when accepted)."""
        return {
            "hit": self.number,
            "record": self.record,
            "time_s": self.time_s,
            "peak_force_n": self.peak_force,
            "width_ms": self.width_s * 1e3,
            "accepted": self.accepted,
            "reason": self.reason,
        }


@dataclass(frozen=True, eq=False)
class HitDetection:
    """Result of :func:`detect_hits` for one record."""

    hits: tuple[Hit, ...]
    threshold: float
    baseline: float
    record_samples: int
    pretrigger_samples: int
    fs: float

    @property
    def accepted(self) -> tuple[Hit, ...]:
        return tuple(h for h in self.hits if h.accepted)

    @property
    def rejected(self) -> tuple[Hit, ...]:
        return tuple(h for h in self.hits if not h.accepted)

    def table(self):
        """The hits as a pandas DataFrame."""
        import pandas as pd

        return pd.DataFrame([h.as_dict() for h in self.hits])


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (inclusive) indices of runs of True."""
    d = np.diff(np.concatenate([[0], mask.view(np.int8), [0]]))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1


def clipped_runs(x: np.ndarray, *, level: float | None = None, min_run: int = 3, rel_tol: float = 1e-6) -> np.ndarray:
    """Boolean mask of samples that look clipped.

    With ``level`` (the range of the channel in its SI unit) every sample with
    |x| >= level is clipped.  Without it, runs of at least ``min_run``
    consecutive samples within ``rel_tol`` of the channel's maximum or
    minimum (a flat top at the rail) are, where that extreme lies away from
    zero (:func:`slapsig.io.quality.rails`, the rule of the recording
    quality check): a force that is exactly zero between hits (a zero-padded
    or triggered record) is not clipped at zero.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.size == 0:
        return np.zeros(0, dtype=bool)
    if level is not None:
        return np.abs(x) >= level * (1 - 1e-12)
    span = float(np.max(x) - np.min(x))
    if span == 0:
        return np.zeros(x.shape, dtype=bool)
    out = np.zeros(x.shape, dtype=bool)
    lo, hi = float(np.min(x)), float(np.max(x))
    low_rail, high_rail = rails(lo, hi)
    for extreme in [v for v, rail in ((hi, high_rail), (lo, low_rail)) if rail]:
        near = np.abs(x - extreme) <= rel_tol * span
        s, e = _runs(near)
        for a, b in zip(s, e, strict=True):
            if b - a + 1 >= min_run:
                out[a : b + 1] = True
    return out


def detect_hits(
    force: np.ndarray,
    fs: float,
    *,
    response: np.ndarray | None = None,
    threshold: float | None = None,
    rel_threshold: float = 0.05,
    noise_sigmas: float = 8.0,
    pretrigger_s: float | None = None,
    record_s: float | None = None,
    double_hit_s: float = 0.05,
    force_range: float | None = None,
    response_range: float | None = None,
    clip_run: int = 3,
    record: int = 0,
    first_number: int = 1,
) -> HitDetection:
    """Find impact-hammer hits in a force signal.

    Parameters
    ----------
    force : ndarray
        Force samples in N.
    fs : float
        Sample rate in Hz.
    response : ndarray, optional
        Response samples (same length), checked for overload too.
    threshold : float, optional
        Trigger level in N above the baseline; default
        max(noise_sigmas * robust noise std, rel_threshold * largest |force|).
    pretrigger_s : float, optional
        Samples kept before the trigger; default 2 % of the record, at least
        8 samples.
    record_s : float, optional
        Record length per hit in s (pre-trigger included).  Default: the
        shortest spacing between impacts (or to the end of the data),
        ignoring spacings below half the median, whose hits are rejected.
    double_hit_s : float
        Pulses closer than this belong to one impact (a double hit).
    force_range, response_range : float, optional
        Measuring ranges in SI units; without them overload is detected as a
        flat top of ``clip_run`` samples at the channel's extreme.
    record, first_number : int
        Record index and number of the first hit (for multi-file tests).
    """
    f = np.asarray(force, dtype=np.float64)
    if f.ndim != 1 or f.size < 16:
        raise SignalError(f"force signal must be 1-D with at least 16 samples; got shape {f.shape}")
    if response is not None:
        response = np.asarray(response, dtype=np.float64)
        if response.shape != f.shape:
            raise SignalError(f"force ({f.size} samples) and response ({response.size} samples) differ in length")
    if not np.all(np.isfinite(f)):
        raise SignalError("force signal contains NaN or inf samples")
    baseline = float(np.median(f))
    dev = f - baseline
    noise = 1.4826 * float(np.median(np.abs(dev)))
    peak = float(np.max(np.abs(dev)))
    if threshold is None:
        threshold = max(noise_sigmas * noise, rel_threshold * peak)
    if not threshold > 0:
        return HitDetection((), 0.0, baseline, 0, 0, fs)
    starts, ends = _runs(np.abs(dev) > threshold)
    if starts.size == 0:
        return HitDetection((), float(threshold), baseline, 0, 0, fs)
    groups = _impacts(starts, ends, int(round(double_hit_s * fs)))
    imp_start = np.array([starts[g[0]] for g in groups])
    L, pre = _record_layout(imp_start, f.size, fs, record_s, pretrigger_s)
    clips = (
        clipped_runs(f, level=force_range, min_run=clip_run),
        None if response is None else clipped_runs(response, level=response_range, min_run=clip_run),
    )
    hits = []
    for j, g in enumerate(groups):
        s0, e0 = int(starts[g[0]]), int(ends[g[0]])
        pk = s0 + int(np.argmax(np.abs(dev[s0 : e0 + 1])))
        r0, r1 = s0 - pre, s0 - pre + L
        reason = _rejection(j, g, starts, ends, dev, pk, imp_start, (L, pre, r0, r1), f.size, fs, clips)
        ok = reason == ""
        hits.append(
            Hit(
                number=first_number + j,
                record=record,
                start=s0,
                peak=pk,
                end=e0,
                peak_force=float(dev[pk]),
                accepted=ok,
                reason=reason,
                record_start=r0 if ok else -1,
                record_stop=r1 if ok else -1,
                fs=float(fs),
            )
        )
    return HitDetection(tuple(hits), float(threshold), baseline, L, pre, float(fs))


def _impacts(starts: np.ndarray, ends: np.ndarray, gap: int) -> list[list[int]]:
    """Pulses (indices into ``starts``/``ends``) grouped into impacts: a
    pulse starting within ``gap`` samples of the previous one's end joins it."""
    groups: list[list[int]] = [[0]]
    for i in range(1, starts.size):
        if starts[i] - ends[groups[-1][-1]] <= gap:
            groups[-1].append(i)
        else:
            groups.append([i])
    return groups


def _record_layout(imp_start: np.ndarray, n: int, fs: float, record_s, pretrigger_s) -> tuple[int, int]:
    """Record length and pre-trigger in samples (see :func:`detect_hits`)."""
    spacing = np.append(np.diff(imp_start), n - imp_start[-1]).astype(np.int64)
    if record_s is not None:
        L = int(round(record_s * fs))
    else:
        med = float(np.median(spacing))
        L = int(spacing[spacing >= 0.5 * med].min())
    if pretrigger_s is not None:
        pre = int(round(pretrigger_s * fs))
    else:
        # 2 % of the record, but no more than the data holds before the first
        # hit (DAQ files often start a few samples before the trigger)
        pre = max(8, L // 50)
        if 2 <= imp_start.min() < pre:
            pre = int(imp_start.min())
    if pre + 8 >= L:
        raise SignalError(f"record length {L / fs:g} s is too short for a pre-trigger of {pre} samples")
    return L, pre


def _rejection(j, g, starts, ends, dev, pk, imp_start, layout, n, fs, clips) -> str:
    """Why impact ``j`` (pulses ``g``) cannot be used, or "" when it can;
    ``layout``: record length, pre-trigger, record start and stop."""
    L, pre, r0, r1 = layout
    force_clip, resp_clip = clips
    s0 = int(starts[g[0]])
    if len(g) > 1:
        second = g[1]
        dt = (starts[second] - s0) / fs
        ratio = np.max(np.abs(dev[starts[second] : ends[second] + 1])) / abs(dev[pk])
        return (
            f"double hit: {len(g)} pulses, the second {dt * 1e3:.2f} ms after the first "
            f"at {ratio * 100:.0f} % of its peak"
        )
    if r0 < 0:
        return f"pre-trigger ({pre} samples) reaches before the start of the data"
    if r1 > n:
        return f"record of {L / fs:.4g} s runs past the end of the data ({(n - r0) / fs:.4g} s available)"
    if j + 1 < len(imp_start) and imp_start[j + 1] - pre < r1:
        return f"next hit {(imp_start[j + 1] - s0) / fs:.4g} s later falls inside the {L / fs:.4g} s record"
    if np.any(force_clip[r0:r1]):
        return f"force overload: {int(np.count_nonzero(force_clip[r0:r1]))} clipped samples"
    if resp_clip is not None and np.any(resp_clip[r0:r1]):
        return f"response overload: {int(np.count_nonzero(resp_clip[r0:r1]))} clipped samples"
    return ""
