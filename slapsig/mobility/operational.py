"""Operational mobility: block velocity of a running engine over the model's
side force, at engine orders only.

A running engine gives no measured input force; the side (thrust) force is
the model's prediction.  The block velocity is order-tracked (resampled onto
a uniform crank-angle grid over complete cycles) and its Fourier coefficient
at each engine order (multiples of 1/2 for a four-stroke cycle of 720 deg)
is divided by the side force's coefficient at the same order.  The result
exists at the order frequencies only and is no FRF between them; it is
labelled as such everywhere.  Orders at which the side force carries almost
nothing are flagged unreliable.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from slapsig.errors import SignalError
from slapsig.mobility.frequency import Frequency
from slapsig.mobility.frf import FRF

__all__ = ["OperationalMobility", "operational_mobility", "order_coefficients", "LABEL"]

LABEL = "operational mobility: block velocity / model side force, at engine orders only"


@dataclass(frozen=True, eq=False)
class OperationalMobility:
    """Order-wise operational mobility.

    Attributes
    ----------
    orders : ndarray
        Engine orders (multiples of 0.5).
    freq : Frequency
        order * mean speed.
    velocity, force : complex ndarray
        Cycle-mean single-sided amplitudes of block velocity (m/s) and side
        force (N) at each order; phase relative to firing TDC.
    mobility : complex ndarray
        velocity / force in m/(N s).
    random_error : ndarray
        Standard error of the velocity amplitude over cycles, relative.
    reliable : ndarray of bool
        False where |force| < force_floor * max |force|.
    n_cycles : int
    speed_rpm : float
    label : str
    """

    orders: np.ndarray
    freq: Frequency
    velocity: np.ndarray
    force: np.ndarray
    mobility: np.ndarray
    random_error: np.ndarray
    reliable: np.ndarray
    n_cycles: int
    speed_rpm: float
    label: str = LABEL

    def to_frf(self, *, reliable_only: bool = True) -> FRF:
        """The order points as an FRF (kind mobility, estimator "operational")."""
        keep = self.reliable if reliable_only else np.ones(self.orders.shape, dtype=bool)
        return FRF(
            self.freq[keep],
            self.mobility[keep],
            "mobility",
            estimator="operational",
            n_averages=self.n_cycles,
            label=self.label,
        )

    def table(self):
        import pandas as pd

        return pd.DataFrame(
            {
                "order": self.orders,
                "freq_hz": self.freq.hz,
                "velocity_abs_m_s": np.abs(self.velocity),
                "force_abs_n": np.abs(self.force),
                "mobility_re": self.mobility.real,
                "mobility_im": self.mobility.imag,
                "mobility_abs": np.abs(self.mobility),
                "random_error": self.random_error,
                "reliable": self.reliable,
            }
        )


def order_coefficients(values: np.ndarray, n_per_cycle: int, harmonics: np.ndarray) -> np.ndarray:
    """Single-sided complex amplitudes of cycle harmonics, per cycle.

    ``values`` holds whole cycles on a uniform angle grid (n_cycles *
    n_per_cycle samples); harmonic h of the 720 deg cycle is engine order h/2.
    Returns shape (n_cycles, len(harmonics)).
    """
    v = np.asarray(values, dtype=np.float64).reshape(-1, n_per_cycle)
    spec = np.fft.rfft(v, axis=1) * (2.0 / n_per_cycle)
    return spec[:, harmonics]


def _harmonics(orders, max_order: float, n_per_cycle: int) -> np.ndarray:
    """Harmonics of the 720 deg cycle (engine order h/2) of the orders asked for."""
    if orders is None:
        harm = np.arange(1, int(round(2 * max_order)) + 1)
    else:
        o = np.asarray(orders, dtype=np.float64)
        harm = np.round(2 * o).astype(int)
        if np.any(np.abs(2 * o - harm) > 1e-9) or np.any(harm < 1):
            raise SignalError("engine orders must be positive multiples of 0.5 for a four-stroke cycle")
    if n_per_cycle % 2 or harm.max() >= n_per_cycle // 2:
        raise SignalError(f"n_per_cycle {n_per_cycle} must be even and above 4 * the highest order")
    return harm


def _cycle_speeds(th: np.ndarray, k0: int, k1: int, speed_rpm, time_s) -> np.ndarray:
    """Speed of each complete cycle k0..k1-1, rpm: given, or from the times of its ends."""
    if speed_rpm is not None:
        return np.broadcast_to(np.asarray(speed_rpm, dtype=np.float64).mean(), (k1 - k0,))
    if time_s is None:
        raise SignalError("give speed_rpm or time_s so that orders get frequencies")
    t = np.asarray(time_s, dtype=np.float64)
    tc = np.interp(720.0 * np.arange(k0, k1 + 1), th, t)
    return 720.0 / np.diff(tc) / 360.0 * 60.0  # per cycle: 2 revolutions per 720 deg


def _force_over_cycle(side_force, side_force_crank_deg, n_per_cycle: int) -> np.ndarray:
    """The side force on the cycle's angle grid, N."""
    ang = np.arange(n_per_cycle) * (720.0 / n_per_cycle)
    if callable(side_force):
        fg = np.asarray(side_force(ang), dtype=np.float64)
    else:
        if side_force_crank_deg is None:
            raise SignalError("side_force given as an array needs side_force_crank_deg (one cycle, deg)")
        fa = np.asarray(side_force_crank_deg, dtype=np.float64) % 720.0
        order_ = np.argsort(fa)
        fg = np.interp(ang, fa[order_], np.asarray(side_force, dtype=np.float64)[order_], period=720.0)
    if fg.shape != ang.shape or not np.all(np.isfinite(fg)):
        raise SignalError("the side force must give finite values in N over the cycle")
    return fg


