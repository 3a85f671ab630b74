"""Transient EHL piston secondary motion (seed 004 sections 2-5).

The piston's lateral eccentricities at the top and bottom of the skirt,
``e_t`` and ``e_b``, are integrated in time, coupled at every step to the
Reynolds equation (:mod:`model.reynolds`) on the thrust (TS) and anti-thrust
(ATS) skirt pads, and post-processed into film, force, energy and acoustic
histories (:mod:`model.acoustics`).

Conventions (:mod:`model.spec`): lateral ``z`` positive towards TS; axial
``xi`` along the skirt from its top (0) to its bottom (L), positive towards
the crank like the piston displacement ``x``; tilt ``beta = (e_t - e_b)/L``
positive when the skirt top moves towards TS; moments positive in the sense
of ``beta``.  The eccentricity at ``xi`` is ``e(xi) = e_t - xi beta``.

Equations of motion (derived here; DESIGN.md errata)
----------------------------------------------------
Rigid piston (mass m, centroidal inertia I about the pin-axis direction,
centre of gravity at ``xi = b`` and ``d = cog_offset`` laterally from the
pin) and pin (point mass m_p at the pin, ``xi = a``; the rod share lumped at
the pin moves with it), small tilt, axial motion ``x(t)`` prescribed by the
slider-crank.  The rod is a two-force member through the pin centre:
axially it carries what axial equilibrium requires, laterally it pushes the
piston with the quasi-static side force ``F_t = (F_G - m_rec a) tan(phi)``
(seed 004 eq 1, :func:`model.quasistatic.quasi_static`).  External lateral
forces: ``F_t`` and the film forces; friction is neglected (seed 004
section 2: under 3 % of the impact force), as are gravity and the rod's
rotary inertia.

*Lateral momentum* of piston and pin (accelerations ``e''(b)``, ``e''(a)``)::

    m [(1 - b/L) e_t'' + b/L e_b''] + m_p [(1 - a/L) e_t'' + a/L e_b''] = F_t + F_h

*Angular momentum about the pin centre* ``P`` (the rod force passes through
it and the pin's own mass sits on it).  For an accelerating reference point
``sum M_P = I beta'' + (r_G - r_P) x m a_G``.  With ``r_G - r_P`` rotated by
the tilt, ``(b - a + beta d, d - beta (b - a))`` in (axial, lateral), and
``a_G = (x'' + d beta'', e''(b))``, the moment in the sense of ``beta`` of
the inertia term is, to first order in the small quantities,
``m [d x'' + d^2 beta'' - (b - a) e''(b) - beta (b - a) x'']``.  Hence::

    (I + m d^2) beta'' - m (b - a) e''(b)
        = M_h + d_p F_G - m d x'' + m (b - a) x'' beta

with ``beta'' = (e_t'' - e_b'')/L``; ``M_h = sum (a - xi) F_z`` is the film
moment about the pin and ``d_p F_G - m d x''`` seed 004's ``M_s``.  The last
term is the moment of the COG's axial inertia force on the arm the tilt
gives it (first order in ``beta`` but multiplied by the large ``x''``).
The gas resultant stays on the cylinder axis direction: the pressure acts on
the region sealed by the rings on the liner, so the tilt adds no lateral
gas force.

Limit cases (tested): pure translation ``e_t'' = e_b'' = A`` needs the
moment ``(a - b) m A`` of a force ``m A`` through the centre of gravity;
pure tilt about the pin (``e''(a) = 0``) gives ``(I + m d^2 + m (a-b)^2)
beta''``, the pin moment of inertia (seed 000 eq 4.16).  Seed 004 eq 2 uses
``(1 - a/L)`` in the first and ``+m(a - b) b/L`` in the second entry of its
moment row and so fails the translation limit; seed 000 eq 4.32 and seed
001 eq 1 differ again.

Film (seed 004 eq 6, rigid skirt ``S = 0``) on a pad centred on TS
(``s = +1``) or ATS (``s = -1``), at angle ``psi`` from the pad centre::

    h(xi, psi) = C + r(xi) - s e(xi) cos(psi),   dh/dt = -s e'(xi) cos(psi)

with ``r(xi)`` the skirt profile (drop from the crest).  In the piston frame
the liner slides at ``-v``, so the entrainment speed is ``U = -v/2``
(seed 004: half the sliding velocity) along ``+xi``.  The film pushes the
piston away from its wall: ``F_z = -s sum p cos(psi) dA``.

Time integration
----------------
The squeeze films make the system very stiff (film damping 1e6-1e10 N s/m
against a piston mass of 0.35 kg: time constants of nanoseconds), so an
explicit predictor-corrector at 5 us is unstable.  BDF2 (backward Euler for
the first step and as fallback) is used, A- and L-stable, second order::

    e_{n+1} = E + g dt u,   u = e'_{n+1},   e''_{n+1} = (u - V)/(g dt)

(BDF2: ``E = (4 e_n - e_{n-1})/3``, ``V`` likewise, ``g = 2/3``; Euler:
``E = e_n``, ``g = 1``).  Each step solves ``M (u - V)/(g dt) = Q(E + g dt u, u)``
for ``u`` by Newton's method; the Jacobian's film damping ``dQ/du`` comes
from linearised Reynolds solves on the non-cavitated nodes (cheap: warm
started) and the mass term; the Reynolds solves are warm started from the
previous iterate.  Convergence: residual force below ``tol`` times the
forces acting (default 1e-3; seed 004 used 1 % on the accelerations).  The
density's time derivative of eq 3 follows the same formula; with the
mass-conserving cavitation (``cavitation="jfo"``) it is the film content
``rho theta h`` that is differentiated, carried from step to step.  The
film is at the liner temperature (seed 004 section 3; setting
``film_temperature``); ``operating.oil_temperature`` is not used, and
``lubricant.eta0`` is taken at ``lubricant.t0``.  A step that
does not converge is retried with backward Euler; if that fails too,
:class:`~model.errors.ModelError` says at which crank angle, step and why.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit

from model import acoustics
from model.errors import ModelError, ModelInputError
from model.kinematics import angular_acceleration, crank_time, slider_crank
from model.lubricant import Rheology, _rho, rheology
from model.quasistatic import quasi_static
from model.reynolds import _jfo_psor, _linear_sor, _psor, optimal_omega, solve_reference
from model.spec import EngineSpec

__all__ = [
    "PistonMechanics",
    "SkirtPad",
    "TransientSolution",
    "skirt_pads",
    "film_thickness",
    "solve_transient",
    "run_transient",
    "TRACE_COLUMNS",
    "DEFAULT_SETTINGS",
]

TRACE_COLUMNS = (
    "time_s", "crank_deg", "cycle", "side_force_n", "gas_force_n", "e_t_m", "e_b_m",
    "e_t_dot_m_s", "e_b_dot_m_s", "tilt_rad", "h_min_ts_m", "h_min_ats_m", "f_hyd_ts_n",
    "f_hyd_ats_n", "squeeze_velocity_ts_m_s", "squeeze_velocity_ats_m_s", "energy_ts_j",
    "energy_ats_j", "impact_power_ts_w", "impact_power_ats_w", "impedance_ts_n_s_m", "impedance_ats_n_s_m",
    "attenuation_ts", "attenuation_ats", "lw_ts_db", "lw_ats_db", "spl_ts_db", "spl_ats_db",
    "predicted_signal_ts", "predicted_signal_ats",
)

#: Settings of :func:`solve_transient` and their defaults.
DEFAULT_SETTINGS: dict[str, Any] = {
    "start_deg": 0.0,  # crank angle at t = 0 (0 = firing TDC)
    "out_deg": 0.2,  # output resolution, crank degrees (whole number of steps)
    "tol": 1e-3,  # Newton: residual / acting forces
    "max_newton": 12,
    "reynolds_tol": 1e-5,  # SOR: sum|dp| / sum|p| per sweep
    "sensitivity_tol": 1e-3,
    "max_sweeps": 4000,
    "refresh": 4,  # sweeps between evaluations of the lubricant laws
    "omega": None,  # SOR factor; None: optimal for the grid
    "piezoviscous": True,  # Roelands (seed 004 eq 5)
    "compressible": True,  # Dowson-Higginson (seed 004 eq 4)
    "film_temperature": None,  # K; None: the liner temperature (seed 004 section 3)
    "cavitation": "reynolds",  # Swift-Stieber, or "jfo" (mass conserving, model.reynolds)
    "p_cav": 0.0,  # Pa gauge, Swift-Stieber cavitation pressure
    "h_floor": 5e-8,  # m; a film thinner than this is contact: ModelError
    "scheme": "bdf2",  # or "euler"
    "field_factor": 2.0,  # s0 of seed 004 eq 16 (hemispherical, as the paper)
    "signal_modes_hz": (700.0, 1300.0, 2100.0, 3000.0),
    "signal_damping": 0.08,
    "signal_seed": 0,
    "backend": "numba",  # or "reference" (numpy/scipy Reynolds, for benchmarks)
    "periodicity_tol": 0.05,  # last two cycles within this fraction of C, else a warning
    "initial_state": (0.0, 0.0, 0.0, 0.0),  # e_t, e_b, e_t', e_b' at t = 0
    "max_steps": None,  # stop after this many steps (tests, benchmarks)
}


# --------------------------------------------------------------------------- mechanics


@dataclass(frozen=True)
class PistonMechanics:
    """Rigid piston + pin, small tilt (module docstring).

    m : kg, piston; m_pin : kg, pin plus the rod share lumped at the pin;
    inertia : kg m^2 (centroidal); length L, a (pin), b (COG) from the skirt
    top, m; d_cog, d_p : lateral offsets of the COG and the gas-force line
    from the pin, m.
    """

    m: float
    m_pin: float
    inertia: float
    length: float
    a: float
    b: float
    d_cog: float = 0.0
    d_p: float = 0.0

    @classmethod
    def from_spec(cls, spec: EngineSpec) -> PistonMechanics:
        p = spec.piston
        return cls(
            m=p.mass, m_pin=p.pin_mass + p.conrod_reciprocating_mass, inertia=p.inertia,
            length=p.skirt_length, a=p.pin_from_skirt_top, b=p.cog_from_skirt_top,
            d_cog=p.cog_offset, d_p=p.gas_force_offset,
        )

    def mass_matrix(self) -> np.ndarray:
        """Rows: lateral force, moment about the pin; columns: e_t'', e_b''."""
        m, mp, L, a, b, d = self.m, self.m_pin, self.length, self.a, self.b, self.d_cog
        j = self.inertia + m * d * d
        return np.array([
            [m * (1 - b / L) + mp * (1 - a / L), m * b / L + mp * a / L],
            [j / L - m * (b - a) * (1 - b / L), -j / L - m * (b - a) * b / L],
        ])

    def external(self, side_force, gas_force, accel, e_t, e_b) -> np.ndarray:
        """Generalised forces other than the film: (F_t, d_p F_G - m d x'' +
        m (b - a) x'' beta); broadcast over arrays (last axis = rows)."""
        beta = (np.asarray(e_t, float) - np.asarray(e_b, float)) / self.length
        accel = np.asarray(accel, float)
        moment = self.d_p * np.asarray(gas_force, float) - self.m * self.d_cog * accel
        moment = moment + self.m * (self.b - self.a) * accel * beta
        return np.stack(np.broadcast_arrays(np.asarray(side_force, float), moment), axis=-1)

    def external_stiffness(self, accel: float) -> np.ndarray:
        """d(external)/d(e_t, e_b): the tilt arm of the COG's axial inertia."""
        k = self.m * (self.b - self.a) * accel / self.length
        return np.array([[0.0, 0.0], [k, -k]])

    def accelerations(self, force, moment) -> np.ndarray:
        """(e_t'', e_b'') for a total lateral force and moment about the pin."""
        rhs = np.stack(np.broadcast_arrays(np.asarray(force, float), np.asarray(moment, float)), axis=-1)
        return np.linalg.solve(self.mass_matrix(), rhs[..., None])[..., 0]


