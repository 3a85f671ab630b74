"""Force and exponential windows for impact testing.

The force window keeps the force pulse (and the pre-trigger) and zeroes the
force channel's noise after it.  The exponential window
w(t) = exp(-sigma_w (t - t0)) makes a lightly damped response decay within
the record (no leakage); applied to force and response alike it turns the
measured FRF into H(s) at s = sigma_w + j omega exactly (shift theorem:
exp(-sigma t) (h * f)(t) = (exp(-sigma t) h) * (exp(-sigma t) f)), i.e. it
adds sigma_w / omega_n to every mode's apparent damping ratio.  The fit
evaluates its models at s = sigma_w + j omega, which removes the added
damping from the fitted damping; :func:`exponential_window_damping` gives
the added damping for reading peaks by eye.
"""

from __future__ import annotations

import numpy as np

from slapsig.errors import SignalError

__all__ = ["force_window", "exponential_window", "exponential_decay_for_end_level", "exponential_window_damping"]


def force_window(n: int, stop: int, *, start: int = 0, taper: int = 4) -> np.ndarray:
    """Window of ``n`` samples that is 1 on [start, stop) and 0 after a
    half-cosine taper of ``taper`` samples."""
    if not (0 <= start < stop <= n):
        raise SignalError(f"force window [{start}, {stop}) does not fit a record of {n} samples")
    w = np.zeros(n)
    w[start:stop] = 1.0
    t = min(taper, n - stop)
    if t > 0:
        w[stop : stop + t] = 0.5 * (1 + np.cos(np.pi * (np.arange(1, t + 1)) / (t + 1)))
    return w


def exponential_window(n: int, fs: float, *, decay_rate: float, origin: int = 0) -> np.ndarray:
    """exp(-decay_rate (t - t_origin)) over ``n`` samples (1 at ``origin``).

    Samples before the origin (the pre-trigger) get values above 1, so that
    the window is one exponential over the whole record, as the shift theorem
    needs.
    """
    if decay_rate < 0:
        raise SignalError(f"exponential window decay rate {decay_rate:g} 1/s must be >= 0")
    return np.exp(-decay_rate * (np.arange(n) - origin) / fs)


def exponential_decay_for_end_level(duration_s: float, end_level: float = 0.01) -> float:
    """Decay rate sigma_w (1/s) that brings the window to ``end_level`` after ``duration_s``."""
    if not (0 < end_level < 1) or duration_s <= 0:
        raise SignalError(f"end level {end_level:g} must be in (0, 1) and duration {duration_s:g} s positive")
    return float(np.log(1.0 / end_level) / duration_s)


def exponential_window_damping(decay_rate: float, *, freq_hz: float | np.ndarray) -> float | np.ndarray:
    """Damping ratio an exponential window adds to a mode at ``freq_hz``:
    sigma_w / omega_n (for light damping)."""
    return decay_rate / (2 * np.pi * np.asarray(freq_hz, dtype=np.float64))
