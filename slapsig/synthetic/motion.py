"""The crank angle of a synthetic recording: integrated from a speed profile.

The speed is a function of the crank angle (so that the fluctuation stays
locked to the cycle as it is on an engine):

    omega(theta) / omega_0 = 1 + c(theta)
                             + e_1 (1 + d_1(theta)) sin(theta + phi_1)
                             + e_f (1 + d_f(theta)) sin(theta / 2 + phi_f)

with the once-per-revolution fluctuation ``e_1``, the once-per-cycle
(firing) fluctuation ``e_f`` whose maximum lies 100 deg after firing TDC,
and cycle-to-cycle variations: ``c`` of the mean speed and ``d_1``, ``d_f``
of the fluctuation amplitudes, each an AR(1) series over cycles (coefficient
0.7) interpolated smoothly through the cycles' centres.  Time follows from
``t(theta) = int dtheta / omega`` (Simpson's rule on a 0.5 deg grid) and the
angle at the samples from a cubic spline through ``(t, theta)``; both are
smooth to far below 1e-6 deg.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy.integrate import cumulative_simpson
from scipy.interpolate import CubicSpline

from slapsig.synthetic.spec import EngineSignalSpec

__all__ = ["ShaftMotion", "shaft_motion"]

#: Step of the angle grid the time is integrated on, deg.
STEP_DEG = 0.5
#: Crank angle of the firing fluctuation's speed maximum after firing TDC (assumed: the
#: power stroke's gas torque peaks 10-20 deg after TDC, the speed some 90 deg later).
FIRING_PEAK_DEG = 100.0


@dataclass(frozen=True, eq=False)
class ShaftMotion:
    """Crank angle (deg, unwrapped, 0 = firing TDC) against time (s).

    Attributes
    ----------
    rpm : float
        Mean speed asked for.
    knot_t, knot_deg : ndarray
        Times and angles of the integration grid.
    """

    rpm: float
    knot_t: np.ndarray
    knot_deg: np.ndarray

    @functools.cached_property
    def _theta(self) -> CubicSpline:
        return CubicSpline(self.knot_t, self.knot_deg)

    @functools.cached_property
    def _time(self) -> CubicSpline:
        return CubicSpline(self.knot_deg, self.knot_t)

    def angle(self, t: np.ndarray | float) -> np.ndarray:
        """Crank angle at times ``t`` (inside the grid), deg."""
        return self._theta(np.asarray(t, dtype=np.float64))

    def time(self, deg: np.ndarray | float) -> np.ndarray:
        """Times at crank angles ``deg``, s."""
        return self._time(np.asarray(deg, dtype=np.float64))

    def speed_rpm(self, t: np.ndarray | float) -> np.ndarray:
        """Crank speed at times ``t``, rpm."""
        return self._theta(np.asarray(t, dtype=np.float64), 1) / 6.0


def _cycle_series(rng: np.random.Generator, n: int, sigma: float) -> np.ndarray:
    """A stationary AR(1) series (coefficient 0.7) of ``n`` values with standard deviation ``sigma``."""
    rho = 0.7
    e = rng.standard_normal(n) * sigma * np.sqrt(1.0 - rho**2)
    out = np.empty(n)
    out[0] = rng.standard_normal() * sigma
    for i in range(1, n):  # n = number of cycles: short
        out[i] = rho * out[i - 1] + e[i]
    return out


def shaft_motion(
    spec: EngineSignalSpec, rng: np.random.Generator, start_deg: float, t0: float, t1: float
) -> ShaftMotion:
    """The crank angle of ``spec`` from time ``t0`` (<= 0) to ``t1``, with ``start_deg`` at t = 0."""
    w0 = spec.rpm * 6.0  # deg/s
    slow = 1.0 - abs(spec.speed_fluctuation) - abs(spec.firing_fluctuation) - 4.0 * spec.cycle_variation
    reach = w0 / max(slow, 0.5) * 1.05  # the farthest the angle can move per second
    lo = start_deg - reach * (abs(t0) + 0.01)
    hi = start_deg + reach * (t1 + 0.01)
    n_back = int(np.ceil((start_deg - lo) / STEP_DEG))
    n_fwd = int(np.ceil((hi - start_deg) / STEP_DEG))
    deg = start_deg + STEP_DEG * np.arange(-n_back, n_fwd + 1)

    k0, k1 = int(np.floor(deg[0] / 720.0)) - 1, int(np.floor(deg[-1] / 720.0)) + 2
    centres = 720.0 * np.arange(k0, k1 + 1) + 360.0
    n_c = centres.size
    mean = CubicSpline(centres, _cycle_series(rng, n_c, spec.cycle_variation))(deg)
    d1 = CubicSpline(centres, _cycle_series(rng, n_c, spec.fluctuation_variation))(deg)
    df = CubicSpline(centres, _cycle_series(rng, n_c, spec.fluctuation_variation))(deg)
    phi1 = rng.uniform(0.0, 2.0 * np.pi)
    phif = np.pi / 2.0 - np.radians(FIRING_PEAK_DEG) / 2.0
    rad = np.radians(deg)
    ratio = (
        1.0
        + mean
        + spec.speed_fluctuation * (1.0 + d1) * np.sin(rad + phi1)
        + spec.firing_fluctuation * (1.0 + df) * np.sin(rad / 2.0 + phif)
    )
    t = cumulative_simpson(1.0 / (w0 * ratio), dx=STEP_DEG, initial=0.0)
    t = t - t[n_back]  # start_deg at t = 0 (a grid point)
    return ShaftMotion(float(spec.rpm), t, deg)
