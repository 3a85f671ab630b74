"""Per-channel data quality: range, non-finite and clipped samples.

Clipping is not an error (a clipped slap still has its timing); it is
flagged.  A sample counts as clipped when it belongs to a run of at least
:data:`MIN_RUN` consecutive samples

- at or beyond the acquisition's input range, when the file (a TDMS range
  property, a WAV's integer codes) or the channel map (``input_range``)
  states it; or
- at the record's exact minimum or maximum, when that extreme lies away
  from zero (at least half the largest magnitude of the record) and the
  channel is not stepped.  So a hammer force that is exactly zero between
  hits (a zero-padded or triggered record) is not clipped at zero, and a
  stepped channel (a value table, a set point, a digital line: at most
  :data:`STEPPED_LEVELS` distinct values, or most samples between the
  extremes equal to their predecessor) is not clipped at its highest step.

Encoder and index channels are square waves that sit at their rails by
design, and a constant channel has no range to clip against: both report no
clipping.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slapsig.io import raw as _raw
from slapsig.io.recording import Channel

__all__ = ["ChannelQuality", "quality", "rails", "MIN_RUN", "STEPPED_LEVELS", "STEPPED_FRACTION", "AWAY_FROM_ZERO"]

MIN_RUN = 3


@dataclass(frozen=True)
class ChannelQuality:
    """Quality summary of one channel (SI units of the channel).

    Attributes
    ----------
    min, max : float
        Extremes of the finite samples (NaN when there are none).
    n_nan : int
        Non-finite samples (NaN or +/-inf).
    n_clipped : int
        Samples in clipped runs.
    clipped_fraction : float
        ``n_clipped / n``.
    n : int
        Samples in the channel.
    daq_range : tuple of float or None
        The acquisition range in SI units, when known.
    """

    min: float
    max: float
    n_nan: int
    n_clipped: int
    clipped_fraction: float
    n: int = 0
    daq_range: tuple[float, float] | None = None


class _RunCounter:
    """Counts samples in runs of >= MIN_RUN True values across blocks."""

    def __init__(self) -> None:
        self.open = 0
        self.total = 0

    def feed(self, mask: np.ndarray) -> None:
        if mask.size == 0:
            return
        m = np.concatenate(([False], mask, [False]))
        d = np.diff(m.astype(np.int8))
        starts = np.flatnonzero(d == 1)
        ends = np.flatnonzero(d == -1)
        lengths = ends - starts
        if self.open:
            if starts.size and starts[0] == 0:
                lengths[0] += self.open
            else:
                self._close(self.open)
        self.open = 0
        if lengths.size and ends[-1] == mask.size:
            self.open = int(lengths[-1])
            lengths = lengths[:-1]
        self.total += int(lengths[lengths >= MIN_RUN].sum())

    def _close(self, length: int) -> None:
        if length >= MIN_RUN:
            self.total += length

    def finish(self) -> int:
        self._close(self.open)
        self.open = 0
        return self.total


def _si_range(channel: Channel) -> tuple[float, float] | None:
    rng = getattr(channel.source, "daq_range", None)
    if rng is None:
        return None
    cal = channel.info.calibration
    a, b = ((float(v) - cal.offset) * cal.scale for v in rng)
    return (min(a, b), max(a, b))


#: A channel is stepped (piecewise constant: a value table, a set point, a
#: digital line) when it takes at most this many distinct values ...
STEPPED_LEVELS = 16
#: ... or when more than this fraction of its samples between the extremes
#: equal their predecessor; its extremes are then steps, not rails.
STEPPED_FRACTION = 0.5
#: An extreme counts as a rail only when its magnitude is at least this
#: fraction of the record's largest magnitude (it lies away from zero).
AWAY_FROM_ZERO = 0.5


def rails(lo: float, hi: float) -> tuple[bool, bool]:
    """Whether a plateau at the record's minimum / maximum lies away from zero (module notes)."""
    big = max(abs(lo), abs(hi))
    return (lo != 0 and abs(lo) >= AWAY_FROM_ZERO * big), (hi != 0 and abs(hi) >= AWAY_FROM_ZERO * big)


def quality(channel: Channel, *, block: int | None = None) -> ChannelQuality:
    """Range, non-finite and clipped samples of a channel, computed block-wise.

    Parameters
    ----------
    channel : Channel
    block : int, optional
        Samples read at a time (default :data:`slapsig.io.raw.BLOCK`; memory stays bounded
        for long channels).

    Returns
    -------
    ChannelQuality
    """
    block = _raw.BLOCK if block is None else block
    n = channel.n
    lo, hi = np.inf, -np.inf
    n_bad = 0
    levels: set[float] = set()
    for _, x in channel.iter_blocks(block):
        fin = np.isfinite(x)
        nf = int(fin.sum())
        n_bad += x.size - nf
        if nf:
            xf = x if nf == x.size else x[fin]
            lo = min(lo, float(xf.min()))
            hi = max(hi, float(xf.max()))
            if len(levels) <= STEPPED_LEVELS:
                levels.update(np.unique(xf[:1024]).tolist())  # most channels show many levels at once
                if len(levels) <= STEPPED_LEVELS:
                    levels.update(np.unique(xf).tolist())
    rng = _si_range(channel)
    if not np.isfinite(lo):
        return ChannelQuality(float("nan"), float("nan"), n_bad, 0, 0.0, n, rng)
    if channel.role in ("encoder", "encoder_index") or (lo == hi and rng is None):
        return ChannelQuality(lo, hi, n_bad, 0, 0.0, n, rng)
    low_rail, high_rail = rails(lo, hi)
    # runs at the extremes or the range (rails), and at the range alone (for a stepped channel)
    top, bottom, top_rng, bottom_rng = _RunCounter(), _RunCounter(), _RunCounter(), _RunCounter()
    inner = inner_repeats = 0
    last = np.nan
    for _, x in channel.iter_blocks(block):
        in_hi = x >= rng[1] if rng is not None else np.zeros(x.shape, dtype=bool)
        in_lo = x <= rng[0] if rng is not None else np.zeros(x.shape, dtype=bool)
        top_rng.feed(in_hi)
        bottom_rng.feed(in_lo)
        top.feed(in_hi | (x == hi) if high_rail else in_hi)
        bottom.feed(in_lo | (x == lo) if low_rail else in_lo)
        between = (x > lo) & (x < hi)
        prev = np.concatenate(([last], x[:-1]))
        inner += int(np.count_nonzero(between))
        inner_repeats += int(np.count_nonzero(between & (x == prev)))
        last = x[-1] if x.size else last
    stepped = len(levels) <= STEPPED_LEVELS or inner_repeats > STEPPED_FRACTION * inner
    if stepped:
        top, bottom = top_rng, bottom_rng
    n_clip = top.finish() + (bottom.finish() if lo != hi else 0)
    return ChannelQuality(lo, hi, n_bad, n_clip, n_clip / n if n else 0.0, n, rng)
