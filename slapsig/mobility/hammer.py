"""Impact-hammer FRFs: detected hits -> force and exponential windows -> H1/H2/Hv.

:func:`hammer_frf` works on arrays (one record, or a list of records such as
one file per hit); :func:`measure_frf` on Recordings, checking the channels'
roles, rates and lengths first.  The result keeps the hits (accepted and
rejected, with reasons), the windows and the per-hit spectra (for the
bootstrap over hits).
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from slapsig.errors import ChannelError, ImpactTestWarning, SignalError
from slapsig.mobility.conversions import kind_for_response
from slapsig.mobility.frequency import Frequency
from slapsig.mobility.frf import ESTIMATORS, FRF, AverageSpectra, _as_records, estimate, welch_frf
from slapsig.mobility.hits import Hit, HitDetection, detect_hits
from slapsig.mobility.windows import exponential_decay_for_end_level, exponential_window, force_window

__all__ = ["ImpactTestWarning", "MeasuredFRF", "hammer_frf", "measure_frf", "check_channels"]

#: A response whose pre-trigger mean lies this far from zero (relative to the
#: record's peak, and beyond twice the pre-trigger's scatter) is not at rest.
NOT_AT_REST = 0.05


@dataclass(frozen=True, eq=False)
class MeasuredFRF:
    """An FRF estimated from measured force and response.

    Attributes
    ----------
    frf : FRF
    method : str
        ``"hits"`` (impact hammer) or ``"segments"`` (Welch over segments).
    detections : tuple of HitDetection
        One per record (empty for segments).
    fs : float
    record_samples, pretrigger_samples : int
        Record length per hit and samples before the trigger.
    force_window_stop : int
        End of the force window, in samples from the record start.
    decay_rate : float
        Exponential window decay sigma_w in 1/s (0: none).
    force_name, response_name : str
    notes : tuple of str
        What the estimate assumed and the data did not meet (also issued as
        :class:`ImpactTestWarning`).
    """

    frf: FRF
    method: str
    detections: tuple[HitDetection, ...] = ()
    fs: float = 0.0
    record_samples: int = 0
    pretrigger_samples: int = 0
    force_window_stop: int = 0
    decay_rate: float = 0.0
    force_name: str = "force"
    response_name: str = "response"
    notes: tuple[str, ...] = ()

    @property
    def hits(self) -> tuple[Hit, ...]:
        """Every detected hit of every record, in order; ``accepted`` and
        ``rejected`` split them as :class:`HitDetection` does per record."""
        return tuple(h for d in self.detections for h in d.hits)

    @property
    def accepted(self) -> tuple[Hit, ...]:
        return sum((d.accepted for d in self.detections), ())

    @property
    def rejected(self) -> tuple[Hit, ...]:
        return sum((d.rejected for d in self.detections), ())

    def hits_summary(self) -> dict:
        """Hits used and rejected (with reasons), for JSON."""

        def row(h: Hit) -> dict:
            d = h.as_dict()
            del d["accepted"]
            if h.accepted:
                del d["reason"]
            return d

        return {
            "used": [row(h) for h in self.accepted],
            "rejected": [row(h) for h in self.rejected],
            "record_s": self.record_samples / self.fs if self.fs else None,
            "pretrigger_s": self.pretrigger_samples / self.fs if self.fs else None,
            "force_window_s": self.force_window_stop / self.fs if self.fs else None,
            "exponential_decay_1_s": self.decay_rate,
            "threshold_n": [d.threshold for d in self.detections],
            "notes": list(self.notes),
        }


def hammer_frf(
    force,
    response,
    fs: float,
    *,
    kind: str,
    estimator: str = "H1",
    exp_decay: float | str | None = "auto",
    end_level: float = 0.01,
    force_window_s: float | None = None,
    nfft: int | None = None,
    record_s: float | None = None,
    pretrigger_s: float | None = None,
    response_offset: str = "none",
    **detect_kw,
) -> MeasuredFRF:
    """FRF averaged over detected hits.

    Parameters
    ----------
    force, response : ndarray or list of ndarray
        Force (N) and response (SI) samples: one record, or several (e.g.
        one file per hit) with the same sample rate.
    fs : float
        Sample rate in Hz.
    kind : str
        Kind of response/force: ``"accelerance"``, ``"mobility"`` or ``"receptance"``.
    estimator : {"H1", "H2", "Hv"}
    exp_decay : "auto", float or None
        Exponential window decay rate in 1/s applied to force and response
        from the trigger; ``"auto"`` applies one reaching ``end_level`` at the
        record end only when the response has not decayed by then (below
        ``end_level`` of its peak or to the pre-trigger's noise level); None
        or 0 for none.
    force_window_s : float, optional
        Length of the force window from the record start; default the
        pre-trigger plus twice the widest pulse.
    nfft : int, optional
        FFT length (zero padding); default the record length.
    response_offset : {"none", "channel", "pretrigger"}
        What is subtracted from the response as an offset: nothing (default:
        AC-coupled transducers have none, and a free structure's velocity
        after a hit is no offset), the channel's median (a DC offset of a
        structure at rest most of the time), or each record's pre-trigger
        mean (a free structure that keeps the velocity of earlier hits; this
        adds the noise of that mean, which matters at anti-resonances).
    record_s, pretrigger_s, **detect_kw
        Passed to :func:`~slapsig.mobility.hits.detect_hits`.

    Raises
    ------
    SignalError
        No hits found, or all of them rejected (the reasons are in the message).
    """
    if estimator not in ESTIMATORS:
        raise SignalError(f"unknown FRF estimator {estimator!r}; expected one of {', '.join(ESTIMATORS)}")
    if response_offset not in ("channel", "pretrigger", "none"):
        raise SignalError(f"response_offset {response_offset!r}: expected 'channel', 'pretrigger' or 'none'")
    frecs, xrecs = _paired_records(force, response)
    dets = _detections(frecs, xrecs, fs, record_s, pretrigger_s, detect_kw)
    used = [(h, frecs[h.record], xrecs[h.record]) for d in dets for h in d.accepted]
    if not used:
        raise SignalError(_no_hits_message(dets))
    L = dets[0].record_samples
    pre = dets[0].pretrigger_samples
    if response_offset == "pretrigger" and pre < 4:
        raise SignalError(f"response_offset='pretrigger' needs a pre-trigger of 4 or more samples; it has {pre}")
    if force_window_s is None:
        widest = max(h.end - h.start + 1 for h, _, _ in used)
        fw_stop = min(L, pre + 2 * widest + 2)
    else:
        fw_stop = min(L, max(pre + 1, int(round(force_window_s * fs))))
    segs_f, segs_x = _hit_records(used, xrecs, dets, L, pre, response_offset)
    notes = _not_at_rest(segs_x, pre, [h for h, _, _ in used]) if response_offset == "none" else []
    for note in notes:
        warnings.warn(note, ImpactTestWarning, stacklevel=2)
    decay = _decay_rate(exp_decay, segs_x, L, pre, fs, end_level)
    ewin = exponential_window(L, fs, decay_rate=decay, origin=pre)
    nfft = L if nfft is None else int(nfft)
    if nfft < L:
        raise SignalError(f"nfft {nfft} is shorter than the record ({L} samples)")
    F = np.fft.rfft(segs_f * (force_window(L, fw_stop) * ewin), n=nfft, axis=1)
    X = np.fft.rfft(segs_x * ewin, n=nfft, axis=1)
    h, coh = estimate(F, X, estimator=estimator)
    frf = FRF(
        Frequency.from_hz(np.fft.rfftfreq(nfft, 1.0 / fs)),
        h,
        kind,
        estimator=estimator,
        coherence=coh,
        n_averages=len(used),
        window_decay=decay,
        spectra=AverageSpectra(F, X),
        label=f"impact test, {len(used)} hits",
    )
    return MeasuredFRF(
        frf=frf,
        method="hits",
        detections=tuple(dets),
        fs=float(fs),
        record_samples=L,
        pretrigger_samples=pre,
        force_window_stop=fw_stop,
        decay_rate=decay,
        notes=tuple(notes),
    )


def _paired_records(force, response) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Force and response records, as many of each and of equal lengths."""
    frecs = _as_records(force, "force")
    xrecs = _as_records(response, "response")
    if len(frecs) != len(xrecs):
        raise SignalError(f"{len(frecs)} force records but {len(xrecs)} response records")
    for i, (a, b) in enumerate(zip(frecs, xrecs, strict=True)):
        if a.shape != b.shape:
            raise SignalError(f"record {i}: force has {a.size} samples, response {b.size}; they must match")
    return frecs, xrecs