# --------------------------------------------------------------------------- pads


@dataclass
class SkirtPad:
    """One skirt pad (TS or ATS) unwrapped: axis 0 along the skirt (xi from
    the top, the entrainment direction), axis 1 around it (psi from the pad
    centre).  Holds the solver's work arrays (warm starts)."""

    side: str
    sign: float
    xi: np.ndarray
    psi: np.ndarray
    profile: np.ndarray
    clearance: float
    length: float
    radius: float
    dx: float
    dy: float
    a_pin: float
    cospsi: np.ndarray = field(init=False)
    free: np.ndarray = field(init=False)
    frac: np.ndarray = field(init=False)
    coef: np.ndarray = field(init=False)
    p: np.ndarray = field(init=False)
    h: np.ndarray = field(init=False)
    ht: np.ndarray = field(init=False)
    s_t: np.ndarray = field(init=False)
    s_b: np.ndarray = field(init=False)
    theta: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        shape = (self.xi.size, self.psi.size)
        self.cospsi = np.cos(self.psi)
        self.free = np.zeros(shape, dtype=np.bool_)
        self.free[1:-1, 1:-1] = True
        self.frac = np.ones((4,) + shape)
        self.coef = np.zeros((6,) + shape)
        self.p = np.zeros(shape)
        self.h = np.zeros(shape)
        self.ht = np.zeros(shape)
        self.s_t = np.zeros(shape)
        self.s_b = np.zeros(shape)
        self.theta = np.ones(shape)

    @property
    def area(self) -> float:
        """Area of one grid element, m^2."""
        return self.dx * self.dy