def operational_mobility(
    response: np.ndarray,
    *,
    crank_deg: np.ndarray,
    side_force: Callable[[np.ndarray], np.ndarray] | np.ndarray,
    side_force_crank_deg: np.ndarray | None = None,
    response_kind: str = "velocity",
    speed_rpm: np.ndarray | float | None = None,
    orders: Sequence[float] | None = None,
    max_order: float = 20.0,
    n_per_cycle: int = 1440,
    force_floor: float = 1e-3,
    time_s: np.ndarray | None = None,
) -> OperationalMobility:
    """Block velocity over side force at engine orders.

    Parameters
    ----------
    response : ndarray
        Block velocity (m/s) or acceleration (m/s^2, ``response_kind=
        "acceleration"``) samples.
    crank_deg : ndarray
        Unwrapped crank angle of each sample, 0 = firing TDC (from
        ``slapsig.crank.angle``); only complete 720 deg cycles are used.
    side_force : callable or ndarray
        The model's side force in N: a function of crank angle in [0, 720)
        deg, or values at ``side_force_crank_deg`` covering one cycle.
    speed_rpm : float or ndarray, optional
        Engine speed; default from ``crank_deg`` and ``time_s``.
    orders : sequence of float, optional
        Engine orders (multiples of 0.5); default 0.5 .. max_order.
    n_per_cycle : int
        Angle grid points per cycle (even; 1440 = 0.5 deg).
    time_s : ndarray, optional
        Sample times, for the speed when ``speed_rpm`` is not given.
    """
    x = np.asarray(response, dtype=np.float64)
    th = np.asarray(crank_deg, dtype=np.float64)
    if x.shape != th.shape or x.ndim != 1:
        raise SignalError(f"response ({x.shape}) and crank angle ({th.shape}) must be 1-D of equal length")
    if response_kind not in ("velocity", "acceleration"):
        raise SignalError(f"response_kind {response_kind!r}: expected 'velocity' or 'acceleration'")
    if np.any(np.diff(th) <= 0):
        raise SignalError("crank angle must increase monotonically (unwrapped, in degrees)")
    k0 = int(np.ceil(th[0] / 720.0 - 1e-9))
    k1 = int(np.floor(th[-1] / 720.0 + 1e-9))
    n_cyc = k1 - k0
    if n_cyc < 1:
        raise SignalError(f"the crank angle spans {th[0]:.1f}..{th[-1]:.1f} deg: no complete 720 deg cycle")
    harm = _harmonics(orders, max_order, n_per_cycle)
    grid = 720.0 * k0 + np.arange(n_cyc * n_per_cycle) * (720.0 / n_per_cycle)
    # cubic interpolation: linear would attenuate order 40 at 3000 rpm sampled at
    # 25.6 kHz by (w T)^2 / 8 = 3 %, the cubic spline by ~(w T)^4 / 384 = 1e-4
    vc = order_coefficients(CubicSpline(th, x)(grid), n_per_cycle, harm)
    rpm_c = _cycle_speeds(th, k0, k1, speed_rpm, time_s)
    if response_kind == "acceleration":
        w_c = 2 * np.pi * (harm[None, :] / 2.0) * (rpm_c[:, None] / 60.0)
        vc = vc / (1j * w_c)  # frequency domain, per cycle (see conversions)
    fg = _force_over_cycle(side_force, side_force_crank_deg, n_per_cycle)
    Fc = order_coefficients(fg, n_per_cycle, harm)[0]
    vm = vc.mean(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        sd = np.sqrt(np.sum(np.abs(vc - vm) ** 2, axis=0) / max(n_cyc - 1, 1))
        err = sd / np.sqrt(n_cyc) / np.abs(vm) if n_cyc > 1 else np.full(harm.shape, np.nan)
        mob = vm / Fc
    reliable = np.abs(Fc) >= force_floor * np.max(np.abs(Fc))
    rpm = float(np.mean(rpm_c))
    return OperationalMobility(
        orders=harm / 2.0,
        freq=Frequency.from_hz(harm / 2.0 * rpm / 60.0),
        velocity=vm,
        force=Fc,
        mobility=mob,
        random_error=err,
        reliable=reliable,
        n_cycles=n_cyc,
        speed_rpm=rpm,
    )
