"""Receptance, mobility and accelerance: conversion in the frequency domain.

Displacement, velocity and acceleration over force differ by powers of the
Laplace variable s: receptance R = X/F, mobility Y = V/F = s R, accelerance
A = s^2 R.  On a measured FRF s = sigma_w + j omega, where sigma_w is the decay
rate of an exponential window applied to force and response (0 without one):
the windowed estimate equals the FRF at s = sigma_w + j omega (the shift
theorem), so converting with j omega alone would be wrong there.

Converting in the frequency domain avoids integrating acceleration in time,
which amplifies low-frequency noise and drift (../shared/BENCHMARKS.md:
1.4 % against 5.5 % spread at the anti-resonance).
"""

from __future__ import annotations

import numpy as np

from slapsig.errors import ChannelError, SignalError

__all__ = ["KINDS", "UNITS", "convert", "kind_for_response"]

#: Power of s that turns a receptance into the kind.
KINDS: dict[str, int] = {"receptance": 0, "mobility": 1, "accelerance": 2}

#: SI unit of each kind.
UNITS: dict[str, str] = {"receptance": "m/N", "mobility": "m/(N s)", "accelerance": "(m/s^2)/N"}


def _check_kind(kind: str) -> int:
    try:
        return KINDS[kind]
    except KeyError:
        raise SignalError(f"unknown FRF kind {kind!r}; expected one of {', '.join(KINDS)}") from None


def convert(values: np.ndarray, *, s: np.ndarray, from_kind: str, to_kind: str) -> np.ndarray:
    """Convert FRF values between receptance, mobility and accelerance.

    Parameters
    ----------
    values : complex ndarray
        FRF values of kind ``from_kind``.
    s : complex ndarray
        Laplace variable at each value, ``sigma_w + 1j * omega`` (rad/s).
    from_kind, to_kind : str
        ``"receptance"``, ``"mobility"`` or ``"accelerance"``.

    Returns
    -------
    complex ndarray
        A new array; entries where s = 0 and a division is needed are NaN.
    """
    p = _check_kind(to_kind) - _check_kind(from_kind)
    h = np.asarray(values, dtype=np.complex128)
    s = np.asarray(s, dtype=np.complex128)
    if h.shape != s.shape:
        raise SignalError(f"FRF values {h.shape} and Laplace variable {s.shape} differ in shape")
    if p == 0:
        return h.copy()
    with np.errstate(divide="ignore", invalid="ignore"):
        out = h * s**p
    out[~np.isfinite(out)] = np.nan
    return out


def kind_for_response(role: str, unit: str = "") -> str:
    """FRF kind for a response channel of ``role`` (and SI ``unit``).

    Raises
    ------
    ChannelError
        When the channel is not a motion (acceleration, velocity or
        displacement in m).
    """
    if role == "acceleration":
        return "accelerance"
    if role == "velocity":
        return "mobility"
    if unit.replace(" ", "") == "m":
        return "receptance"
    raise ChannelError(
        f"response role {role!r} (unit {unit!r}) is not a motion; expected a channel of role "
        "acceleration or velocity, or a displacement in m"
    )