def skirt_pads(spec: EngineSpec, grid: tuple[int, int] = (40, 20)) -> tuple[SkirtPad, SkirtPad]:
    """The TS and ATS pads of the spec's skirt on a grid of ``grid = (n_axial,
    n_circumferential)`` nodes each (edges included)."""
    nx, ny = _grid(grid)
    if nx < 5 or ny < 5:
        raise ModelInputError(f"grid = {grid!r}: expected at least 5 x 5 nodes per pad")
    pis = spec.piston
    L = pis.skirt_length
    xi = np.linspace(0.0, L, nx)
    arc = math.radians(pis.skirt_arc_deg)
    if not (0 < arc <= math.pi):
        raise ModelInputError(f"piston.skirt_arc_deg = {pis.skirt_arc_deg!r}: expected 0 < arc <= 180 deg")
    psi = np.linspace(-arc / 2, arc / 2, ny)
    prof_pts = np.asarray(pis.skirt_profile, dtype=float)
    profile = np.interp(xi / L, prof_pts[:, 0], prof_pts[:, 1])  # piecewise linear between the given points
    radius = spec.geometry.bore / 2
    common = dict(xi=xi, psi=psi, profile=profile, clearance=pis.clearance, length=L, radius=radius,
                  dx=xi[1] - xi[0], dy=radius * (psi[1] - psi[0]), a_pin=pis.pin_from_skirt_top)
    return SkirtPad("TS", 1.0, **common), SkirtPad("ATS", -1.0, **common)


def film_thickness(pad: SkirtPad, e_t: float, e_b: float) -> np.ndarray:
    """Film thickness on a pad for eccentricities ``e_t``, ``e_b``, m
    (seed 004 eq 6 with a rigid skirt)."""
    e = e_t + (e_b - e_t) * pad.xi / pad.length
    return pad.clearance + pad.profile[:, None] - pad.sign * e[:, None] * pad.cospsi[None, :]


@njit(cache=True)
def _pad_hmin(xi, cospsi, prof, clearance, sign, length, e_t, e_b):
    """Thinnest film of a pad (:func:`film_thickness` without the array)."""
    c_lo = cospsi.min()
    hmin = 1e300
    for i in range(xi.size):
        se = sign * (e_t + (e_b - e_t) * xi[i] / length)
        h = clearance + prof[i] - se * (1.0 if se > 0.0 else c_lo)
        if h < hmin:
            hmin = h
    return hmin


@njit(cache=True)
def _pad_solve(p, coef, free, frac, h, ht, rh, xi, cospsi, prof, clearance, sign, length, a_pin,
               e_t, e_b, u_t, u_b, u_mean, c0, eta_t, k, z, p_r, rho0, ra, rb,
               dx, dy, omega, p_cav, tol, max_sweeps, refresh, jfo, theta):
    """Film, Reynolds solve (``rh``: density-rate history, or the content
    history for JFO) and the pad's (force, moment about the pin)."""
    nx, ny = h.shape
    hmin = 1e300
    for i in range(nx):
        w = xi[i] / length
        ei = e_t + (e_b - e_t) * w
        ui = u_t + (u_b - u_t) * w
        for j in range(ny):
            c = cospsi[j]
            hh = clearance + prof[i] - sign * ei * c  # seed 004 eq 6
            h[i, j] = hh
            ht[i, j] = -sign * ui * c
            if hh < hmin:
                hmin = hh
    if hmin <= 0.0:
        return 0.0, 0.0, hmin, 0, np.inf, False
    if jfo:
        sweeps, change, ok = _jfo_psor(p, theta, coef, free, omega, tol, max_sweeps, refresh, h, rh, c0, dx, dy,
                                       u_mean, eta_t, k, z, p_r, rho0, ra, rb, frac)
    else:
        sweeps, change, ok = _psor(p, coef, free, omega, p_cav, tol, max_sweeps, refresh, h, ht, rh, c0, dx, dy,
                                   u_mean, eta_t, k, z, p_r, rho0, ra, rb, frac)
    f = 0.0
    m = 0.0
    for i in range(nx):
        fi = 0.0
        for j in range(ny):
            fi += p[i, j] * cospsi[j]
        fi *= -sign * dx * dy
        f += fi
        m += (a_pin - xi[i]) * fi
    return f, m, hmin, sweeps, change, ok


@njit(cache=True)
def _pad_sensitivity(s_t, s_b, coef, p, free, xi, cospsi, sign, length, a_pin, rho0, ra, rb, p_cav,
                     dx, dy, omega, tol, max_sweeps):
    """d(F, M)/d(u_t, u_b) of a pad from the linearised Reynolds problem
    (cavitated set frozen); warm started from the previous fields."""
    nx, ny = p.shape
    active = np.zeros((nx, ny), dtype=np.bool_)
    bt = np.zeros((nx, ny))
    bb = np.zeros((nx, ny))
    for i in range(nx):
        w = xi[i] / length
        for j in range(ny):
            if free[i, j] and p[i, j] > p_cav:
                active[i, j] = True
                g = 12.0 * _rho(p[i, j], rho0, ra, rb) * sign * cospsi[j]
                bt[i, j] = g * (1.0 - w)
                bb[i, j] = g * w
    n1 = _linear_sor(s_t, coef, active, bt, omega, tol, max_sweeps)
    n2 = _linear_sor(s_b, coef, active, bb, omega, tol, max_sweeps)
    jac = np.zeros((2, 2))
    for i in range(nx):
        arm = a_pin - xi[i]
        ft = 0.0
        fb = 0.0
        for j in range(ny):
            ft += s_t[i, j] * cospsi[j]
            fb += s_b[i, j] * cospsi[j]
        ft *= -sign * dx * dy
        fb *= -sign * dx * dy
        jac[0, 0] += ft
        jac[0, 1] += fb
        jac[1, 0] += arm * ft
        jac[1, 1] += arm * fb
    return jac, n1 + n2


# --------------------------------------------------------------------------- solution


