"""WAV files (PCM int16/int24/int32, uint8, float32/64; any number of channels).

A WAV file carries no units or sensitivities.  Its samples are normalised
to digital full scale (unit ``"FS"``: integer codes divided by 2^(bits-1),
uint8 centred first, float data as stored), and channels are named by their
1-based number.  Calibration comes only from a channel map: ``full_scale``
(the volts that digital full scale stands for; 1 V when not given) and the
sensitivity turn FS into SI.  Without a map the channels are role ``other``
in FS, with a warning.

int16/int32/float files are memory-mapped (samples are read as they are
used); scipy reads 24-bit files into memory (left-justified int32).
"""

from __future__ import annotations

import os
import struct
import warnings
from dataclasses import dataclass

import numpy as np

from slapsig.errors import DataWarning, FileFormatError
from slapsig.io.raw import RawChannel, RawFile, check_file

__all__ = ["read_wav"]

#: What scipy's WAV reader raises on a corrupt or truncated file.
_SCIPY_ERRORS: tuple[type[BaseException], ...] = (
    ValueError,
    OSError,
    EOFError,
    struct.error,
    IndexError,
    KeyError,
    TypeError,
    OverflowError,
    MemoryError,
    UnboundLocalError,  # scipy 1.x returns a rate it never read when a file has data but no fmt chunk
)


@dataclass(frozen=True, eq=False)
class _Column:
    """One channel (column) of an (n, channels) sample array, read in slices."""

    array: np.ndarray
    column: int

    @property
    def n(self) -> int:
        return int(self.array.shape[0])

    def read(self, start: int, stop: int) -> np.ndarray:
        if self.array.ndim == 1:
            return np.asarray(self.array[start:stop])
        return np.ascontiguousarray(self.array[start:stop, self.column])


def read_wav(path: str | os.PathLike[str]) -> RawFile:
    """Read the channels of a WAV file, normalised to full scale.

    Raises
    ------
    FileFormatError
        Missing, empty, truncated or non-WAV files, unsupported sample formats.
    """
    from scipy.io import wavfile

    p = check_file(path)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", wavfile.WavFileWarning)
        try:
            try:
                fs, data = wavfile.read(p, mmap=True)
            except ValueError as e:
                if "not compatible" not in str(e):  # 24-bit: no memory map
                    raise
                fs, data = wavfile.read(p)
        except _SCIPY_ERRORS as e:
            raise FileFormatError(f"{p}: not a readable WAV file (scipy: {str(e).strip() or type(e).__name__})") from e
    for w in caught:  # scipy's own warnings (a chunk it does not know, a header it repairs) say the file is odd
        if issubclass(w.category, wavfile.WavFileWarning):
            warnings.warn(f"{p.name}: {w.message} (scipy)", DataWarning, stacklevel=3)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if data.size == 0 or data.shape[0] < 2:
        raise FileFormatError(f"{p}: the WAV file holds {data.shape[0] if data.ndim else 0} samples; nothing to read")
    kind, bits = data.dtype.kind, data.dtype.itemsize * 8
    if kind == "i":
        scale, offset, rng = 1.0 / 2.0 ** (bits - 1), 0.0, (-(2.0 ** (bits - 1)), 2.0 ** (bits - 1) - 1)
        note = f"int{bits} PCM normalised to full scale" + (" (24-bit data, left-justified)" if bits == 32 else "")
    elif kind == "u":
        half = 2.0 ** (bits - 1)
        scale, offset, rng = 1.0 / half, half, (0.0, 2.0**bits - 1)
        note = f"uint{bits} PCM centred and normalised to full scale"
    elif kind == "f":
        scale, offset, rng = 1.0, 0.0, (-1.0, 1.0)
        note = f"float{bits} samples (full scale 1.0)"
    else:
        raise FileFormatError(f"{p}: WAV sample type {data.dtype} is not supported; use PCM integer or float")
    n_ch = 1 if data.ndim == 1 else data.shape[1]
    chans = [
        RawChannel(
            source=str(k + 1),
            name=f"ch{k + 1}",
            unit="FS",
            fs=float(fs),
            t0=0.0,
            data=_Column(data, k),
            aliases=(f"ch{k + 1}",),
            daq_range=rng,
            note=note,
            stored_scale=scale,
            stored_offset=offset,
        )
        for k in range(n_ch)
    ]
    props = {"sample_format": str(data.dtype), "channels": n_ch, "sample_rate_hz": int(fs)}
    return RawFile(p, "wav", chans, props, {})
