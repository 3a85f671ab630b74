"""NaN/inf samples: refuse them, or fill short gaps by linear interpolation."""

from __future__ import annotations

import numpy as np

from slapsig.errors import ChannelError
from slapsig.io import raw as _raw
from slapsig.io.raw import PatchedSource
from slapsig.io.recording import Channel

__all__ = ["handle_nonfinite", "NONFINITE_MODES"]

NONFINITE_MODES = ("raise", "interpolate", "keep")
_FLOAT_MAX = float(np.finfo(np.float64).max)


def _runs(idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Starts and (exclusive) ends of runs of consecutive indices."""
    if idx.size == 0:
        return idx, idx
    brk = np.flatnonzero(np.diff(idx) != 1)
    starts = np.concatenate(([idx[0]], idx[brk + 1]))
    ends = np.concatenate((idx[brk] + 1, [idx[-1] + 1]))
    return starts, ends


def handle_nonfinite(
    channel: Channel, mode: str = "raise", max_gap: int = 0, *, where: str = "", block: int | None = None
) -> Channel:
    """Check a channel for NaN/inf samples, block by block.

    Parameters
    ----------
    channel : Channel
    mode : {"raise", "interpolate", "keep"}
        ``raise``: any non-finite sample is an error; ``interpolate``: runs of
        at most ``max_gap`` samples between finite neighbours are filled
        linearly (longer runs, or runs at either end, are still an error);
        ``keep``: no check (e.g. to report them, :func:`slapsig.io.quality`).
    max_gap : int
        Longest run of non-finite samples that ``interpolate`` fills.
    where : str
        The file, for messages.
    block : int, optional
        Samples checked at a time (default :data:`slapsig.io.raw.BLOCK`): memory stays
        bounded for long channels.

    Returns
    -------
    Channel
        ``channel`` itself when nothing is wrong, else a new channel whose
        source yields the interpolated samples.

    Raises
    ------
    ChannelError
        Naming the channel, how many samples, and the time of the first.
    """
    if mode not in NONFINITE_MODES:
        raise ChannelError(f"nonfinite={mode!r}: expected one of {', '.join(NONFINITE_MODES)}")
    if isinstance(max_gap, bool) or not isinstance(max_gap, (int, np.integer)) or max_gap < 0:
        raise ChannelError(f"max_gap={max_gap!r}: expected a whole number of samples >= 0")
    if mode == "keep" or channel.n == 0:
        return channel
    src = channel.source
    cal = channel.info.calibration
    probe = np.asarray(src.read(channel.start, channel.start + 1))
    floating = np.issubdtype(probe.dtype, np.floating) or np.issubdtype(probe.dtype, np.complexfloating)
    if not floating:
        top = float(np.iinfo(probe.dtype).max) if probe.dtype.kind in "iu" else 1.0
        if abs(cal.scale) * (top + abs(cal.offset)) < _FLOAT_MAX:
            return channel  # integer codes cannot be NaN, nor overflow once calibrated
    block = _raw.BLOCK if block is None else block
    bad_parts = []
    for s in range(channel.start, int(channel.stop), block):  # type: ignore[arg-type]
        x = np.asarray(src.read(s, min(s + block, int(channel.stop))))  # type: ignore[arg-type]
        # non-finite as stored, or once calibrated (a stored 1e308 times a scale of 10)
        bad = np.flatnonzero(~np.isfinite(cal.apply(x)))
        if bad.size:
            bad_parts.append(bad + s)
    if not bad_parts:
        return channel
    idx = np.concatenate(bad_parts)
    name = f"channel {channel.name!r}" + (f" ({channel.info.source} in {where})" if where else "")

    def t_of(i: int) -> float:
        return channel.info.t0 + i / channel.fs

    if mode == "raise":
        raise ChannelError(
            f"{name}: {idx.size} non-finite sample{'s' if idx.size > 1 else ''} (NaN/inf, or beyond the float range "
            "once calibrated), the first at "
            f"t = {t_of(int(idx[0])):.6g} s (sample {int(idx[0]) - channel.start}); pass "
            'nonfinite="interpolate" with max_gap=<samples> to fill short gaps, or crop them away'
        )
    starts, ends = _runs(idx)
    lengths = ends - starts
    worst = int(np.argmax(lengths))
    if lengths[worst] > max_gap:
        raise ChannelError(
            f"{name}: a run of {int(lengths[worst])} non-finite samples at t = {t_of(int(starts[worst])):.6g} s "
            f"is longer than max_gap = {max_gap} ({idx.size} non-finite in all); raise max_gap or crop it away"
        )
    edge = (starts == channel.start) | (ends == channel.stop)
    if edge.any():
        k = int(np.flatnonzero(edge)[0])
        raise ChannelError(
            f"{name}: {int(lengths[k])} non-finite samples at the {'start' if starts[k] == channel.start else 'end'} "
            f"(t = {t_of(int(starts[k])):.6g} s) have no neighbour on one side to interpolate from; crop them away"
        )
    left = np.array([src.read(int(a) - 1, int(a))[0] for a in starts], dtype=np.float64)
    right = np.array([src.read(int(b), int(b) + 1)[0] for b in ends], dtype=np.float64)
    values = np.empty(idx.size, dtype=np.float64)
    pos = 0
    for a, b, lv, rv in zip(starts, ends, left, right, strict=True):
        m = int(b - a)
        frac = np.arange(1, m + 1) / (m + 1)
        values[pos : pos + m] = lv + (rv - lv) * frac
        pos += m
    patched = PatchedSource(src, idx, values)
    return Channel(channel.info, patched, channel.start, channel.stop)