@dataclass(frozen=True)
class TransientSolution:
    """Traces (the columns of :data:`TRACE_COLUMNS`) and run diagnostics."""

    traces: dict[str, np.ndarray]
    diagnostics: dict[str, Any]


def _settings(settings: dict[str, Any]) -> dict[str, Any]:
    unknown = sorted(set(settings) - set(DEFAULT_SETTINGS))
    if unknown:
        raise ModelInputError(
            f"unknown transient setting(s) {', '.join(unknown)}; accepted: {', '.join(sorted(DEFAULT_SETTINGS))}"
        )
    s = dict(DEFAULT_SETTINGS)
    s.update(settings)
    if s["scheme"] not in ("bdf2", "euler"):
        raise ModelInputError(f"scheme = {s['scheme']!r}: expected 'bdf2' or 'euler'")
    if s["backend"] not in ("numba", "reference"):
        raise ModelInputError(f"backend = {s['backend']!r}: expected 'numba' or 'reference'")
    for key in ("tol", "reynolds_tol", "sensitivity_tol", "out_deg", "h_floor"):
        if not (_is_number(s[key]) and s[key] > 0):
            raise ModelInputError(f"setting {key} = {s[key]!r}: expected a number > 0")
    for key in ("start_deg", "p_cav", "field_factor", "signal_damping", "periodicity_tol"):
        if not _is_number(s[key]):
            raise ModelInputError(f"setting {key} = {s[key]!r}: expected a number")
    for key in ("omega", "film_temperature"):
        if s[key] is not None and not (_is_number(s[key]) and s[key] > 0):
            raise ModelInputError(f"setting {key} = {s[key]!r}: expected a number > 0 (or None for the default)")
    for key, low in (("max_newton", 1), ("max_sweeps", 1), ("refresh", 1), ("signal_seed", 0), ("max_steps", 1)):
        v = s[key]
        if not (v is None and key == "max_steps") and not (_is_number(v) and float(v).is_integer() and v >= low):
            raise ModelInputError(f"setting {key} = {v!r}: expected a whole number >= {low}")
    for key in ("piezoviscous", "compressible"):
        if not isinstance(s[key], (bool, np.bool_)):
            raise ModelInputError(f"setting {key} = {s[key]!r}: expected true or false")
    for key, n in (("initial_state", 4), ("signal_modes_hz", None)):
        v = s[key]
        ok = isinstance(v, (tuple, list, np.ndarray)) and len(v) >= 1 and all(_is_number(x) for x in v)
        if not ok or (n is not None and len(v) != n):
            what = f"{n} numbers" if n else "a list of numbers"
            raise ModelInputError(f"setting {key} = {v!r}: expected {what} (CLI: comma-separated)")
    return s


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_)) \
        and math.isfinite(float(v))


def _grid(grid) -> tuple[int, int]:
    ok = isinstance(grid, (tuple, list, np.ndarray)) and len(grid) == 2 and all(
        _is_number(g) and float(g).is_integer() for g in grid)
    if not ok:
        raise ModelInputError(f"grid = {grid!r}: expected two whole numbers (axial, circumferential), e.g. 40,20")
    return int(grid[0]), int(grid[1])


