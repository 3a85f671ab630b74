"""Validated argument types for the commands' parsers.

Each is a callable for ``add_argument(type=...)``: it returns the value or
raises ``argparse.ArgumentTypeError`` with what is accepted, which the
parser prints as one ``error: ...`` line (exit 2).
"""

from __future__ import annotations

import argparse
import math

from slapsig.io.limits import SPEED_RPM

__all__ = ["rpm", "finite_float", "positive_float"]


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None


def finite_float(text: str) -> float:
    """A finite number."""
    v = _float(text)
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a finite number")
    return v


def positive_float(text: str) -> float:
    """A finite number > 0."""
    v = finite_float(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a positive number")
    return v


def rpm(text: str) -> float:
    """A crank speed in rpm within :data:`slapsig.io.limits.SPEED_RPM`."""
    v = _float(text)
    lo, hi = SPEED_RPM
    if not (math.isfinite(v) and lo <= v <= hi):
        raise argparse.ArgumentTypeError(f"{text!r} rpm: expected a crank speed between {lo:g} and {hi:g} rpm")
    return v
