"""Triggers: events picked on a characteristic function without a class.

Events that do not repeat at an angle (or records without a crank angle, or
with too few cycles for a class) are picked on each channel's AR prediction
error (:mod:`slapsig.events.cf`): its energy smoothed over ``smooth_s``, in
units of the noise (the prediction error is scaled to unit-variance noise),
must reach ``z`` at a maximum, and the energy arriving over ``lead_s`` must
exceed that of the ``trail_s`` before by ``rise`` (new energy, not the tail
of an earlier event).  The onset is the AIC minimum of the prediction error
over ``look_s`` before the maximum (:func:`slapsig.events.onset.refine_onsets`).

:func:`trigger_onset` is ObsPy's hysteresis trigger, for durations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage, signal

from slapsig.errors import SignalError
from slapsig.events.cf import lead_trail_ratio
from slapsig.events.onset import refine_onsets

__all__ = ["trigger_onset", "FreePicks", "free_picks"]


def trigger_onset(ratio: np.ndarray, on: float, off: float) -> np.ndarray:
    """Trigger windows with hysteresis, as ObsPy's ``trigger_onset``.

    A window opens at the first sample with ``ratio > on`` and closes at the
    first later sample with ``ratio < off``; ``off < on`` so that the window
    does not chatter.  Vectorised: the state at each sample is that of the
    last sample that was above ``on`` or below ``off``.

    Returns
    -------
    ndarray, shape (k, 2)
        ``[start, stop)`` index pairs (``stop`` is the first sample below
        ``off``, or ``len(ratio)``).
    """
    r = np.asarray(ratio, dtype=np.float64)
    if not off < on:
        raise SignalError(f"off threshold {off!r} must lie below the on threshold {on!r} (hysteresis)")
    state = np.zeros(r.size, dtype=np.int8)
    state[r > on] = 1
    state[r < off] = -1
    idx = np.where(state != 0, np.arange(r.size), -1)
    last = np.maximum.accumulate(idx)
    active = np.where(last >= 0, state[np.maximum(last, 0)] == 1, False)
    d = np.diff(active.astype(np.int8), prepend=np.int8(0), append=np.int8(0))
    return np.column_stack([np.flatnonzero(d == 1), np.flatnonzero(d == -1)])


@dataclass(frozen=True)
class FreePicks:
    """Events picked on one channel (module notes).

    Attributes
    ----------
    onset : ndarray of int
        Onset sample.
    peak : ndarray of int
        Sample of the energy maximum.
    z : ndarray
        Smoothed prediction-error energy at the maximum, in noise units.
    """

    onset: np.ndarray
    peak: np.ndarray
    z: np.ndarray

    def __len__(self) -> int:
        return int(self.peak.size)


def free_picks(
    e: np.ndarray,
    fs: float,
    *,
    z: float = 30.0,
    rise: float = 3.0,
    smooth_s: float = 0.1e-3,
    lead_s: float = 0.3e-3,
    trail_s: float = 1.5e-3,
    look_s: float = 0.6e-3,
    separation_s: float = 0.5e-3,
    edge: int = 0,
) -> FreePicks:
    """Pick events on a unit-noise prediction error ``e`` (module notes);
    maxima within ``edge`` samples of either end are left out."""
    e = np.asarray(e, dtype=np.float64)
    E = ndimage.gaussian_filter1d(e * e, max(smooth_s * fs, 0.5), mode="nearest")
    pk, _ = signal.find_peaks(E, height=z, distance=max(1, int(round(separation_s * fs))))
    pk = pk[(pk >= edge) & (pk < e.size - edge)]
    empty = np.empty(0, dtype=np.int64)
    if pk.size == 0:
        return FreePicks(empty, empty, np.empty(0))
    S = lead_trail_ratio(E, int(round(lead_s * fs)), int(round(trail_s * fs)), floor=1.0)
    look = int(round(look_s * fs))
    # the ratio is largest where the lead window first holds the event: just before the maximum
    s_max = np.array([S[max(0, p - look) : p + 1].max() for p in pk])
    pk = pk[s_max >= rise]
    if pk.size == 0:
        return FreePicks(empty, empty, np.empty(0))
    on = refine_onsets(e, pk - look, pk + int(round(0.05e-3 * fs)))
    return FreePicks(on.astype(np.int64), pk.astype(np.int64), E[pk])