class SkirtFilm:
    """Film forces on the piston from the TS and ATS pads for trial states:
    the film interface of :func:`implicit_step`.

    ``forces(e, u)`` solves the Reynolds equation on both pads for the
    eccentricities ``e = (e_t, e_b)`` and their rates ``u`` (warm started
    from the previous solution) and returns the total lateral force and
    moment about the pin; ``jacobian(e, u)`` their derivatives with respect
    to ``u`` from the linearised problem on the non-cavitated nodes.
    """

    n_dof = 2

    def __init__(self, pads, rheo: Rheology, *, omega=None, p_cav=0.0, reynolds_tol=1e-5,
                 sensitivity_tol=1e-3, max_sweeps=4000, refresh=4, backend="numba", cavitation="reynolds"):
        if cavitation not in ("reynolds", "jfo"):
            raise ModelInputError(f"cavitation = {cavitation!r}: expected 'reynolds' or 'jfo'")
        if cavitation == "jfo" and p_cav != 0.0:
            raise ModelInputError(f"cavitation 'jfo' ruptures at ambient pressure: p_cav must be 0, not {p_cav!r}")
        self.jfo = cavitation == "jfo"
        self.pads = pads
        self.rheo = rheo
        self.rt = rheo.as_tuple()
        self.omega = omega or optimal_omega(pads[0].xi.size, pads[0].psi.size, pads[0].dx, pads[0].dy)
        self.p_cav = float(p_cav)
        self.tol = float(reynolds_tol)
        self.sens_tol = float(sensitivity_tol)
        self.max_sweeps = int(max_sweeps)
        self.refresh = int(refresh)
        self.reference = backend == "reference"
        self.row_scale = np.array([1.0, pads[0].length])
        self.solves = 0
        self.sweeps = 0
        self.sens_sweeps = 0
        self.rho_now = [np.zeros(pad.p.shape) for pad in pads]  # rho - rho0 at the time levels
        self.rho_prev = [r.copy() for r in self.rho_now]
        self.p_acc = [pad.p.copy() for pad in pads]
        self.p_acc_prev = [pad.p.copy() for pad in pads]
        self.theta_acc = [pad.theta.copy() for pad in pads]
        self.start(np.zeros(2))
        self.u_mean = 0.0
        self.c0 = 0.0
        self.rh = [np.zeros(pad.p.shape) for pad in pads]
        self.info: list[tuple] = []

    def hmin(self, e) -> float:
        """Thinnest film of both pads for eccentricities ``e``, m."""
        return min(_pad_hmin(pad.xi, pad.cospsi, pad.profile, pad.clearance, pad.sign, pad.length,
                             float(e[0]), float(e[1])) for pad in self.pads)

    def start(self, e) -> None:
        """Initial film: full (theta = 1) at eccentricities ``e``."""
        for pad in self.pads:
            pad.h[:] = film_thickness(pad, e[0], e[1])
            pad.theta[:] = 1.0
        self.theta_acc = [pad.theta.copy() for pad in self.pads]
        self.content_now = [self.rheo.rho0 * pad.h.copy() for pad in self.pads]  # rho theta h (JFO)
        self.content_prev = [c.copy() for c in self.content_now]

    def begin_step(self, u_mean: float, c0: float, w_now: float, w_prev: float) -> None:
        """Entrainment speed and the time-derivative formula of this step,
        ``d/dt = c0 (.)_(n+1) + w_now (.)_n + w_prev (.)_(n-1)``, applied to
        the density (Reynolds: ``c0 + w_now + w_prev = 0``, so it is passed
        on with ``rho - rho0``) or to the film content ``rho theta h`` (JFO)."""
        self.u_mean = float(u_mean)
        self.c0 = float(c0)
        if self.jfo:
            self.rh = [w_now * cn + w_prev * cp for cn, cp in zip(self.content_now, self.content_prev)]
        else:
            self.rh = [w_now * rn + w_prev * rp for rn, rp in zip(self.rho_now, self.rho_prev)]
        # warm start extrapolated linearly from the last two time levels
        for pad, pn, pp, th in zip(self.pads, self.p_acc, self.p_acc_prev, self.theta_acc):
            np.maximum(2.0 * pn - pp, self.p_cav, out=pad.p)
            pad.p[~pad.free] = 0.0
            pad.theta[:] = np.where(pad.p > 0.0, 1.0, th)

    def forces(self, e, u):
        """Total film (lateral force, moment about the pin), a force scale,
        and whether every Reynolds solve converged."""
        q = np.zeros(2)
        info = []
        for pad, r in zip(self.pads, self.rh):
            if self.reference:
                res = self._reference_pad(pad, e, u, r)
            else:
                eta_t, k, z, p_r, rho0, ra, rb = self.rt
                res = _pad_solve(
                    pad.p, pad.coef, pad.free, pad.frac, pad.h, pad.ht, r, pad.xi, pad.cospsi, pad.profile,
                    pad.clearance, pad.sign, pad.length, pad.a_pin, e[0], e[1], u[0], u[1], self.u_mean, self.c0,
                    eta_t, k, z, p_r, rho0, ra, rb, pad.dx, pad.dy, self.omega, self.p_cav,
                    self.tol, self.max_sweeps, self.refresh, self.jfo, pad.theta,
                )
            self.solves += 1
            self.sweeps += res[3]
            q[0] += res[0]
            q[1] += res[1]
            info.append(res)
        self.info = info
        return q, abs(info[0][0]) + abs(info[1][0]), all(i[5] for i in info)

    def _reference_pad(self, pad, e, u, r):
        h = film_thickness(pad, e[0], e[1])
        uu = u[0] + (u[1] - u[0]) * pad.xi / pad.length
        ht = -pad.sign * uu[:, None] * pad.cospsi[None, :]
        pad.h[:] = h
        pad.ht[:] = ht
        hmin = float(h.min())
        if hmin <= 0:
            return 0.0, 0.0, hmin, 0, np.inf, False
        if self.jfo:
            res = solve_reference(h, pad.dx, pad.dy, rheology=self.rheo, u_mean=self.u_mean, p0=pad.p,
                                  tol=self.tol, cavitation="jfo", theta0=pad.theta, content_rate=(self.c0, r))
            pad.theta[:] = res.theta
        else:
            res = solve_reference(h, pad.dx, pad.dy, rheology=self.rheo, u_mean=self.u_mean, h_t=ht,
                                  density_rate=(self.c0, r), p0=pad.p, p_cav=self.p_cav, tol=self.tol)
        pad.p[:] = res.p
        fz = -pad.sign * (res.p * pad.cospsi[None, :]).sum(axis=1) * pad.dx * pad.dy
        return float(fz.sum()), float(((pad.a_pin - pad.xi) * fz).sum()), hmin, res.sweeps, res.change, res.converged

    def jacobian(self, e, u) -> np.ndarray:
        """d(force, moment)/d(e_t', e_b') of both pads."""
        jac = np.zeros((2, 2))
        if self.reference:  # finite differences with the reference solver
            saved = [(pad.p.copy(), pad.theta.copy()) for pad in self.pads]
            q0, _, _ = self.forces(e, u)
            step = 1e-3 * max(abs(u[0]), abs(u[1]), 1e-4)
            for k in range(2):
                du = np.zeros(2)
                du[k] = step
                for pad, (sp, st) in zip(self.pads, saved):
                    pad.p[:] = sp
                    pad.theta[:] = st
                qk, _, _ = self.forces(e, np.asarray(u) + du)
                jac[:, k] = (qk - q0) / step
            for pad, (sp, st) in zip(self.pads, saved):
                pad.p[:] = sp
                pad.theta[:] = st
            self.forces(e, u)
            return jac
        _, _, _, _, rho0, ra, rb = self.rt
        for pad in self.pads:
            j, n = _pad_sensitivity(pad.s_t, pad.s_b, pad.coef, pad.p, pad.free, pad.xi, pad.cospsi, pad.sign,
                                    pad.length, pad.a_pin, rho0, ra, rb, self.p_cav, pad.dx, pad.dy,
                                    self.omega, self.sens_tol, self.max_sweeps)
            self.sens_sweeps += n
            jac += j
        return jac

    def accept(self) -> None:
        """The last forces() state is the new time level."""
        self.rho_prev = self.rho_now
        self.rho_now = [self.rheo.density_excess(pad.p) for pad in self.pads]
        self.p_acc_prev = self.p_acc
        self.p_acc = [pad.p.copy() for pad in self.pads]
        self.theta_acc = [pad.theta.copy() for pad in self.pads]
        if self.jfo:
            self.content_prev = self.content_now
            self.content_now = [self.rheo.density(pad.p) * pad.theta * pad.h for pad in self.pads]

    def restore(self) -> None:
        """Back to the last accepted pressures (retry of a step)."""
        for pad, p, th in zip(self.pads, self.p_acc, self.theta_acc):
            pad.p[:] = p
            pad.theta[:] = th


@dataclass(frozen=True)
class StepResult:
    """Outcome of :func:`implicit_step`."""

    ok: bool
    e: np.ndarray | None = None
    u: np.ndarray | None = None
    iterations: int = 0
    residual: np.ndarray | None = None
    reason: str = ""


