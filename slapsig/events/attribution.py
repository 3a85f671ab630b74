"""Which side struck: TS/ATS attribution of an event seen by several
sensors, and the grouping of one event's detections across channels.

The accelerometers decide first: the struck side's is the louder (the
event's in-band peak on each, in m/s^2) when the two differ by
``power_margin_db`` or more; else the earlier (its class onset in each
channel's cycle average, or its own onset) when they differ by
``arrival_margin_s`` or more; else the microphones, each moved back by its
acoustic delay (:func:`acoustic_delay`), by the same level rule; else no
side (``attribution = "ambiguous"``: a valve seating on the head, heard alike
on both sides).  Seed 004 section 6: the microphones stand 1 m from the
block, so they hear an event a path length later and weaker, mixed with the
other side's radiation.

:func:`coincidence` groups detections of different channels within
``window_s`` (ObsPy's ``coincidence_trigger`` without weights): strongest
first, each other channel's nearest free detection.
"""

from __future__ import annotations

import numpy as np

__all__ = ["acoustic_delay", "attribute", "coincidence"]


def acoustic_delay(mic_env: np.ndarray, acc_env: np.ndarray, grid_step_s: float, max_s: float = 8e-3) -> float:
    """Delay of a microphone behind the accelerometers: the lag in
    ``[0, max_s]`` that maximises the circular correlation of their cycle
    averages' envelopes (both on one angle grid of step ``grid_step_s``)."""
    a = np.asarray(mic_env, dtype=np.float64) - np.mean(mic_env)
    b = np.asarray(acc_env, dtype=np.float64) - np.mean(acc_env)
    c = np.fft.irfft(np.fft.rfft(a) * np.conj(np.fft.rfft(b)), a.size)
    m = max(1, int(round(max_s / grid_step_s)))
    k = int(np.argmax(c[: m + 1]))
    return float(k * grid_step_s)


def attribute(
    ratio_db: np.ndarray,
    arrival_s: np.ndarray,
    mic_ratio_db: np.ndarray,
    *,
    power_margin_db: float = 3.0,
    arrival_margin_s: float = 5e-5,
) -> tuple[np.ndarray, np.ndarray]:
    """Side and how it was decided, per event (module notes).

    Parameters
    ----------
    ratio_db : ndarray
        TS over ATS accelerometer level, dB (NaN: not both seen).
    arrival_s : ndarray
        TS minus ATS arrival, s (NaN: unknown).
    mic_ratio_db : ndarray
        TS over ATS microphone level, dB (NaN: no microphones).

    Returns
    -------
    side : ndarray of str
        ``TS``, ``ATS`` or ``""``.
    how : ndarray of str
        ``power``, ``arrival``, ``microphones`` or ``ambiguous``.
    """
    r = np.asarray(ratio_db, dtype=np.float64)
    dt = np.asarray(arrival_s, dtype=np.float64)
    mr = np.asarray(mic_ratio_db, dtype=np.float64)
    side = np.full(r.shape, "", dtype=object)
    how = np.full(r.shape, "ambiguous", dtype=object)
    by_power = np.abs(r) >= power_margin_db
    by_time = ~by_power & (np.abs(dt) >= arrival_margin_s)
    by_mic = ~by_power & ~by_time & (np.abs(mr) >= power_margin_db)
    side[by_power] = np.where(r[by_power] > 0, "TS", "ATS")
    how[by_power] = "power"
    side[by_time] = np.where(dt[by_time] < 0, "TS", "ATS")
    how[by_time] = "arrival"
    side[by_mic] = np.where(mr[by_mic] > 0, "TS", "ATS")
    how[by_mic] = "microphones"
    return side, how


def coincidence(times: np.ndarray, channels: np.ndarray, strength: np.ndarray, *, window_s: float) -> np.ndarray:
    """Group detections (``times`` in s on ``channels``) that see one event
    (module notes).  Returns the group of each, numbered in time order of
    the groups' strongest members."""
    t = np.asarray(times, dtype=np.float64)
    ch = np.asarray(channels).astype(str)
    n = t.size
    group = np.full(n, -1, dtype=np.int64)
    if n == 0:
        return group
    per = {c: np.flatnonzero(ch == c) for c in np.unique(ch)}
    per = {c: idx[np.argsort(t[idx], kind="stable")] for c, idx in per.items()}
    lead = []
    for i in np.argsort(-np.asarray(strength, dtype=np.float64), kind="stable"):
        if group[i] >= 0:
            continue
        g = len(lead)
        group[i] = g
        for c, idx in per.items():
            if c == ch[i]:
                continue
            lo = np.searchsorted(t[idx], t[i] - window_s, side="left")
            hi = np.searchsorted(t[idx], t[i] + window_s, side="right")
            cand = idx[lo:hi]
            free = cand[group[cand] < 0]
            if free.size:
                group[free[np.argmin(np.abs(t[free] - t[i]))]] = g
        lead.append(t[i])
    order = np.argsort(np.argsort(np.asarray(lead), kind="stable"))
    return order[group]
