"""Frequencies that carry their unit, so that Hz and rad/s cannot be mixed up.

Every mobility function that takes frequencies takes a :class:`Frequency`
(built with :meth:`Frequency.from_hz` or :meth:`Frequency.from_rad_s`) or a
keyword whose name states the unit (``freq_hz=``, ``band_hz=``); a bare array
is refused rather than guessed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from slapsig.errors import SignalError

__all__ = ["Frequency", "as_frequency"]

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True, eq=False)
class Frequency:
    """A 1-D set of frequencies, stored in Hz, readable in Hz or rad/s.

    Build with :meth:`from_hz` or :meth:`from_rad_s`; the constructor takes
    Hz (``Frequency(hz=...)``) so that the unit is always named.
    """

    hz: np.ndarray

    def __post_init__(self) -> None:
        arr = np.array(self.hz, dtype=np.float64, ndmin=1)
        if arr.ndim != 1:
            raise SignalError(f"frequencies must be 1-D, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise SignalError("frequencies contain NaN or inf; give finite values in Hz")
        arr.setflags(write=False)
        object.__setattr__(self, "hz", arr)

    @classmethod
    def from_hz(cls, values: float | Sequence[float] | np.ndarray) -> Frequency:
        """Frequencies given in Hz (cycles per second)."""
        return cls(hz=np.asarray(values, dtype=np.float64))

    @classmethod
    def from_rad_s(cls, values: float | Sequence[float] | np.ndarray) -> Frequency:
        """Frequencies given as angular frequencies in rad/s."""
        return cls(hz=np.asarray(values, dtype=np.float64) / TWO_PI)

    @property
    def rad_s(self) -> np.ndarray:
        """Angular frequencies omega = 2 pi f in rad/s (a new array)."""
        return self.hz * TWO_PI

    def __len__(self) -> int:
        return int(self.hz.shape[0])

    def __getitem__(self, index: Any) -> Frequency:
        return Frequency(hz=np.atleast_1d(self.hz[index]))

    def __repr__(self) -> str:
        if len(self) == 0:
            return "Frequency(empty)"
        return f"Frequency({len(self)} values, {self.hz[0]:g}..{self.hz[-1]:g} Hz)"


def as_frequency(freq: Frequency | None = None, *, freq_hz: Any = None, name: str = "freq") -> Frequency:
    """Return a :class:`Frequency` from either a Frequency or ``freq_hz=``.

    Raises
    ------
    SignalError
        For a bare array (its unit would be a guess) or when neither is given.
    """
    if freq is not None and freq_hz is not None:
        raise SignalError(f"give {name} as a Frequency or as freq_hz=, not both")
    if freq_hz is not None:
        return Frequency.from_hz(freq_hz)
    if isinstance(freq, Frequency):
        return freq
    if freq is None:
        raise SignalError(f"no frequencies given: pass {name}=Frequency.from_hz(...) or freq_hz=...")
    raise SignalError(
        f"{name} must be a Frequency (Frequency.from_hz(...) or Frequency.from_rad_s(...)), "
        f"not {type(freq).__name__}: a bare array does not say whether it is in Hz or rad/s"
    )