def implicit_step(film, scheme: str, dt: float, e, v, e_prev, v_prev, mass, q_ext, k_ext, *,
                  tol: float = 1e-3, max_newton: int = 12, h_floor: float = 5e-8) -> StepResult:
    """One BDF2 (or backward-Euler) step of ``mass e'' = q_ext + k_ext e + q_film(e, e')``.

    Solves for the new rates ``u`` by Newton's method (module docstring);
    ``film`` provides ``hmin(e)``, ``begin_step(u_mean, c0, w_now, w_prev)``
    (called by the caller before), ``forces(e, u) -> (q, scale, ok)``,
    ``jacobian(e, u)`` and ``row_scale`` (units of the rows relative to a
    force).  Converged when every row of the residual is below ``tol`` times
    the acting forces.
    """
    e = np.asarray(e, float)
    v = np.asarray(v, float)
    if scheme == "bdf2":
        g = 2.0 / 3.0
        e_hist = (4.0 * e - np.asarray(e_prev, float)) / 3.0
        v_hist = (4.0 * v - np.asarray(v_prev, float)) / 3.0
        u = 2.0 * v - np.asarray(v_prev, float)  # linear extrapolation
    else:
        g = 1.0
        e_hist, v_hist = e, v
        u = v.copy()
    gdt = g * dt
    m_over = np.asarray(mass, float) / gdt
    base_h = film.hmin(e)
    reason = "no iteration"
    jac = None
    for it in range(1, max_newton + 1):
        e_new = e_hist + gdt * u
        q_f, film_scale, solved = film.forces(e_new, u)
        q_x = q_ext + k_ext @ e_new
        inertia = m_over @ (u - v_hist)
        r = inertia - q_x - q_f
        scale = max(float(np.max(np.abs(q_x) / film.row_scale)), film_scale,
                    float(np.max(np.abs(inertia) / film.row_scale)), 1.0) * film.row_scale
        small = bool(np.all(np.abs(r) <= tol * scale))
        if solved and small:
            return StepResult(True, e_new, u, it, r)
        if jac is None or it % 3 == 0:
            jac = m_over - film.jacobian(e_new, u) - gdt * k_ext
        try:
            du = -np.linalg.solve(jac, r)
        except np.linalg.LinAlgError:
            return StepResult(False, reason="singular Newton matrix")
        # keep the trial films positive: close at most 80 % of the thinnest film per iteration
        lam = 1.0
        h_lim = max(h_floor, 0.2 * min(base_h, film.hmin(e_new)))
        for _ in range(40):
            if film.hmin(e_hist + gdt * (u + lam * du)) > h_lim:
                break
            lam *= 0.5
        else:
            return StepResult(False, reason=f"film thinner than h_floor = {h_floor:g} m (contact: no asperity model)")
        u = u + lam * du
        if not solved:
            reason = "a Reynolds solve did not reach its tolerance within the sweep limit (max_sweeps)"
        else:
            reason = f"Newton residual {np.max(np.abs(r) / scale):.2e} of the acting forces after {it} iterations (tol {tol})"
    return StepResult(False, reason=reason)


def _time_grid(spec, speed_rpm, pressure, dt, cycles, start_deg, max_steps):
    """Step times, crank angles, speeds (rpm) and crank accelerations."""
    total_deg = 720.0 * cycles
    if pressure.speed_rpm is None:
        n_steps = int(math.ceil(total_deg / (6.0 * speed_rpm * dt) - 1e-9))
        if max_steps is not None:
            n_steps = min(n_steps, int(max_steps))
        t = np.arange(n_steps + 1) * dt
        theta = start_deg + 6.0 * speed_rpm * t
        return t, theta, np.full(t.shape, float(speed_rpm)), np.zeros(t.shape)
    # measured speed: theta(t) from t(theta) = int dtheta / omega (H3's crank_time)
    fine = start_deg + np.arange(0.0, total_deg + 1.0, 0.05)
    n_fine = pressure.speed_at(fine)
    t_fine = crank_time(fine, n_fine)
    n_steps = int(math.floor(t_fine[-1] / dt)) if max_steps is None else min(int(max_steps), int(t_fine[-1] / dt))
    t = np.arange(n_steps + 1) * dt
    theta = np.interp(t, t_fine, fine)
    n_rpm = pressure.speed_at(theta)
    alpha = np.interp(theta, fine, angular_acceleration(fine, n_fine))
    return t, theta, n_rpm, alpha


