"""Slider-crank kinematics with pin and crank offsets and crank angular
acceleration (seed 003 section 5; the sign conventions are those of
:mod:`model.spec`).

With r the crank radius, l the rod length, e = pin_offset - crank_offset and
theta the crank angle (0 = crank on the cylinder axis side, firing TDC):

    sin(phi) = (r sin(theta) + e) / l                       (DESIGN errata)
    x = z_top - (r cos(theta) + l cos(phi)),  z_top = sqrt((l + r)^2 - e^2)

Derivatives with respect to theta (primes), then time with omega = d theta/dt
and alpha = d omega/dt:

    phi'  = r cos(theta) / (l cos(phi))
    phi'' = (l sin(phi) phi'^2 - r sin(theta)) / (l cos(phi))
    x'    = r sin(theta) + l sin(phi) phi'
    x''   = r cos(theta) + l cos(phi) phi'^2 + l sin(phi) phi''
    v = x' omega,   a = x'' omega^2 + x' alpha              (seed 003, a(q), w)

For e = 0 these reduce to seed 003's piston acceleration
``-R_c [alpha {sin q + l/2 sin 2q / sqrt(1 - l^2 sin^2 q)} + w^2 {...}]``
(its S is measured the other way).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from model.errors import ModelInputError
from model.spec import Geometry

__all__ = ["Kinematics", "slider_crank", "crank_time", "angular_acceleration", "rpm_to_rad_s"]


def rpm_to_rad_s(speed_rpm):
    """Crank speed in rad/s from rpm."""
    return np.asarray(speed_rpm, dtype=float) * (2.0 * np.pi / 60.0)


@dataclass(frozen=True)
class Kinematics:
    """Piston (pin) and conrod kinematics, arrays of the crank-angle shape.

    x : m, pin displacement from its top position, + towards the crankshaft
    v : m/s, a : m/s^2, its time derivatives
    phi : rad, conrod angle (+: the rod's compression pushes the piston to TS)
    phi_dot : rad/s, phi_ddot : rad/s^2
    """

    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    phi: np.ndarray
    phi_dot: np.ndarray
    phi_ddot: np.ndarray

    @property
    def tan_phi(self) -> np.ndarray:
        return np.tan(self.phi)


def slider_crank(
    geometry: Geometry,
    crank_deg,
    speed_rpm,
    accel_rad_s2=0.0,
) -> Kinematics:
    """Kinematics of the slider-crank at the given crank angles.

    Parameters
    ----------
    geometry : Geometry
    crank_deg : array_like
        Crank angle in degrees (unwrapped is fine), 0 = firing TDC.
    speed_rpm : float or array_like
        Crank speed (scalar or per angle).
    accel_rad_s2 : float or array_like
        Crank angular acceleration d omega / dt (seed 003), rad/s^2.

    Returns
    -------
    Kinematics
    """
    th = np.deg2rad(np.asarray(crank_deg, dtype=float))
    w = rpm_to_rad_s(speed_rpm)
    alpha = np.asarray(accel_rad_s2, dtype=float)
    r, l, e = geometry.crank_radius, geometry.conrod_length, geometry.offset
    if not l > r + abs(e):
        raise ModelInputError(f"conrod length {l:g} m must exceed crank radius {r:g} m + |offset| {abs(e):g} m")
    s, c = np.sin(th), np.cos(th)
    sphi = (r * s + e) / l  # DESIGN errata: slider-crank geometry with offsets
    cphi = np.sqrt(1.0 - sphi**2)
    phi = np.arcsin(sphi)
    d1 = r * c / (l * cphi)
    d2 = (l * sphi * d1**2 - r * s) / (l * cphi)
    z_top = np.sqrt((l + r) ** 2 - e**2)
    x = z_top - (r * c + l * cphi)
    x1 = r * s + l * sphi * d1
    x2 = r * c + l * cphi * d1**2 + l * sphi * d2
    return Kinematics(
        x=x,
        v=x1 * w,
        a=x2 * w**2 + x1 * alpha,  # seed 003: includes crank angular acceleration
        phi=phi,
        phi_dot=d1 * w,
        phi_ddot=d2 * w**2 + d1 * alpha,
    )


def crank_time(crank_deg, speed_rpm) -> np.ndarray:
    """Time of each crank angle, starting at 0, for a speed given per angle.

    ``t = integral d(theta) / omega(theta)`` by the trapezoid rule on the
    given angles (exact for a constant speed).

    Parameters
    ----------
    crank_deg : array_like, increasing
    speed_rpm : float or array_like of the same shape, > 0
    """
    th = np.asarray(crank_deg, dtype=float)
    n = np.broadcast_to(np.asarray(speed_rpm, dtype=float), th.shape)
    if np.any(~np.isfinite(n)) or np.any(n <= 0):
        raise ModelInputError("crank speed must be positive and finite to map crank angle to time")
    if th.size and np.any(np.diff(th) <= 0):
        raise ModelInputError("crank angles must increase strictly to map them to time")
    inv = 1.0 / (n * 6.0)  # seconds per degree at n rpm
    t = np.zeros_like(th)
    if th.size > 1:
        t[1:] = np.cumsum(0.5 * (inv[1:] + inv[:-1]) * np.diff(th))
    return t


def angular_acceleration(crank_deg, speed_rpm) -> np.ndarray:
    """Crank angular acceleration alpha = omega d omega / d theta, rad/s^2,
    from a speed given per crank angle (central differences)."""
    th = np.deg2rad(np.asarray(crank_deg, dtype=float))
    w = np.broadcast_to(rpm_to_rad_s(speed_rpm), th.shape).astype(float)
    if th.size < 2 or np.all(w == w.flat[0]):
        return np.zeros_like(th)
    return w * np.gradient(w, th)