def _detections(frecs, xrecs, fs: float, record_s, pretrigger_s, detect_kw: dict) -> list[HitDetection]:
    """Hits of every record with one record length and pre-trigger for all
    (where not given: the shortest of a first pass over the records), hits
    numbered through the records."""
    if record_s is None or pretrigger_s is None:
        first = [
            detect_hits(f, fs, response=x, record_s=record_s, pretrigger_s=pretrigger_s, **detect_kw)
            for f, x in zip(frecs, xrecs, strict=True)
        ]
        withhits = [d for d in first if d.hits]
        if not withhits:
            raise SignalError(_no_hits_message(first))
        if record_s is None:
            record_s = min(d.record_samples for d in withhits) / fs
        if pretrigger_s is None:
            pretrigger_s = min(d.pretrigger_samples for d in withhits) / fs
    dets = []
    number = 1
    for r, (f, x) in enumerate(zip(frecs, xrecs, strict=True)):
        d = detect_hits(
            f, fs, response=x, record_s=record_s, pretrigger_s=pretrigger_s, record=r, first_number=number, **detect_kw
        )
        number += len(d.hits)
        dets.append(d)
    return dets


def _hit_records(used, xrecs, dets, L: int, pre: int, response_offset: str) -> tuple[np.ndarray, np.ndarray]:
    """Force and response records of the accepted hits with their offsets
    removed: the force's is its pre-trigger mean; the response's see
    ``response_offset`` (the shift theorem and the conversions need records
    that start at rest)."""
    base_x = [float(np.median(x)) if response_offset == "channel" else 0.0 for x in xrecs]
    segs_f = np.empty((len(used), L))
    segs_x = np.empty((len(used), L))
    for i, (h, f, x) in enumerate(used):
        fr = f[h.record_start : h.record_stop]
        xr = x[h.record_start : h.record_stop]
        base_f = np.mean(fr[:pre]) if pre >= 4 else dets[h.record].baseline
        segs_f[i] = fr - base_f
        segs_x[i] = xr - (np.mean(xr[:pre]) if response_offset == "pretrigger" else base_x[h.record])
    return segs_f, segs_x