def solve_transient(
    spec: EngineSpec,
    speed_rpm: float,
    pressure,
    *,
    dt: float = 5e-6,
    cycles: int = 3,
    grid: tuple[int, int] = (40, 20),
    progress: bool = False,
    **settings: Any,
) -> TransientSolution:
    """Run the transient EHL model and return traces and diagnostics.

    Parameters
    ----------
    spec : EngineSpec
    speed_rpm : float
        Crank speed (used when the pressure trace carries no speed).
    pressure : model.pressure.PressureTrace
        Absolute cylinder pressure; cycle k of the run uses its cycle
        k modulo its number of cycles.
    dt : float
        Time step, s (seed 004: 5 us).
    cycles : int
        Engine cycles to run (seed 004: three).
    grid : (int, int)
        Nodes per pad, (axial, circumferential).
    progress : bool
        Show a tqdm progress bar.
    **settings
        See :data:`DEFAULT_SETTINGS`.

    Returns
    -------
    TransientSolution
        ``traces`` (every ``out_deg`` of crank angle, uniform in time):
        ``side_force_n`` the film forces on the liner (TS minus ATS, + TS;
        the transient counterpart of the quasi-static side force),
        ``f_hyd_*_n`` each film's force magnitude, ``h_min_*_m`` and
        ``squeeze_velocity_*_m_s`` (``-dh/dt`` at the thinnest point, +
        approaching) per pad, ``energy_*_j`` the eq 7 energy transferred in
        the output interval ending at the sample, ``impact_power_*_w`` that
        energy over the interval, ``attenuation_*`` the interval's
        radiated over impact power (eq 8; eq 13 per element),
        ``impedance_*_n_s_m`` the elements' impact impedance (eq 14)
        averaged with weights ``v_v^2 dt``, for which eq 13 holds for the
        side (``attenuation = sigma rho_a c_a (rho_v h_v)/(rho_r h_r) A_el / Z``)
        unless elements were capped at an attenuation of 1
        (:func:`model.acoustics.acoustic_power`; both NaN where nothing
        radiates), ``lw_*_db`` / ``spl_*_db`` eqs 15-16 of
        the interval's mean acoustic power per side (NaN where none is
        radiated, the gaps of seed 004 Fig 12), ``predicted_signal_*`` the
        microphone pressure (Pa) of each side's source,
        :func:`model.acoustics.predicted_signal`, at
        ``diagnostics["output_sample_rate_hz"]``.  ``diagnostics``: counts
        (steps, Reynolds solves, sweeps, Newton iterations, Euler fallbacks),
        wall time, the energy books (eq 7 signed totals, film and external
        work, kinetic-energy change) and ``periodicity`` (largest change of
        e_t/e_b between the last two cycles over the clearance).

    Raises
    ------
    ModelError
        A step that neither BDF2 nor backward Euler could converge, or a
        film that collapses below ``h_floor``; the message gives the crank
        angle, the step and the reason.
    ModelInputError
        Bad settings or inputs.
    """
    s = _settings(settings)
    if not (_is_number(speed_rpm) and speed_rpm > 0):
        raise ModelInputError(f"speed_rpm = {speed_rpm!r}: expected a speed > 0")
    if not (_is_number(dt) and 0 < dt <= 1e-3):
        raise ModelInputError(f"dt = {dt!r} s: expected 0 < dt <= 1 ms")
    if not (_is_number(cycles) and float(cycles).is_integer() and cycles >= 1):
        raise ModelInputError(f"cycles = {cycles!r}: expected a whole number >= 1")
    grid = _grid(grid)
    wall0 = time.perf_counter()
    mech = PistonMechanics.from_spec(spec)
    pads = skirt_pads(spec, grid)
    temp = s["film_temperature"] or spec.operating.liner_temperature
    rheo = rheology(spec.lubricant, temp, piezoviscous=s["piezoviscous"], compressible=s["compressible"])
    film = SkirtFilm(pads, rheo, omega=s["omega"], p_cav=s["p_cav"], reynolds_tol=s["reynolds_tol"],
                     sensitivity_tol=s["sensitivity_tol"], max_sweeps=s["max_sweeps"], refresh=s["refresh"],
                     backend=s["backend"], cavitation=s["cavitation"])

    t, theta, n_rpm, alpha = _time_grid(spec, speed_rpm, pressure, dt, int(cycles), float(s["start_deg"]),
                                        s["max_steps"])
    kin = slider_crank(spec.geometry, theta, n_rpm, alpha)
    qs = quasi_static(spec, kin, pressure.at(theta))
    ext_all = mech.external(qs.side_force, qs.gas_force, kin.a, 0.0, 0.0)  # tilt term: external_stiffness
    u_mean_all = -0.5 * kin.v  # the liner slides at -v in the piston frame

    mass = mech.mass_matrix()
    n_steps = t.size - 1
    deg_per_step = 6.0 * float(np.mean(n_rpm)) * dt
    k_out = max(1, int(round(s["out_deg"] / deg_per_step)))
    out_idx = np.arange(0, n_steps + 1, k_out)
    n_out = out_idx.size
    rec = {name: np.zeros(n_out) for name in TRACE_COLUMNS if not name.startswith("predicted_signal")}
    pa_out = np.zeros((2, n_out))  # acoustic power, W, mean over each output interval
    v2_out = np.zeros((2, n_out))  # mean of sum v_v^2 over each output interval, m^2/s^2

    e = np.array(s["initial_state"][:2], dtype=float)
    v = np.array(s["initial_state"][2:], dtype=float)
    e_prev, v_prev = e.copy(), v.copy()
    film.start(e)
    h_now = [pad.h.copy() for pad in pads]
    film_p_prev = [np.zeros_like(pad.p) for pad in pads]
    forces_now = [(0.0, 0.0)] * 2
    acc_energy = np.zeros(2)
    acc_pa = np.zeros(2)
    acc_v2 = np.zeros(2)  # sum of v_v^2 dt of the radiating elements (impedance, eq 14)
    acoustics._structure_ratio(spec.structure)  # refuses bad structure data before the run
    area = pads[0].area
    book = {"film_energy_signed_j": np.zeros(2), "film_work_on_piston_j": 0.0, "external_work_j": 0.0}
    newton_total = 0
    fallbacks = 0
    gen = _generalised(mech)

    def record(j, n, u_vec):
        rec["time_s"][j] = t[n]
        rec["crank_deg"][j] = theta[n]
        rec["cycle"][j] = math.floor(theta[n] / 720.0)
        rec["gas_force_n"][j] = qs.gas_force[n]
        ft, fa = -forces_now[0][0], forces_now[1][0]  # magnitudes: the TS film pushes towards -z
        rec["f_hyd_ts_n"][j] = ft
        rec["f_hyd_ats_n"][j] = fa
        rec["side_force_n"][j] = ft - fa  # on the liner, + towards TS
        rec["e_t_m"][j], rec["e_b_m"][j] = e
        rec["e_t_dot_m_s"][j], rec["e_b_dot_m_s"][j] = u_vec
        rec["tilt_rad"][j] = (e[0] - e[1]) / mech.length
        interval = k_out * dt if n > 0 else dt
        for k, (pad, key) in enumerate(zip(pads, ("ts", "ats"))):
            i_min = np.unravel_index(np.argmin(h_now[k]), h_now[k].shape)
            rec[f"h_min_{key}_m"][j] = h_now[k][i_min]
            uu = u_vec[0] + (u_vec[1] - u_vec[0]) * pad.xi[i_min[0]] / pad.length
            rec[f"squeeze_velocity_{key}_m_s"][j] = pad.sign * uu * pad.cospsi[i_min[1]]  # -dh/dt, + approaching
            rec[f"energy_{key}_j"][j] = acc_energy[k]
            rec[f"impact_power_{key}_w"][j] = acc_energy[k] / interval
            pa_out[k, j] = acc_pa[k] / interval
            v2_out[k, j] = acc_v2[k] / interval

    record(0, 0, v)
    j_out = 1
    steps = range(1, n_steps + 1)
    if progress:
        from tqdm.auto import tqdm

        steps = tqdm(steps, total=n_steps, desc="transient EHL", leave=False)
    for n in steps:
        first = n == 1 or s["scheme"] == "euler"
        k_ext = mech.external_stiffness(kin.a[n])
        result = None
        for scheme in ("euler",) if first else ("bdf2", "euler"):
            if result is not None:
                fallbacks += 1
                film.restore()
            if scheme == "bdf2":
                film.begin_step(u_mean_all[n], 1.5 / dt, -2.0 / dt, 0.5 / dt)
            else:
                film.begin_step(u_mean_all[n], 1.0 / dt, -1.0 / dt, 0.0)
            result = implicit_step(film, scheme, dt, e, v, e_prev, v_prev, mass, ext_all[n], k_ext,
                                   tol=s["tol"], max_newton=s["max_newton"], h_floor=s["h_floor"])
            if result.ok:
                break
        if not result.ok:
            raise ModelError(
                f"transient EHL did not converge at crank angle {theta[n]:.3f} deg (step {n} of {n_steps}, "
                f"t = {t[n] * 1e3:.4f} ms): {result.reason}; try a smaller dt, a finer grid or a larger tol"
            )
        newton_total += result.iterations
        film.accept()
        p_old = film_p_prev
        h_old = h_now
        h_now = [pad.h.copy() for pad in pads]
        forces_new = [(i[0], i[1]) for i in film.info]
        # seed 004 eq 7 and eqs 8-13 per element between steps n-1 and n
        de = result.e - e
        for k, pad in enumerate(pads):
            w = acoustics.transferred_energy(p_old[k] * area, pad.p * area, h_old[k], h_now[k], squeezed_only=False)
            book["film_energy_signed_j"][k] += w.sum()
            w = np.maximum(w, 0.0)
            vel = np.where(w > 0, acoustics.impact_velocity(h_old[k], h_now[k], dt), 0.0)
            acc_energy[k] += w.sum()
            acc_v2[k] += float(np.sum(vel * vel)) * dt
            acc_pa[k] += float(acoustics.acoustic_power(vel, area, spec.structure, impact_power=w / dt).sum()) * dt
            book["film_work_on_piston_j"] += 0.5 * (gen @ (np.array(forces_now[k]) + np.array(forces_new[k]))) @ de
        q_x_old = ext_all[n - 1] + mech.external_stiffness(kin.a[n - 1]) @ e
        q_x_new = ext_all[n] + k_ext @ result.e
        book["external_work_j"] += 0.5 * (gen @ (q_x_old + q_x_new)) @ de
        film_p_prev = [pad.p.copy() for pad in pads]
        forces_now = forces_new
        e_prev, v_prev = e, v
        e, v = result.e, result.u
        if j_out < n_out and n == out_idx[j_out]:
            record(j_out, n, v)
            acc_energy[:] = 0.0
            acc_pa[:] = 0.0
            acc_v2[:] = 0.0
            j_out += 1

    # seed 004 eqs 15-16 per side; the predicted microphone signal
    distance = spec.structure.microphone_distance
    fs_out = 1.0 / (k_out * dt)
    for k, key in enumerate(("ts", "ats")):
        # eq 8 per side and interval, and the impedance for which eq 13 holds for the side (where no
        # element is capped at eta = 1): the mean of the elements' Z = F/v_v (eq 14) weighted by
        # v_v^2 dt, i.e. sum W / sum v_v^2 dt (eq 10)
        p_v = rec[f"impact_power_{key}_w"]
        radiating = (p_v > 0) & (pa_out[k] > 0)
        eta = np.full(n_out, np.nan)
        np.divide(pa_out[k], p_v, out=eta, where=radiating)
        rec[f"attenuation_{key}"] = eta
        z = np.full(n_out, np.nan)
        np.divide(p_v, v2_out[k], out=z, where=radiating)
        rec[f"impedance_{key}_n_s_m"] = z
        rec[f"lw_{key}_db"] = acoustics.sound_power_level(pa_out[k])
        rec[f"spl_{key}_db"] = acoustics.spl_at_distance(rec[f"lw_{key}_db"], distance, s["field_factor"])
        rec[f"predicted_signal_{key}"] = acoustics.predicted_signal(
            acoustics.mean_square_pressure(rec[f"spl_{key}_db"]), fs_out, modes_hz=s["signal_modes_hz"],
            damping=s["signal_damping"], seed=int(s["signal_seed"]) + k,
        )
    traces = {name: rec[name] for name in TRACE_COLUMNS}
    kinetic = 0.5 * v @ (gen @ mass) @ v - 0.5 * np.asarray(s["initial_state"][2:], float) @ (gen @ mass) @ np.asarray(
        s["initial_state"][2:], float)
    diag = {
        "steps": n_steps,
        "dt_s": dt,
        "output_every_steps": k_out,
        "output_sample_rate_hz": fs_out,
        "reynolds_solves": film.solves,
        "sor_sweeps": film.sweeps,
        "sensitivity_sweeps": film.sens_sweeps,
        "newton_iterations": newton_total,
        "euler_fallbacks": fallbacks,
        "wall_time_s": time.perf_counter() - wall0,
        "grid": tuple(grid),
        "omega": film.omega,
        "film_temperature_k": temp,
        "viscosity_pa_s": rheo.eta_t,
        "backend": s["backend"],
        "film_energy_signed_j": book["film_energy_signed_j"].tolist(),
        "film_work_on_piston_j": book["film_work_on_piston_j"],
        "external_work_j": book["external_work_j"],
        "kinetic_energy_change_j": float(kinetic),
    }
    diag["periodicity"] = _periodicity(traces, spec.piston.clearance)
    if diag["periodicity"] is not None and diag["periodicity"] > s["periodicity_tol"]:
        warnings.warn(
            f"transient EHL: the last two cycles differ by {diag['periodicity']:.3g} of the clearance "
            f"(tolerance {s['periodicity_tol']}); run more cycles", RuntimeWarning, stacklevel=2,
        )
    return TransientSolution(traces=traces, diagnostics=diag)


