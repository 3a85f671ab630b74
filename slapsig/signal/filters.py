"""Zero-phase Butterworth band-pass filters, on arrays, channels and recordings.

The default band 450-3500 Hz is the one of seed 004 section 7.  Filters are
second-order sections run forward and backward (:func:`scipy.signal.sosfiltfilt`),
so the applied response is real and equal to the squared magnitude of one
pass.

What the band edges mean
------------------------
``low`` and ``high`` are the -3 dB points of the *applied* (zero-phase,
squared) response.  A Butterworth design with its own edges at ``low``/``high``
would be -3 dB per pass and -6 dB after the two passes, so the design edges
are widened (:func:`design_bandpass`) until the applied response is exactly
-3 dB at ``low`` and ``high``.  With the bilinear transform and the band-pass
prototype frequency ``W(f)``, one pass has power gain ``|H(f)|^2 = 1 / (1 +
W(f)^(2 order))``; the applied amplitude gain is ``|H(f)|^2`` and the applied
power gain ``|H(f)|^4``, so the design puts ``W = (sqrt(2) - 1)^(1/(2 order))``
at both edges, where ``|H|^4 = 1/2``.  The
pass band is maximally flat (no ripple; at most 0 dB), and each skirt falls
at ``2 * order * 20`` dB per decade once well outside the band.

Long records
------------
The forward pass is causal and the backward pass anti-causal; both forget
their starting state at the rate at which the filter's impulse response
decays.  A record is therefore filtered in blocks, each with
:attr:`BandpassDesign.overlap` samples of real neighbouring data on both
sides, an overlap chosen so that every homogeneous (start-up) response has
decayed below 1e-13 of its size.  At the record's true ends the blocks reach
the ends and are padded exactly as the one-shot call pads them (odd
extension of ``padlen`` samples), so block-wise results equal
``sosfiltfilt`` on the whole record to about 1e-12 relative for the default
band.  A low edge a few Hz above 0 at tens of kHz puts poles so close to
the unit circle that float64 rounding of the one-shot filter itself reaches
~1e-10 of the output (reordering its sections changes it that much), and
block-wise results agree to that level.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.signal as sps

from slapsig.errors import SignalError
from slapsig.io.recording import Channel, Recording

__all__ = [
    "DEFAULT_BAND",
    "DEFAULT_BLOCK",
    "BandpassDesign",
    "design_bandpass",
    "check_band",
    "bandpass",
    "bandpass_channel",
    "bandpass_recording",
    "checked_reader",
]

#: Default pass band in Hz (seed 004 section 7).
DEFAULT_BAND: tuple[float, float] = (450.0, 3500.0)

#: Samples per block when channels are filtered block-wise (and for arrays
#: longer than 4 blocks when no block length is given).
DEFAULT_BLOCK: int = 1 << 20

# Start-up responses are followed until they are below this fraction of a
# unit state; states of a unit-amplitude signal are O(1), so block-wise
# results stay within ~1e-12 of the one-shot filter.
_DECAY_TOL = 1e-13


@dataclass(frozen=True)
class BandpassDesign:
    """A zero-phase Butterworth band-pass as designed for one sample rate.

    Attributes
    ----------
    fs : float
        Sample rate in Hz.
    low, high : float
        -3 dB edges of the applied zero-phase response in Hz.
    order : int
        Butterworth order of the low-pass prototype (``scipy.signal.butter``'s
        ``N``): each pass has ``2 * order`` poles.
    sos : ndarray, shape (order, 6)
        Second-order sections of one pass.
    design_low, design_high : float
        Edges handed to ``butter`` (its -3 dB points of one pass), widened so
        that the squared response is -3 dB at ``low`` and ``high``.
    padlen : int
        Odd-extension length ``sosfiltfilt`` uses by default for ``sos``.
    overlap : int
        Samples of context each block needs on both sides for block-wise
        results to equal the one-shot filter (see the module notes).
    """

    fs: float
    low: float
    high: float
    order: int
    sos: np.ndarray
    design_low: float
    design_high: float
    padlen: int
    overlap: int

    def response(self, freqs: np.ndarray | Sequence[float]) -> np.ndarray:
        """Applied (zero-phase) amplitude gain ``|H(f)|^2`` at ``freqs`` in Hz
        (real, in [0, 1]; ``20 log10`` of it is the applied gain in dB, -3.01
        dB at ``low`` and ``high``)."""
        f = np.asarray(freqs, dtype=np.float64)
        _, h = sps.sosfreqz(self.sos, worN=f.ravel(), fs=self.fs)
        return (np.abs(h) ** 2).reshape(f.shape)


def check_band(fs: float, low: float, high: float, *, what: str = "signal") -> None:
    """Raise :class:`SignalError` unless ``0 < low < high < fs / 2``.

    The message names the band, the rate and the lowest rate that would
    carry the band; ``what`` names the signal (e.g. ``"channel 'acc_ts'"``).
    """
    if not (np.isfinite(fs) and fs > 0):
        raise SignalError(f"{what}: sample rate {fs!r} Hz is not a positive number")
    if not (np.isfinite(low) and np.isfinite(high)) or low <= 0 or low >= high:
        raise SignalError(f"{what}: band {low:g}-{high:g} Hz is not a band; expected 0 < low < high (e.g. 450 3500)")
    if high >= fs / 2:
        raise SignalError(
            f"{what}: band {low:g}-{high:g} Hz needs a sample rate above {2 * high:g} Hz "
            f"(high edge below Nyquist), got {fs:g} Hz (Nyquist {fs / 2:g} Hz); "
            f"lower the high edge below {fs / 2:g} Hz or record faster"
        )


def design_bandpass(fs: float, low: float = 450.0, high: float = 3500.0, *, order: int = 4) -> BandpassDesign:
    """Design the zero-phase band-pass with -3 dB edges ``low``/``high``.

    Parameters
    ----------
    fs : float
        Sample rate in Hz.
    low, high : float
        -3 dB edges of the applied (forward-backward) response in Hz.
    order : int
        Butterworth prototype order (``butter``'s ``N``).

    Returns
    -------
    BandpassDesign

    Raises
    ------
    SignalError
        If the band is not ``0 < low < high < fs / 2`` or ``order < 1``.
    """
    check_band(fs, low, high)
    if int(order) != order or order < 1:
        raise SignalError(f"band-pass order {order!r} is not a positive integer (e.g. 4)")
    return _design(float(fs), float(low), float(high), int(order))


@functools.lru_cache(maxsize=64)
def _design(fs: float, low: float, high: float, order: int) -> BandpassDesign:
    # Bilinear prewarping: analogue edges of the digital edges.
    wl = 2 * fs * math.tan(math.pi * low / fs)
    wh = 2 * fs * math.tan(math.pi * high / fs)
    # Prototype frequency of the band-pass transform at the edges, where the
    # forward-backward response (1 / (1 + W^(2N)))^2 equals 1/2.
    w_edge = (math.sqrt(2.0) - 1.0) ** (1.0 / (2 * order))
    w0sq = wl * wh
    bw = (wh - wl) / w_edge
    w2 = bw / 2 + math.sqrt(bw * bw / 4 + w0sq)
    w1 = w0sq / w2
    f1 = fs / math.pi * math.atan(w1 / (2 * fs))
    f2 = fs / math.pi * math.atan(w2 / (2 * fs))
    sos = sps.butter(order, [f1, f2], btype="bandpass", fs=fs, output="sos")
    # sosfiltfilt's default pad length (scipy.signal.sosfiltfilt source).
    ntaps = 2 * len(sos) + 1 - min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    padlen = 3 * ntaps
    return BandpassDesign(fs, low, high, order, sos, f1, f2, padlen, _decay_length(sos, _DECAY_TOL))


def _decay_length(sos: np.ndarray, tol: float) -> int:
    """Samples after which every start-up (homogeneous) response of ``sos``
    from a unit state is below ``tol``."""
    nsec = len(sos)
    radius = max(float(np.max(np.abs(np.roots(sec[3:])))) for sec in sos)
    # A first guess from the slowest pole, then check the true responses
    # (cascaded sections decay like n^k r^n, slower than r^n alone).
    n = int(math.ceil(math.log(tol) / math.log(radius))) + 64
    while True:
        zi = np.zeros((nsec * 2, nsec, 2))
        zi[np.arange(nsec * 2), np.repeat(np.arange(nsec), 2), np.tile([0, 1], nsec)] = 1.0
        y = np.stack([sps.sosfilt(sos, np.zeros(2 * n), zi=z)[0] for z in zi])
        env = np.max(np.abs(y), axis=0)
        above = np.nonzero(env > tol)[0]
        last = int(above[-1]) + 1 if above.size else 0
        if last < n:
            return max(last, 1)
        n *= 2


def _filtfilt_blocks(
    design: BandpassDesign,
    read: Callable[[int, int], np.ndarray],
    n: int,
    block: int,
    out: np.ndarray,
) -> None:
    """Filter ``n`` samples, read as ``read(start, stop)`` along the last
    axis, into ``out`` block by block (see the module notes)."""
    ov = design.overlap
    for a in range(0, n, block):
        b = min(a + block, n)
        lo, hi = max(0, a - ov), min(n, b + ov)
        seg = np.asarray(read(lo, hi), dtype=np.float64)
        y = sps.sosfiltfilt(design.sos, seg, axis=-1)
        out[..., a:b] = y[..., a - lo : b - lo]


def _check_length(n: int, design: BandpassDesign, what: str) -> None:
    if n <= design.padlen:
        raise SignalError(
            f"{what}: {n} samples are too few for the order-{design.order} band-pass "
            f"{design.low:g}-{design.high:g} Hz; it needs more than {design.padlen}"
        )


def _check_block(block: int) -> int:
    if int(block) != block or block < 1:
        raise SignalError(f"block length {block!r} is not a positive integer")
    return int(block)


def checked_reader(channel: Channel) -> Callable[[int, int], np.ndarray]:
    """``read(start, stop)``: calibrated samples of ``channel``, refused with a
    :class:`SignalError` naming the channel and the range where a block holds
    NaN or inf (for block-wise processing that never loads the whole channel)."""

    def read(a: int, b: int) -> np.ndarray:
        seg = channel.read(a, b)
        if not np.all(np.isfinite(seg)):
            raise SignalError(
                f"channel {channel.name!r}: NaN or infinite samples in [{a}, {b}); "
                "read with nonfinite='interpolate' (short gaps) or crop them out"
            )
        return seg

    return read


def bandpass(
    x: np.ndarray | Sequence[float],
    fs: float,
    low: float = 450.0,
    high: float = 3500.0,
    *,
    order: int = 4,
    block: int | None = None,
    axis: int = -1,
) -> np.ndarray:
    """Zero-phase Butterworth band-pass of ``x``.

    Parameters
    ----------
    x : array_like
        Samples (any shape; filtered along ``axis``).
    fs : float
        Sample rate in Hz.
    low, high : float
        -3 dB edges of the applied zero-phase response in Hz (module notes).
    order : int
        Butterworth prototype order; each pass has ``2 * order`` poles and the
        applied response falls at ``40 * order`` dB per decade.
    block : int, optional
        Filter in blocks of this many samples (results equal the one-shot
        filter to ~1e-12 relative; module notes).  Default: one call up to ``4 *
        DEFAULT_BLOCK`` samples, blocks of ``DEFAULT_BLOCK`` beyond.
    axis : int
        Time axis.

    Returns
    -------
    ndarray
        Filtered samples, float64, same shape as ``x``.

    Raises
    ------
    SignalError
        If the band does not fit below Nyquist, the order is invalid, ``x``
        is shorter than the filter's padding or holds NaN/inf.
    """
    design = design_bandpass(fs, low, high, order=order)
    arr = np.moveaxis(np.asarray(x, dtype=np.float64), axis, -1)
    n = arr.shape[-1]
    _check_length(n, design, "signal")
    if not np.all(np.isfinite(arr)):
        raise SignalError(
            "signal: NaN or infinite samples cannot be filtered; "
            "read with nonfinite='interpolate' (short gaps) or crop them out"
        )
    block = _check_block(n if n <= 4 * DEFAULT_BLOCK else DEFAULT_BLOCK) if block is None else _check_block(block)
    if block >= n:
        y = sps.sosfiltfilt(design.sos, arr, axis=-1)
    else:
        y = np.empty(arr.shape, dtype=np.float64)
        _filtfilt_blocks(design, lambda a, b: arr[..., a:b], n, block, y)
    return np.moveaxis(y, -1, axis)


def bandpass_channel(
    channel: Channel,
    low: float = 450.0,
    high: float = 3500.0,
    *,
    order: int = 4,
    block: int = DEFAULT_BLOCK,
) -> Channel:
    """Band-pass one channel, reading it block by block.

    Samples are read with :meth:`Channel.read` in blocks of ``block`` plus
    the design's overlap on both sides, so only the output is held whole.
    Returns a new channel of the same name, role, side and unit with the
    filtered samples; the input channel is unchanged.

    Raises
    ------
    SignalError
        Naming the channel, if its sample rate cannot carry the band, it is
        too short, or it holds NaN/inf samples.
    """
    what = f"channel {channel.name!r}"
    check_band(channel.fs, low, high, what=what)
    design = design_bandpass(channel.fs, low, high, order=order)
    _check_length(channel.n, design, what)
    y = np.empty(channel.n, dtype=np.float64)
    _filtfilt_blocks(design, checked_reader(channel), channel.n, _check_block(block), y)
    return channel.replace(data=y)


def bandpass_recording(
    rec: Recording,
    low: float = 450.0,
    high: float = 3500.0,
    *,
    roles: Sequence[str] = ("acceleration", "sound_pressure"),
    order: int = 4,
    block: int = DEFAULT_BLOCK,
) -> Recording:
    """Band-pass every channel of ``rec`` whose role is in ``roles``.

    Other channels (pressure, encoder, ...) are kept as they are.  Returns a
    new recording with a history note; ``rec`` is unchanged.

    Raises
    ------
    SignalError
        Naming the channel whose sample rate cannot carry the band (checked
        for all channels before any is filtered), or when no channel has one
        of ``roles`` (nothing would be filtered).
    """
    chosen = [c for c in rec if c.role in set(roles)]
    if not chosen:
        have = ", ".join(f"{c.name} ({c.role})" for c in rec) or "none"
        raise SignalError(
            f"no channel with role {' or '.join(roles)} to band-pass; channels: {have}; "
            "give roles=... or assign roles in the channel map"
        )
    for c in chosen:
        check_band(c.fs, low, high, what=f"channel {c.name!r}")
    out = [bandpass_channel(c, low, high, order=order, block=block) for c in chosen]
    note = f"bandpass({low:g}-{high:g} Hz, order {order}, zero phase) of {', '.join(c.name for c in chosen)}"
    return rec.with_channels(out, note)