def _decay_rate(exp_decay, segs_x: np.ndarray, L: int, pre: int, fs: float, end_level: float) -> float:
    """Decay rate of the exponential window, 1/s (see :func:`hammer_frf`)."""
    if exp_decay == "auto":
        # has the response decayed by the end of the record, to end_level of
        # its peak or into the noise (the pre-trigger's level)?
        # (no mean removed: the constant velocity of a free structure is a
        # response that has not decayed)
        tail = max(1, L // 10)
        tail_rms = np.sqrt(np.mean(segs_x[:, -tail:] ** 2, axis=1))
        floor = end_level * np.max(np.abs(segs_x), axis=1)
        if pre >= 8:
            floor = np.maximum(floor, 1.5 * np.sqrt(np.mean(segs_x[:, :pre] ** 2, axis=1)))
        return exponential_decay_for_end_level((L - pre) / fs, end_level) if np.any(tail_rms > floor) else 0.0
    if exp_decay is None:
        return 0.0
    decay = float(exp_decay)
    if not (np.isfinite(decay) and decay >= 0):
        raise SignalError(f"exponential window decay {exp_decay!r} 1/s must be >= 0")
    return decay


def _not_at_rest(segs_x: np.ndarray, pre: int, hits: Sequence[Hit]) -> list[str]:
    """A note naming the hits whose response does not start at rest: its
    pre-trigger mean stands off zero by NOT_AT_REST of the record's peak."""
    if pre < 4:
        return []
    mean = np.mean(segs_x[:, :pre], axis=1)
    off = np.abs(mean) / np.max(np.abs(segs_x), axis=1)
    bad = (off > NOT_AT_REST) & (np.abs(mean) > 2 * np.std(segs_x[:, :pre], axis=1))
    if not np.any(bad):
        return []
    which = ", ".join(str(h.number) for h, b in zip(hits, bad, strict=True) if b)
    worst = np.max(off[bad]) * 100
    return [
        (
            f"the response is not at rest before hit(s) {which} (pre-trigger mean up to {worst:.0f} % "
            "of the record's peak): a free structure still moving from an earlier hit, or an offset; the FRF "
            "assumes records that start at rest: remove it with response_offset='pretrigger' "
            "(--response-offset pretrigger) or 'channel'"
        )
    ]


def _no_hits_message(dets: Sequence[HitDetection]) -> str:
    hits = [h for d in dets for h in d.hits]
    if not hits:
        thr = ", ".join(f"{d.threshold:.4g}" for d in dets)
        return (
            f"no hits found: the force never exceeds the trigger threshold ({thr} N above its baseline); "
            "check the force channel or give threshold="
        )
    reasons = "; ".join(f"hit {h.number}: {h.reason}" for h in hits[:5])
    more = f" (and {len(hits) - 5} more)" if len(hits) > 5 else ""
    return f"no usable hits: all {len(hits)} detected hits were rejected ({reasons}{more})"


def check_channels(rec, force: str, response: str):
    """The force and response channels of a Recording, checked for role, rate
    and length; returns (force_channel, response_channel, kind)."""
    fch = rec[force]
    xch = rec[response]
    src = rec.meta.source_file or "recording"
    if not (fch.role == "force" or (fch.role == "other" and fch.unit == "N")):
        raise ChannelError(
            f"{src}: channel {force!r} has role {fch.role!r}; the force channel must have role "
            "'force' (unit N): set role = \"force\" in the channel map"
        )
    if xch.role == "force":
        raise ChannelError(
            f"{src}: response channel {response!r} has role 'force'; the response must be an "
            "acceleration, velocity or displacement"
        )
    kind = kind_for_response(xch.role, xch.unit)
    if fch.fs != xch.fs:
        raise ChannelError(
            f"{src}: force {force!r} at {fch.fs:g} Hz and response {response!r} at {xch.fs:g} Hz "
            "differ in sample rate; record both at one rate"
        )
    if fch.n != xch.n or abs(fch.t0 - xch.t0) > 0.5 / fch.fs:
        raise ChannelError(
            f"{src}: force {force!r} ({fch.n} samples from t = {fch.t0:g} s) and response "
            f"{response!r} ({xch.n} samples from t = {xch.t0:g} s) differ in length or start; "
            "they must cover the same samples"
        )
    return fch, xch, kind


def measure_frf(recordings, *, force: str, response: str, method: str = "hits", **kw) -> MeasuredFRF:
    """FRF of ``response`` over ``force`` from one Recording or a list of them
    (e.g. one file per hit).

    ``method`` is ``"hits"`` (:func:`hammer_frf`) or ``"segments"``
    (:func:`~slapsig.mobility.frf.welch_frf`, keywords nperseg, noverlap,
    window, estimator); other keywords go to the estimator.
    """
    recs = [recordings] if not isinstance(recordings, (list, tuple)) else list(recordings)
    if not recs:
        raise SignalError("no recordings given")
    pairs = [check_channels(r, force, response) for r in recs]
    fss = [p[0].fs for p in pairs]
    kinds = {p[2] for p in pairs}
    fs = fss[0]
    if any(abs(x - fs) > 1e-9 * fs for x in fss) or len(kinds) > 1:
        raise ChannelError(
            f"the recordings differ in sample rate ({', '.join(f'{x:g}' for x in fss)} Hz) or "
            f"response kind ({', '.join(sorted(kinds))}); give records of one kind and rate"
        )
    kind = kinds.pop()
    fdata = [p[0].data for p in pairs]
    xdata = [p[1].data for p in pairs]
    for p, fd, xd in zip(pairs, fdata, xdata, strict=True):
        for ch, d in ((p[0], fd), (p[1], xd)):
            if not np.all(np.isfinite(d)):
                raise ChannelError(f"channel {ch.name!r} holds NaN or inf samples; repair or crop them first")
    if method == "hits":
        out = hammer_frf(fdata, xdata, fs, kind=kind, **kw)
    elif method == "segments":
        frf = welch_frf(fdata, xdata, fs, kind=kind, **kw)
        out = MeasuredFRF(frf=frf, method="segments", fs=fs, record_samples=int(kw.get("nperseg", 4096)))
    else:
        raise SignalError(f"method {method!r}: expected 'hits' or 'segments'")
    return dataclasses.replace(out, force_name=force, response_name=response)