def _generalised(mech: PistonMechanics) -> np.ndarray:
    """Map (lateral force at the pin, moment about the pin) to the forces
    conjugate to (e_t, e_b): virtual work ``F de(a) + M dbeta``."""
    L, a = mech.length, mech.a
    return np.array([[1.0 - a / L, 1.0 / L], [a / L, -1.0 / L]])


def _periodicity(traces, clearance) -> float | None:
    """Largest difference of e_t, e_b between the last two complete cycles,
    as a fraction of the clearance (None with fewer than two cycles)."""
    th = traces["crank_deg"]
    last = math.floor(th[-1] / 720.0 + 1e-9)
    if th[-1] - 720.0 * last < 720.0 - 1.0:
        last -= 1
    if th[-1] < 720.0 * (last + 1) - 1.0:
        last -= 1
    first = last - 1
    lo = 720.0 * first
    if th[0] > lo + 1e-6 or last < 1:
        return None
    sel = (th >= 720.0 * last) & (th < 720.0 * (last + 1))
    if sel.sum() < 10:
        return None
    worst = 0.0
    for key in ("e_t_m", "e_b_m"):
        prev = np.interp(th[sel] - 720.0, th, traces[key])
        worst = max(worst, float(np.max(np.abs(traces[key][sel] - prev))))
    return worst / clearance


def run_transient(
    spec: EngineSpec,
    speed_rpm: float,
    pressure,
    *,
    dt: float = 5e-6,
    cycles: int = 3,
    grid: tuple[int, int] = (40, 20),
    progress: bool = False,
    **settings: Any,
) -> dict[str, np.ndarray]:
    """Transient EHL traces keyed by the traces column names (CONTRACTS).

    Same as :func:`solve_transient` (see there for the parameters), returning
    only ``solution.traces``.
    """
    return solve_transient(spec, speed_rpm, pressure, dt=dt, cycles=cycles, grid=grid, progress=progress,
                           **settings).traces
