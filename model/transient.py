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

Cycles and periodicity
----------------------
Every cycle has the same whole number of steps and of output samples (the
step is shortened to at most ``dt``), so consecutive cycles are sampled at
the same crank angles and compared sample by sample.  The run starts at rest
half a cycle early (``pre_roll_deg``) and integrates cycle after cycle until
the reported ones repeat their neighbours within ``periodicity_tol``
(:func:`solve_transient`, Notes).  Measured on the CRF450R at 3500 rpm the
motion forgets its start within one cycle (with tight solver tolerances the
mismatch falls 0.6, 1e-6, 3e-13 of the clearance from cycle to cycle); at
the default Newton ``tol`` it stops at a noise floor of about 2e-4 of the
clearance in position and 2e-3 (CRF450R) to 3e-2 (Ricardo Hydra) of
``C omega`` in velocity, which the default tolerance of 0.05 clears.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numba import njit

from model import acoustics
from model.errors import ModelError, ModelInputError, ModelWarning
from model.kinematics import angular_acceleration, crank_time, slider_crank
from model.lubricant import Rheology, _rho, rheology
from model.quasistatic import quasi_static
from model.reynolds import _check_cavitation, _jfo_psor, _linear_sor, _psor, optimal_omega, solve_reference
from model.settings import accepted, check_fields, from_mapping, is_number, is_whole, setting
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
    "TransientSettings",
    "transient_settings",
]

TRACE_COLUMNS = (
    "time_s",
    "crank_deg",
    "cycle",
    "side_force_n",
    "gas_force_n",
    "e_t_m",
    "e_b_m",
    "e_t_dot_m_s",
    "e_b_dot_m_s",
    "tilt_rad",
    "h_min_ts_m",
    "h_min_ats_m",
    "f_hyd_ts_n",
    "f_hyd_ats_n",
    "squeeze_velocity_ts_m_s",
    "squeeze_velocity_ats_m_s",
    "energy_ts_j",
    "energy_ats_j",
    "impact_power_ts_w",
    "impact_power_ats_w",
    "impedance_ts_n_s_m",
    "impedance_ats_n_s_m",
    "attenuation_ts",
    "attenuation_ats",
    "lw_ts_db",
    "lw_ats_db",
    "spl_ts_db",
    "spl_ats_db",
    "predicted_signal_ts",
    "predicted_signal_ats",
)


def _positive(v) -> bool:
    return is_number(v) and v > 0


def _positive_or_none(v) -> bool:
    return v is None or _positive(v)


def _whole_or_none(v) -> bool:
    return v is None or is_whole(v, 1)


def _run_in(v) -> bool:
    return v == "periodic" or is_whole(v, 0)


def _initial_state(v) -> bool:
    if isinstance(v, str):
        return v == "rest"
    if isinstance(v, (tuple, list, np.ndarray)):
        return len(v) == 4 and all(is_number(x) for x in v)
    return hasattr(v, "traces") or isinstance(v, Mapping) or hasattr(v, "columns")  # a previous run: _previous_run


def _numbers(v) -> bool:
    return isinstance(v, (tuple, list, np.ndarray)) and len(v) >= 1 and all(is_number(x) for x in v)


def _grid_ok(v) -> bool:
    return isinstance(v, (tuple, list, np.ndarray)) and len(v) == 2 and all(is_whole(g, 5) for g in v)


def _int_or_none(v):
    return None if v is None else int(v)


@dataclass(frozen=True)
class TransientSettings:
    """Settings of :func:`solve_transient`, checked when made.

    A bad value raises :class:`~model.errors.ModelInputError` naming the
    field, the value and what is accepted; :meth:`from_mapping` builds one
    from plain keys (``slapsig simulate --set KEY=VALUE``,
    ``model.simulation.simulate(settings={...})``) and refuses unknown ones.
    """

    dt: float = setting(5e-6, "a time step 0 < dt <= 1e-3 s (seed 004: 5 us)", lambda v: _positive(v) and v <= 1e-3)
    grid: tuple[int, int] = setting(
        (40, 20),
        "two whole numbers >= 5 (axial, circumferential nodes per pad), e.g. 40,20",
        _grid_ok,
        lambda v: (int(v[0]), int(v[1])),
    )
    start_deg: float = setting(0.0, "a crank angle, deg (0 = firing TDC): where t = 0", is_number)
    out_deg: float = setting(0.2, "an output resolution > 0 deg (a whole number of steps)", _positive)
    tol: float = setting(1e-3, "a Newton tolerance > 0 (residual over the acting forces)", _positive)
    max_newton: int = setting(12, "a whole number >= 1 of Newton iterations", lambda v: is_whole(v, 1), int)
    reynolds_tol: float = setting(1e-5, "an SOR tolerance > 0 (sum|dp| / sum|p| per sweep)", _positive)
    sensitivity_tol: float = setting(1e-3, "a tolerance > 0 of the linearised film problem", _positive)
    max_sweeps: int = setting(4000, "a whole number >= 1 of SOR sweeps", lambda v: is_whole(v, 1), int)
    refresh: int = setting(
        4, "a whole number >= 1 of sweeps between evaluations of the lubricant laws", lambda v: is_whole(v, 1), int
    )
    omega: float | None = setting(None, "an SOR factor > 0, or None for the optimum of the grid", _positive_or_none)
    piezoviscous: bool = setting(
        True, "true or false (Roelands, seed 004 eq 5)", lambda v: isinstance(v, (bool, np.bool_)), bool
    )
    compressible: bool = setting(
        True, "true or false (Dowson-Higginson, seed 004 eq 4)", lambda v: isinstance(v, (bool, np.bool_)), bool
    )
    film_temperature: float | None = setting(
        None, "a temperature > 0 K, or None for the liner temperature (seed 004 section 3)", _positive_or_none
    )
    cavitation: str = setting(
        "reynolds",
        "'reynolds' (Swift-Stieber) or 'jfo' (mass conserving, model.reynolds)",
        lambda v: v in ("reynolds", "jfo"),
    )
    p_cav: float = setting(0.0, "a cavitation pressure, Pa gauge (Swift-Stieber)", is_number)
    h_floor: float = setting(5e-8, "a film thickness > 0 m below which the film is contact", _positive)
    scheme: str = setting("bdf2", "'bdf2' or 'euler'", lambda v: v in ("bdf2", "euler"))
    field_factor: float = setting(2.0, "the field factor s0 of seed 004 eq 16 (2: hemispherical)", is_number)
    signal_modes_hz: tuple[float, ...] = setting(
        (700.0, 1300.0, 2100.0, 3000.0),
        "a list of numbers, Hz (CLI: comma-separated)",
        _numbers,
        lambda v: tuple(float(x) for x in v),
    )
    signal_damping: float = setting(0.08, "a damping ratio (a number)", is_number)
    signal_seed: int = setting(0, "a whole number >= 0", lambda v: is_whole(v, 0), int)
    backend: str = setting(
        "numba", "'numba' or 'reference' (numpy/scipy Reynolds, for benchmarks)", lambda v: v in ("numba", "reference")
    )
    periodicity_tol: float = setting(
        0.05, "a number > 0 (a fraction of the clearance: solve_transient, Notes)", _positive
    )
    run_in: int | str = setting(
        "periodic",
        "'periodic' or a whole number of cycles >= 0",
        _run_in,
        lambda v: v if v == "periodic" else int(v),
    )
    max_cycles: int | None = setting(
        None, "a whole number >= 1 of cycles, run-in included, or None for cycles + 8", _whole_or_none, _int_or_none
    )
    initial_state: Any = setting(
        "rest",
        "4 numbers e_t, e_b, e_t', e_b' (CLI: comma-separated), 'rest' or a previous transient run",
        _initial_state,
    )
    pre_roll_deg: float = setting(
        360.0,
        "an angle 0 <= deg < 720 before the first cycle of a start at rest",
        lambda v: is_number(v) and 0 <= v < 720,
    )
    max_steps: int | None = setting(
        None, "a whole number >= 1 of steps (a truncated run, no run-in), or None", _whole_or_none, _int_or_none
    )

    def __post_init__(self) -> None:
        check_fields(self, "transient")

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any] | None) -> TransientSettings:
        """From plain keys; unknown ones refused with the accepted list."""
        return from_mapping(cls, mapping, "transient")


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
            m=p.mass,
            m_pin=p.pin_mass + p.conrod_reciprocating_mass,
            inertia=p.inertia,
            length=p.skirt_length,
            a=p.pin_from_skirt_top,
            b=p.cog_from_skirt_top,
            d_cog=p.cog_offset,
            d_p=p.gas_force_offset,
        )

    def mass_matrix(self) -> np.ndarray:
        """Rows: lateral force, moment about the pin; columns: e_t'', e_b''."""
        m, mp, L, a, b, d = self.m, self.m_pin, self.length, self.a, self.b, self.d_cog
        j = self.inertia + m * d * d
        return np.array(
            [
                [m * (1 - b / L) + mp * (1 - a / L), m * b / L + mp * a / L],
                [j / L - m * (b - a) * (1 - b / L), -j / L - m * (b - a) * b / L],
            ]
        )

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
    if not _grid_ok(grid):
        raise ModelInputError(f"grid = {grid!r}: expected {accepted(TransientSettings)['grid']}")
    nx, ny = int(grid[0]), int(grid[1])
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
    common = dict(
        xi=xi,
        psi=psi,
        profile=profile,
        clearance=pis.clearance,
        length=L,
        radius=radius,
        dx=xi[1] - xi[0],
        dy=radius * (psi[1] - psi[0]),
        a_pin=pis.pin_from_skirt_top,
    )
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
def _pad_solve(
    p,
    coef,
    free,
    frac,
    h,
    ht,
    rh,
    xi,
    cospsi,
    prof,
    clearance,
    sign,
    length,
    a_pin,
    e_t,
    e_b,
    u_t,
    u_b,
    u_mean,
    c0,
    eta_t,
    k,
    z,
    p_r,
    rho0,
    ra,
    rb,
    dx,
    dy,
    omega,
    p_cav,
    tol,
    max_sweeps,
    refresh,
    jfo,
    theta,
):
    """Film, Reynolds solve (``rh``: density-rate history, or the content
    history for JFO) and the pad's (force, moment about the pin): the steps
    :func:`_pad_film`, the SOR kernel, :func:`_pad_load`."""
    hmin = _pad_film(h, ht, xi, cospsi, prof, clearance, sign, length, e_t, e_b, u_t, u_b)
    if hmin <= 0.0:
        return 0.0, 0.0, hmin, 0, np.inf, False
    if jfo:
        sweeps, change, ok = _jfo_psor(
            p,
            theta,
            coef,
            free,
            omega,
            tol,
            max_sweeps,
            refresh,
            h,
            rh,
            c0,
            dx,
            dy,
            u_mean,
            eta_t,
            k,
            z,
            p_r,
            rho0,
            ra,
            rb,
            frac,
        )
    else:
        sweeps, change, ok = _psor(
            p,
            coef,
            free,
            omega,
            p_cav,
            tol,
            max_sweeps,
            refresh,
            h,
            ht,
            rh,
            c0,
            dx,
            dy,
            u_mean,
            eta_t,
            k,
            z,
            p_r,
            rho0,
            ra,
            rb,
            frac,
        )
    f, m = _pad_load(p, xi, cospsi, sign, a_pin, dx, dy)
    return f, m, hmin, sweeps, change, ok


@njit(cache=True)
def _pad_film(h, ht, xi, cospsi, prof, clearance, sign, length, e_t, e_b, u_t, u_b):
    """Fill a pad's film thickness ``h`` (seed 004 eq 6, rigid skirt) and its
    rate ``ht`` for eccentricities ``e_t, e_b`` and their rates; returns the
    thinnest film."""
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
    return hmin


@njit(cache=True)
def _pad_load(p, xi, cospsi, sign, a_pin, dx, dy):
    """Lateral force of a pad's pressure on the piston and its moment about the pin."""
    nx, ny = p.shape
    f = 0.0
    m = 0.0
    for i in range(nx):
        fi = 0.0
        for j in range(ny):
            fi += p[i, j] * cospsi[j]
        fi *= -sign * dx * dy
        f += fi
        m += (a_pin - xi[i]) * fi
    return f, m


@njit(cache=True)
def _pad_sensitivity(
    s_t, s_b, coef, p, free, xi, cospsi, sign, length, a_pin, rho0, ra, rb, p_cav, dx, dy, omega, tol, max_sweeps
):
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

    def __init__(
        self,
        pads,
        rheo: Rheology,
        *,
        omega=None,
        p_cav=0.0,
        reynolds_tol=1e-5,
        sensitivity_tol=1e-3,
        max_sweeps=4000,
        refresh=4,
        backend="numba",
        cavitation="reynolds",
    ):
        self.jfo = _check_cavitation(cavitation, None, None, None, p_cav)  # the Reynolds solvers' own check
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
        return min(
            _pad_hmin(pad.xi, pad.cospsi, pad.profile, pad.clearance, pad.sign, pad.length, float(e[0]), float(e[1]))
            for pad in self.pads
        )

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
            self.rh = [w_now * cn + w_prev * cp for cn, cp in zip(self.content_now, self.content_prev, strict=True)]
        else:
            self.rh = [w_now * rn + w_prev * rp for rn, rp in zip(self.rho_now, self.rho_prev, strict=True)]
        # warm start extrapolated linearly from the last two time levels
        for pad, pn, pp, th in zip(self.pads, self.p_acc, self.p_acc_prev, self.theta_acc, strict=True):
            np.maximum(2.0 * pn - pp, self.p_cav, out=pad.p)
            pad.p[~pad.free] = 0.0
            pad.theta[:] = np.where(pad.p > 0.0, 1.0, th)

    def forces(self, e, u):
        """Total film (lateral force, moment about the pin), a force scale,
        and whether every Reynolds solve converged."""
        q = np.zeros(2)
        info = []
        for pad, r in zip(self.pads, self.rh, strict=True):
            if self.reference:
                res = self._reference_pad(pad, e, u, r)
            else:
                eta_t, k, z, p_r, rho0, ra, rb = self.rt
                res = _pad_solve(
                    pad.p,
                    pad.coef,
                    pad.free,
                    pad.frac,
                    pad.h,
                    pad.ht,
                    r,
                    pad.xi,
                    pad.cospsi,
                    pad.profile,
                    pad.clearance,
                    pad.sign,
                    pad.length,
                    pad.a_pin,
                    e[0],
                    e[1],
                    u[0],
                    u[1],
                    self.u_mean,
                    self.c0,
                    eta_t,
                    k,
                    z,
                    p_r,
                    rho0,
                    ra,
                    rb,
                    pad.dx,
                    pad.dy,
                    self.omega,
                    self.p_cav,
                    self.tol,
                    self.max_sweeps,
                    self.refresh,
                    self.jfo,
                    pad.theta,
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
            res = solve_reference(
                h,
                pad.dx,
                pad.dy,
                rheology=self.rheo,
                u_mean=self.u_mean,
                p0=pad.p,
                tol=self.tol,
                cavitation="jfo",
                theta0=pad.theta,
                content_rate=(self.c0, r),
            )
            pad.theta[:] = res.theta
        else:
            res = solve_reference(
                h,
                pad.dx,
                pad.dy,
                rheology=self.rheo,
                u_mean=self.u_mean,
                h_t=ht,
                density_rate=(self.c0, r),
                p0=pad.p,
                p_cav=self.p_cav,
                tol=self.tol,
            )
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
                for pad, (sp, st) in zip(self.pads, saved, strict=True):
                    pad.p[:] = sp
                    pad.theta[:] = st
                qk, _, _ = self.forces(e, np.asarray(u) + du)
                jac[:, k] = (qk - q0) / step
            for pad, (sp, st) in zip(self.pads, saved, strict=True):
                pad.p[:] = sp
                pad.theta[:] = st
            self.forces(e, u)
            return jac
        _, _, _, _, rho0, ra, rb = self.rt
        for pad in self.pads:
            j, n = _pad_sensitivity(
                pad.s_t,
                pad.s_b,
                pad.coef,
                pad.p,
                pad.free,
                pad.xi,
                pad.cospsi,
                pad.sign,
                pad.length,
                pad.a_pin,
                rho0,
                ra,
                rb,
                self.p_cav,
                pad.dx,
                pad.dy,
                self.omega,
                self.sens_tol,
                self.max_sweeps,
            )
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
        for pad, p, th in zip(self.pads, self.p_acc, self.theta_acc, strict=True):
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


def implicit_step(
    film,
    scheme: str,
    dt: float,
    e,
    v,
    e_prev,
    v_prev,
    mass,
    q_ext,
    k_ext,
    *,
    tol: float = 1e-3,
    max_newton: int = 12,
    h_floor: float = 5e-8,
) -> StepResult:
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
        scale = (
            max(
                float(np.max(np.abs(q_x) / film.row_scale)),
                film_scale,
                float(np.max(np.abs(inertia) / film.row_scale)),
                1.0,
            )
            * film.row_scale
        )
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
            reason = (
                f"Newton residual {np.max(np.abs(r) / scale):.2e} of the acting forces after {it} iterations "
                f"(tol {tol})"
            )
    return StepResult(False, reason=reason)


# --------------------------------------------------------------------------- cycles


@dataclass(frozen=True)
class _Forcing:
    """One engine cycle's prescribed axial motion and loads at its step
    times (step 0 = the cycle's start, the last = its end)."""

    t: np.ndarray  # s from the cycle's start
    theta: np.ndarray  # unwrapped crank angle, deg
    accel: np.ndarray  # piston axial acceleration, m/s^2
    gas: np.ndarray  # gas force, N
    ext: np.ndarray  # (steps + 1, 2) generalised external forces without the tilt term
    u_mean: np.ndarray  # entrainment speed, m/s
    dt: float

    @property
    def duration(self) -> float:
        return float(self.t[-1])


def _cycle_duration(pressure, speed_rpm: float, theta0: float) -> float:
    """Duration of the cycle starting at ``theta0``, s."""
    if pressure.speed_rpm is None:
        return 720.0 / (6.0 * speed_rpm)
    fine = theta0 + np.arange(14401) / 20.0
    return float(crank_time(fine, pressure.speed_at(fine))[-1])


def _forcing(spec, mech, pressure, speed_rpm: float, theta0: float, theta1: float, n_steps: int) -> _Forcing:
    """Crank angles ``theta0`` to ``theta1`` (a cycle or a part of one) in
    ``n_steps`` equal time steps: the slider-crank and the quasi-static loads."""
    if pressure.speed_rpm is None:
        dt = (theta1 - theta0) / (6.0 * speed_rpm) / n_steps
        t = np.arange(n_steps + 1) * dt
        theta = theta0 + (theta1 - theta0) * np.arange(n_steps + 1) / n_steps
        theta[-1] = theta1
        n_rpm = np.full(t.shape, float(speed_rpm))
        alpha = np.zeros(t.shape)
    else:
        # measured speed: theta(t) from t(theta) = int dtheta / omega (crank_time); the 2 deg margins keep
        # the acceleration's differences central at the ends
        fine = theta0 + np.arange(-40, math.ceil((theta1 - theta0) * 20.0) + 41) / 20.0
        n_fine = pressure.speed_at(fine)
        t_fine = crank_time(fine, n_fine)
        t_fine = t_fine - t_fine[40]
        duration = float(np.interp(theta1, fine, t_fine))
        dt = duration / n_steps
        t = np.arange(n_steps + 1) * dt
        t[-1] = duration
        theta = np.interp(t, t_fine, fine)
        theta[0], theta[-1] = theta0, theta1
        n_rpm = pressure.speed_at(theta)
        alpha = np.interp(theta, fine, angular_acceleration(fine, n_fine))
    kin = slider_crank(spec.geometry, theta, n_rpm, alpha)
    qs = quasi_static(spec, kin, pressure.at(theta))
    ext = mech.external(qs.side_force, qs.gas_force, kin.a, 0.0, 0.0)  # tilt term: external_stiffness
    # entrainment speed U_av: half the sliding velocity, the liner's -v in the piston frame (seed 004 eq 3)
    return _Forcing(t=t, theta=theta, accel=kin.a, gas=qs.gas_force, ext=ext, u_mean=-0.5 * kin.v, dt=dt)


#: Trace columns recorded at every output sample (the acoustic ones follow from them).
_STEP_COLUMNS = tuple(
    c for c in TRACE_COLUMNS if not c.startswith(("predicted_signal", "attenuation", "impedance", "lw_", "spl_"))
)
_STATE_COLUMNS = ("e_t_m", "e_b_m", "e_t_dot_m_s", "e_b_dot_m_s")


@dataclass
class _CycleRecord:
    """Output samples of one integrated cycle at its steps ``k_out, 2 k_out,
    ... `` (the cycle's end included, its start not: that is the previous
    cycle's end), the eq 7 books of its steps and its closing kinetic energy."""

    rec: dict[str, np.ndarray]
    pa: np.ndarray  # (2, n) acoustic power, W, mean over each output interval
    v2: np.ndarray  # (2, n) mean of sum v_v^2 over each output interval, m^2/s^2
    book: dict[str, Any]
    kinetic_end: float
    theta0: float  # crank angle of the cycle's start (its forcing's labels)
    duration: float
    complete: bool

    @property
    def phase(self) -> np.ndarray:
        return self.rec["crank_deg"] - self.theta0


class _Integrator:
    """Steps the piston through one engine cycle after another; the state,
    the films and the output accumulators carry over from cycle to cycle."""

    def __init__(self, spec, mech, pads, film, s, state, k_out, bar=None):
        self.spec, self.mech, self.pads, self.film, self.s = spec, mech, pads, film, s
        self.k_out = k_out
        self.bar = bar
        self.mass = mech.mass_matrix()
        self.gen = _generalised(mech)
        self.area = pads[0].area
        self.e = np.array(state[:2], dtype=float)
        self.v = np.array(state[2:], dtype=float)
        self.e_prev, self.v_prev = self.e.copy(), self.v.copy()
        self.dt_prev: float | None = None  # no step yet: the first is backward Euler
        film.start(self.e)
        self.h_now = [pad.h.copy() for pad in pads]
        self.p_prev = [np.zeros_like(pad.p) for pad in pads]
        self.forces_now = [(0.0, 0.0)] * 2
        self.acc = np.zeros((3, 2))  # since the last output sample: eq 7 energy, acoustic energy, sum v_v^2 dt
        self.newton = 0
        self.fallbacks = 0
        self.steps = 0
        self.cycles = 0
        self.t_run = 0.0

    def kinetic(self) -> float:
        return float(0.5 * self.v @ (self.gen @ self.mass) @ self.v)

    def _sample(self, rec, pa, v2, j, f: _Forcing, n: int, interval: float) -> None:
        e, u = self.e, self.v
        rec["time_s"][j] = f.t[n]
        rec["crank_deg"][j] = f.theta[n]
        rec["gas_force_n"][j] = f.gas[n]
        ft, fa = -self.forces_now[0][0], self.forces_now[1][0]  # magnitudes: the TS film pushes towards -z
        rec["f_hyd_ts_n"][j] = ft
        rec["f_hyd_ats_n"][j] = fa
        rec["side_force_n"][j] = ft - fa  # on the liner, + towards TS
        rec["e_t_m"][j], rec["e_b_m"][j] = e
        rec["e_t_dot_m_s"][j], rec["e_b_dot_m_s"][j] = u
        rec["tilt_rad"][j] = (e[0] - e[1]) / self.mech.length
        for k, (pad, key) in enumerate(zip(self.pads, ("ts", "ats"), strict=True)):
            h = self.h_now[k]
            i_min = np.unravel_index(np.argmin(h), h.shape)
            rec[f"h_min_{key}_m"][j] = h[i_min]
            uu = u[0] + (u[1] - u[0]) * pad.xi[i_min[0]] / pad.length
            rec[f"squeeze_velocity_{key}_m_s"][j] = pad.sign * uu * pad.cospsi[i_min[1]]  # -dh/dt, + approaching
            rec[f"energy_{key}_j"][j] = self.acc[0, k]
            rec[f"impact_power_{key}_w"][j] = self.acc[0, k] / interval
            pa[k, j] = self.acc[1, k] / interval
            v2[k, j] = self.acc[2, k] / interval
        self.acc[:] = 0.0

    def initial(self, f: _Forcing) -> _CycleRecord:
        """The one sample of the initial state (no interval: energies 0)."""
        rec = {name: np.zeros(1) for name in _STEP_COLUMNS}
        pa, v2 = np.zeros((2, 1)), np.zeros((2, 1))
        self._sample(rec, pa, v2, 0, f, 0, f.dt)
        return _CycleRecord(rec, pa, v2, _empty_book(), self.kinetic(), float(f.theta[0]), 0.0, False)

    def cycle(self, f: _Forcing, stop: int | None = None) -> _CycleRecord:
        """Integrate the cycle ``f`` (its first ``stop`` steps only, if given)."""
        s, mech, film, pads = self.s, self.mech, self.film, self.pads
        n_cycle = f.t.size - 1
        stop = n_cycle if stop is None else min(int(stop), n_cycle)
        n_rec = stop // self.k_out
        rec = {name: np.zeros(n_rec) for name in _STEP_COLUMNS}
        pa, v2 = np.zeros((2, n_rec)), np.zeros((2, n_rec))
        book = _empty_book()
        dt = f.dt
        interval = self.k_out * dt
        whole = abs(f.theta[-1] - f.theta[0] - 720.0) < 1e-6  # a cycle, not a pre-roll
        structure = self.spec.structure
        for n in range(1, stop + 1):
            # backward Euler to start, and where the step changes (cycles of different durations)
            first = self.dt_prev is None or s.scheme == "euler" or abs(dt - self.dt_prev) > 1e-9 * dt
            k_ext = mech.external_stiffness(f.accel[n])
            result = None
            for scheme in ("euler",) if first else ("bdf2", "euler"):
                if result is not None:
                    self.fallbacks += 1
                    film.restore()
                if scheme == "bdf2":
                    film.begin_step(f.u_mean[n], 1.5 / dt, -2.0 / dt, 0.5 / dt)
                else:
                    film.begin_step(f.u_mean[n], 1.0 / dt, -1.0 / dt, 0.0)
                result = implicit_step(
                    film,
                    scheme,
                    dt,
                    self.e,
                    self.v,
                    self.e_prev,
                    self.v_prev,
                    self.mass,
                    f.ext[n],
                    k_ext,
                    tol=s.tol,
                    max_newton=s.max_newton,
                    h_floor=s.h_floor,
                )
                if result.ok:
                    break
            if result is None:  # not reached: each scheme tuple above holds at least one scheme
                raise ModelError("transient EHL: no time-stepping scheme was tried")
            if not result.ok or result.e is None or result.u is None:  # implicit_step sets e, u when ok
                where = f"cycle {self.cycles + 1} of the run" if whole else "the pre-roll"
                raise ModelError(
                    f"transient EHL did not converge at crank angle {f.theta[n]:.3f} deg (step {n} of {n_cycle} "
                    f"of {where}, t = {(self.t_run + f.t[n]) * 1e3:.4f} ms into the run): {result.reason}; "
                    "try a smaller dt, a finer grid or a larger tol"
                )
            self.newton += result.iterations
            film.accept()
            h_old, self.h_now = self.h_now, [pad.h.copy() for pad in pads]
            forces_new = [(i[0], i[1]) for i in film.info]
            # seed 004 eq 7 and eqs 8-13 per element between steps n-1 and n
            de = result.e - self.e
            for k, pad in enumerate(pads):
                w = acoustics.transferred_energy(
                    self.p_prev[k] * self.area, pad.p * self.area, h_old[k], self.h_now[k], squeezed_only=False
                )
                book["film_energy_signed_j"][k] += w.sum()
                w = np.maximum(w, 0.0)
                vel = np.where(w > 0, acoustics.impact_velocity(h_old[k], self.h_now[k], dt), 0.0)
                self.acc[0, k] += w.sum()
                self.acc[2, k] += float(np.sum(vel * vel)) * dt
                self.acc[1, k] += (
                    float(acoustics.acoustic_power(vel, self.area, structure, impact_power=w / dt).sum()) * dt
                )
                book["film_work_on_piston_j"] += (
                    0.5 * (self.gen @ (np.array(self.forces_now[k]) + np.array(forces_new[k]))) @ de
                )
            q_x_old = f.ext[n - 1] + mech.external_stiffness(f.accel[n - 1]) @ self.e
            q_x_new = f.ext[n] + k_ext @ result.e
            book["external_work_j"] += 0.5 * (self.gen @ (q_x_old + q_x_new)) @ de
            self.p_prev = [pad.p.copy() for pad in pads]
            self.forces_now = forces_new
            self.e_prev, self.v_prev = self.e, self.v
            self.e, self.v = result.e, result.u
            self.dt_prev = dt
            if n % self.k_out == 0:
                self._sample(rec, pa, v2, n // self.k_out - 1, f, n, interval)
            if self.bar is not None:
                self.bar.update()
        self.steps += stop
        self.cycles += whole
        self.t_run += f.t[stop]
        return _CycleRecord(
            rec, pa, v2, book, self.kinetic(), float(f.theta[0]), float(f.t[stop]), whole and stop == n_cycle
        )


def _empty_book() -> dict[str, Any]:
    return {"film_energy_signed_j": np.zeros(2), "film_work_on_piston_j": 0.0, "external_work_j": 0.0}


def _mismatch(prev: _CycleRecord | None, cur: _CycleRecord, clearance: float, omega: float):
    """(positions, velocities) of ``cur`` against ``prev`` at the same
    crank-angle phases: the largest |d e_t|, |d e_b| over the clearance and
    |d e_t'|, |d e_b'| over clearance x crank angular speed; None when there
    is nothing complete to compare."""
    if prev is None or not (prev.complete and cur.complete):
        return None
    same = prev.phase.size == cur.phase.size and np.allclose(prev.phase, cur.phase, rtol=0.0, atol=1e-6)
    out = []
    for keys, scale in ((_STATE_COLUMNS[:2], clearance), (_STATE_COLUMNS[2:], clearance * omega)):
        worst = 0.0
        for key in keys:
            # cycles of different speed traces: the previous cycle interpolated at this one's phases
            ref = prev.rec[key] if same else np.interp(cur.phase, prev.phase, prev.rec[key])
            worst = max(worst, float(np.max(np.abs(cur.rec[key] - ref))))
        out.append(worst / scale)
    return tuple(out)


def _previous_run(value, start_deg: float) -> tuple[tuple[float, float, float, float], _CycleRecord | None]:
    """Final state of a previous run (a TransientSolution, a transient
    SimulationResult or their traces) and its last complete cycle as a
    record to compare the first cycle of this run with."""
    tr = value.traces if hasattr(value, "traces") else value
    try:
        th = np.asarray(tr["crank_deg"], dtype=float)
        cols = {k: np.asarray(tr[k], dtype=float) for k in _STATE_COLUMNS}
    except (KeyError, TypeError, IndexError, ValueError):
        raise ModelInputError(
            f"initial_state {type(value).__name__}: expected 4 numbers (e_t, e_b, e_t', e_b'), 'rest' or a "
            f"previous transient run (its traces with crank_deg, {', '.join(_STATE_COLUMNS)})"
        ) from None
    if th.size < 2 or not all(np.isfinite(c[-1]) for c in cols.values()):
        raise ModelInputError("initial_state: the previous run has no final state (fewer than 2 samples or NaN)")
    off = (th[-1] - start_deg) % 720.0
    if min(off, 720.0 - off) > 1e-6:
        raise ModelInputError(
            f"initial_state: the previous run ends at crank angle {th[-1]:.6g} deg, not at this run's start "
            f"(start_deg = {start_deg:g} deg, modulo 720); give its state as 4 numbers to start from it anyway"
        )
    e_t, e_b, e_t_dot, e_b_dot = (float(cols[k][-1]) for k in _STATE_COLUMNS)
    state = (e_t, e_b, e_t_dot, e_b_dot)
    sel = th > th[-1] - 720.0 + 1e-6
    if th[0] > th[-1] - 720.0 + 1e-6:  # shorter than a cycle: nothing to compare with
        return state, None
    rec = {k: v[sel] for k, v in cols.items()}
    rec["crank_deg"] = th[sel]
    return state, _CycleRecord(
        rec, np.zeros((2, 0)), np.zeros((2, 0)), _empty_book(), 0.0, float(th[-1] - 720.0), 0.0, True
    )


def _steps_per_cycle(durations: list[float], dt: float, out_deg: float) -> tuple[int, int]:
    """(steps per cycle, steps per output sample): a whole number of output
    samples per cycle, so that every cycle is sampled at the same crank
    angles, with steps no longer than ``dt`` in the longest cycle."""
    t_mean = float(np.mean(durations))
    deg_per_step = 720.0 * dt / t_mean
    k_out = max(1, round(out_deg / deg_per_step))
    n_out = math.ceil(max(durations) / (k_out * dt) - 1e-9)
    return n_out * k_out, k_out


def transient_settings(settings: TransientSettings | Mapping[str, Any] | None = None, **overrides: Any):
    """A :class:`TransientSettings` from a settings object or mapping and
    keyword overrides (the edge where plain keys become the dataclass)."""
    if isinstance(settings, TransientSettings):
        return replace(settings, **overrides) if overrides else settings
    if settings is not None and not isinstance(settings, Mapping):
        raise ModelInputError(
            f"transient settings {type(settings).__name__}: expected a TransientSettings or a mapping of its fields"
        )
    return TransientSettings.from_mapping({**(settings or {}), **overrides})


def solve_transient(
    spec: EngineSpec,
    speed_rpm: float,
    pressure,
    *,
    settings: TransientSettings | Mapping[str, Any] | None = None,
    cycles: int = 3,
    progress: bool = False,
    **overrides: Any,
) -> TransientSolution:
    """Run the transient EHL model until its motion repeats and return the
    traces of the last cycles and diagnostics.

    Parameters
    ----------
    spec : EngineSpec
    speed_rpm : float
        Crank speed (used when the pressure trace carries no speed).
    pressure : model.cylinder_pressure.PressureTrace
        Absolute cylinder pressure; reported cycle k uses its cycle k
        modulo its number of cycles (run-in cycles: their mean, see below).
    settings : TransientSettings or mapping, optional
        :class:`TransientSettings` (or a mapping of its fields); among them
        ``dt``, the largest time step, s (seed 004: 5 us), shortened to a
        whole number of output samples per cycle (``diagnostics["dt_s"]``),
        and ``grid``, the nodes per pad (axial, circumferential).
    cycles : int
        Engine cycles reported (seed 004: three), after the run-in.
    progress : bool
        Show a tqdm progress bar.
    **overrides
        Fields of :class:`TransientSettings` replacing those of ``settings``
        (e.g. ``dt=1e-5, grid=(12, 8)``).

    Notes
    -----
    *Periodicity.*  The mismatch of a cycle is the largest difference of
    its state from the previous cycle's at the same output crank angles:
    ``max(|de_t|, |de_b|) / C`` for the positions and ``max(|de_t'|,
    |de_b'|) / (C omega)`` for the velocities (``C`` the clearance,
    ``omega`` the mean crank angular speed: the velocity that crosses the
    clearance in one radian), the larger of the two compared with
    ``periodicity_tol``.  With ``run_in="periodic"`` (default) cycles are
    integrated one after another until the last ``cycles`` of them repeat
    each other: every one but the first matches the one before it (so the
    last matches its predecessor and the first its successor; a single
    reported cycle matches the run-in cycle before it).  Those are
    reported, relabelled to start at ``start_deg`` and t = 0; the ones
    before are the run-in.  Not periodic within ``max_cycles`` cycles
    (run-in included, the pre-roll not; default ``cycles + 8``):
    :class:`~model.errors.ModelError`.  With a trace of
    several pressure cycles (cycle-to-cycle variation is physical and never
    repeats) the run-in uses the trace's mean cycle until one cycle matches
    its predecessor, and the ``cycles`` reported cycles follow with the
    trace itself; their mismatches are recorded, not tested.  With
    ``run_in=R`` (a whole number) exactly ``R`` run-in cycles (after the
    pre-roll) precede the reported ones, and the same comparisons, failed,
    are a :class:`RuntimeWarning` instead of an error; ``max_steps``
    implies ``run_in=0`` and no pre-roll.  Measured noise floors and the
    choice of the default tolerance: module docstring.

    *Initial state.*  ``initial_state``: ``"rest"`` (default: centred at
    rest ``pre_roll_deg`` = 360 deg before the first cycle, at gas-exchange
    TDC, where the side force is small: measured, the CRF450R then reaches
    its periodic motion by firing TDC and saves a cycle of run-in); 4
    numbers ``(e_t, e_b, e_t', e_b')`` at ``start_deg`` (``(0, 0, 0, 0)``:
    the centred start of seed 004); or a previous run
    (a :class:`TransientSolution`, a transient ``SimulationResult``, or
    their traces) ending at this run's start angle: it starts from that
    run's final state and its last cycle is the predecessor the first
    cycle here is compared with, so a continuation (or a close point of a
    sweep) needs no run-in.

    Returns
    -------
    TransientSolution
        ``traces`` (every ``out_deg`` of crank angle, uniform in time within
        a cycle, the reported cycles and the sample closing the last one):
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
        over the whole run (steps, Reynolds solves, sweeps, Newton
        iterations, Euler fallbacks), wall time, the energy books of the
        reported cycles (eq 7 signed totals, film and external work,
        kinetic-energy change), ``final_state`` and ``periodicity``: the
        tolerance, whether it was ``reached`` (None: not assessed),
        ``cycles_run``, ``run_in_cycles``, ``last`` (the last cycle's
        mismatch) and ``per_cycle`` (each integrated cycle, numbered like
        the reported ones so that run-in cycles are negative, with its
        ``mismatch``, ``position`` and ``velocity`` parts).

    Raises
    ------
    ModelError
        A step that neither BDF2 nor backward Euler could converge, or a
        film that collapses below ``h_floor`` (the message gives the crank
        angle, the step and the reason); motion not periodic within
        ``max_cycles``.
    ModelInputError
        Bad settings or inputs.
    """
    s = transient_settings(settings, **overrides)
    if not (is_number(speed_rpm) and speed_rpm > 0):
        raise ModelInputError(f"speed_rpm = {speed_rpm!r}: expected a speed > 0")
    if not is_whole(cycles, 1):
        raise ModelInputError(f"cycles = {cycles!r}: expected a whole number >= 1")
    wall0 = time.perf_counter()
    plan = _plan(spec, speed_rpm, pressure, s, int(cycles))
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=plan.total_steps, desc="transient EHL", leave=False)
    integ = _Integrator(spec, plan.mech, plan.pads, plan.film, s, plan.state, plan.k_out, bar)
    run = _CycleRun(plan, integ, bar)
    first = integ.initial(plan.f_pre or plan.f_run_in)
    try:
        report = run.until_reported()
    finally:
        if bar is not None:
            bar.close()
    history = run.history
    n_run_in = len(history) - len(report)
    before = history[n_run_in - 1][0] if n_run_in > 0 else first
    traces = _reported_traces(spec, s, plan, report, before)
    periodicity = _periodicity(plan, history, report, n_run_in)
    diag = _diagnostics(s, plan, integ, report, before, wall0, periodicity)
    if periodicity["reached"] is False and not plan.periodic:
        _warn_not_periodic(plan, history, report, n_run_in, periodicity)
    return TransientSolution(traces=traces, diagnostics=diag)


@dataclass
class _Plan:
    """What a run is set up with: the model's parts, the initial state, the
    run-in rule and the forcing of its cycles (from :func:`_plan`)."""

    spec: EngineSpec
    speed_rpm: float
    pressure: Any
    n_report: int
    grid: tuple[int, int]
    mech: PistonMechanics
    pads: tuple[SkirtPad, SkirtPad]
    temp: float
    rheo: Rheology
    film: SkirtFilm
    state: tuple[float, float, float, float]
    reference: _CycleRecord | None
    init_kind: str
    max_steps: int | None
    run_in: int | str
    periodic: bool
    fixed_run_in: int  # run-in cycles of run_in = N; 0 with 'periodic' (run until the cycles repeat)
    multi: bool
    max_cycles: int
    tol: float
    clearance: float
    start_deg: float
    n_cycle: int
    k_out: int
    f_run_in: _Forcing
    omega: float
    n_pre: int
    f_pre: _Forcing | None
    total_steps: int

    @property
    def window(self) -> int:
        """Reported cycles each matching its neighbour (single-cycle forcing:
        the first the second, ..., the last the one before it; a single one
        the run-in cycle before it)."""
        return max(self.n_report - 1, 1)

    def trace_cycle(self, k: int) -> _Forcing:
        """Reported cycle ``k`` with the pressure trace's own cycle (cycle-to-cycle variation)."""
        return _forcing(
            self.spec,
            self.mech,
            self.pressure,
            self.speed_rpm,
            self.start_deg + 720.0 * k,
            self.start_deg + 720.0 * (k + 1),
            self.n_cycle,
        )


def _initial(init, start_deg: float) -> tuple[tuple[float, float, float, float], _CycleRecord | None, str]:
    """The initial state of ``initial_state``, the record to compare the
    first cycle with (a previous run's last cycle) and the kind of start."""
    if isinstance(init, str):
        return (0.0, 0.0, 0.0, 0.0), None, "rest"
    if isinstance(init, (tuple, list, np.ndarray)):
        e_t, e_b, e_t_dot, e_b_dot = (float(x) for x in init)  # 4 numbers (TransientSettings checks)
        return (e_t, e_b, e_t_dot, e_b_dot), None, "given"
    state, reference = _previous_run(init, start_deg)
    return state, reference, "previous run"


def _plan(spec: EngineSpec, speed_rpm: float, pressure, s: TransientSettings, n_report: int) -> _Plan:
    """Set a run up: mechanics, pads, lubricant and films; the initial state
    and run-in rule; the steps per cycle and the forcing of the run-in
    cycle and of the pre-roll."""
    dt, grid = s.dt, s.grid
    start_deg = float(s.start_deg)
    mech = PistonMechanics.from_spec(spec)
    pads = skirt_pads(spec, grid)
    temp = s.film_temperature or spec.operating.liner_temperature
    rheo = rheology(spec.lubricant, temp, piezoviscous=s.piezoviscous, compressible=s.compressible)
    film = SkirtFilm(
        pads,
        rheo,
        omega=s.omega,
        p_cav=s.p_cav,
        reynolds_tol=s.reynolds_tol,
        sensitivity_tol=s.sensitivity_tol,
        max_sweeps=s.max_sweeps,
        refresh=s.refresh,
        backend=s.backend,
        cavitation=s.cavitation,
    )
    acoustics._structure_ratio(spec.structure)  # refuses bad structure data before the run

    state, reference, init_kind = _initial(s.initial_state, start_deg)
    max_steps = s.max_steps
    run_in = 0 if (max_steps is not None and s.run_in == "periodic") else s.run_in
    if max_steps is not None and run_in != 0:
        raise ModelInputError(
            f"max_steps = {max_steps} truncates a run from its initial state: it needs run_in = 0, not {run_in!r}"
        )
    periodic = run_in == "periodic"
    fixed_run_in = run_in if isinstance(run_in, int) else 0
    multi = pressure.n_cycles > 1  # cycle-to-cycle variation: run-in with the mean cycle, then the trace
    max_cycles = n_report + 8 if s.max_cycles is None else int(s.max_cycles)
    if multi:
        least = n_report + (1 if reference is not None else 2)
    else:
        least = n_report if (n_report >= 2 or reference is not None) else 2
    if periodic and max_cycles < least:
        raise ModelInputError(
            f"max_cycles = {max_cycles} with cycles = {n_report}: too few to compare a cycle with the one before; "
            f"expected max_cycles >= {least}"
        )

    run_in_trace = pressure.mean() if multi else pressure
    durations = [_cycle_duration(run_in_trace, speed_rpm, start_deg)]
    if multi and pressure.speed_rpm is not None:
        durations += [
            _cycle_duration(pressure, speed_rpm, start_deg + 720.0 * k) for k in range(min(n_report, pressure.n_cycles))
        ]
    n_cycle, k_out = _steps_per_cycle(durations, dt, s.out_deg)
    f_run_in = _forcing(spec, mech, run_in_trace, speed_rpm, start_deg, start_deg + 720.0, n_cycle)
    omega = 4.0 * math.pi / f_run_in.duration  # mean crank angular speed, rad/s (two revolutions a cycle)
    # a start at rest begins pre_roll_deg before the first cycle (a whole number of steps)
    n_pre = round(s.pre_roll_deg / 720.0 * n_cycle) if (init_kind == "rest" and max_steps is None) else 0
    f_pre = None
    if n_pre:
        f_pre = _forcing(spec, mech, run_in_trace, speed_rpm, start_deg - 720.0 * n_pre / n_cycle, start_deg, n_pre)

    # steps a run needs at least (the progress bar grows when more are needed)
    if periodic:
        expected = n_report + (1 if n_report == 1 else 0) + (0 if (n_pre or reference is not None) else 1)
        expected += 1 if multi else 0
    else:
        expected = fixed_run_in + n_report
    total_steps = n_pre + expected * n_cycle if max_steps is None else min(int(max_steps), expected * n_cycle)
    return _Plan(
        spec=spec,
        speed_rpm=speed_rpm,
        pressure=pressure,
        n_report=n_report,
        grid=grid,
        mech=mech,
        pads=pads,
        temp=temp,
        rheo=rheo,
        film=film,
        state=state,
        reference=reference,
        init_kind=init_kind,
        max_steps=max_steps,
        run_in=run_in,
        periodic=periodic,
        fixed_run_in=fixed_run_in,
        multi=multi,
        max_cycles=max_cycles,
        tol=float(s.periodicity_tol),
        clearance=spec.piston.clearance,
        start_deg=start_deg,
        n_cycle=n_cycle,
        k_out=k_out,
        f_run_in=f_run_in,
        omega=omega,
        n_pre=n_pre,
        f_pre=f_pre,
        total_steps=total_steps,
    )


class _CycleRun:
    """Cycles integrated one after another, each compared with the one
    before (or the previous run's last), until the run-in rule of the plan
    has its reported cycles."""

    def __init__(self, plan: _Plan, integ: _Integrator, bar=None):
        self.plan, self.integ, self.bar = plan, integ, bar
        self.history: list[tuple[_CycleRecord, tuple | None]] = []  # every integrated cycle and its mismatch

    def cycle(self, f: _Forcing, stop: int | None = None) -> _CycleRecord:
        """Integrate one cycle (its first ``stop`` steps) and record its mismatch."""
        prev = self.history[-1][0] if self.history else self.plan.reference
        need = self.integ.steps + (f.t.size - 1 if stop is None else stop)
        bar = self.bar
        if bar is not None and need > bar.total:
            bar.total = need
            bar.refresh()
        rec = self.integ.cycle(f, stop)
        m = _mismatch(prev, rec, self.plan.clearance, self.plan.omega)
        self.history.append((rec, m))
        if bar is not None and m is not None:
            bar.set_postfix_str(f"mismatch {max(m):.2g}")
        return rec

    def full(self) -> int:
        """Complete cycles integrated."""
        return sum(r.complete for r, _ in self.history)

    def matched(self, window: int) -> bool:
        """The last ``window`` cycles each within the tolerance of the one before."""
        last = [m for _, m in self.history[-window:]]
        return len(last) == window and all(m is not None and max(m) <= self.plan.tol for m in last)

    def not_periodic(self) -> ModelError:
        ms = [f"{max(m):.2g}" if m is not None else "-" for r, m in self.history if r.complete]
        m = self.history[-1][1]
        parts = f" (positions {m[0]:.2g}, velocities {m[1]:.2g})" if m is not None else ""
        return ModelError(
            f"transient EHL: the motion is not periodic after {self.full()} cycles (max_cycles = "
            f"{self.plan.max_cycles}): the last cycle differs from the one before by "
            f"{max(m) if m else float('nan'):.2g}{parts} (mismatch per cycle: {', '.join(ms)}), tolerance "
            f"periodicity_tol = {self.plan.tol:g}; raise max_cycles or periodicity_tol, or give a fixed run-in "
            "(run_in = N cycles: a warning instead)"
        )

    def until_reported(self) -> list[_CycleRecord]:
        """Run the plan; return the reported cycles' records."""
        plan = self.plan
        n_report = plan.n_report
        if plan.max_steps is not None:  # a truncated run from the initial state (tests, benchmarks)
            remaining = int(plan.max_steps)
            k = 0
            while remaining > 0 and k < n_report:
                f = plan.f_run_in if not plan.multi else plan.trace_cycle(k)
                self.cycle(f, min(remaining, plan.n_cycle))
                remaining -= plan.n_cycle
                k += 1
            return [r for r, _ in self.history]
        if plan.f_pre is not None:
            self.cycle(plan.f_pre)
        if plan.multi:
            while not (self.matched(1) if plan.periodic else self.full() >= plan.fixed_run_in):
                if plan.periodic and self.full() >= plan.max_cycles - n_report:
                    raise self.not_periodic()
                self.cycle(plan.f_run_in)
            return [self.cycle(plan.trace_cycle(k)) for k in range(n_report)]
        while True:
            self.cycle(plan.f_run_in)
            if plan.periodic:
                if self.full() >= n_report and self.matched(plan.window):
                    break
                if self.full() >= plan.max_cycles:
                    raise self.not_periodic()
            elif self.full() >= plan.fixed_run_in + n_report:
                break
        return [r for r, _ in self.history[-n_report:]]


def _reported_traces(
    spec: EngineSpec, s: TransientSettings, plan: _Plan, report: list[_CycleRecord], before: _CycleRecord
) -> dict[str, np.ndarray]:
    """The reported cycles' samples relabelled (the first starting at
    ``start_deg`` and t = 0, opened by the closing sample of the cycle
    before), with the acoustic columns of seed 004 eqs 8-16."""
    start_deg = plan.start_deg
    pieces = [_relabel(before, -1, start_deg, 0.0, last_only=True)]
    t0 = 0.0
    for j, r in enumerate(report):
        pieces.append(_relabel(r, j, start_deg, t0))
        t0 += r.duration
    rec = {name: np.concatenate([p[name] for p in pieces]) for name in _STEP_COLUMNS}
    rec["cycle"] = np.floor(rec["crank_deg"] / 720.0 + 1e-9)
    pa_out = np.concatenate([before.pa[:, -1:]] + [r.pa for r in report], axis=1)
    v2_out = np.concatenate([before.v2[:, -1:]] + [r.v2 for r in report], axis=1)
    n_out = rec["time_s"].size

    # seed 004 eqs 15-16 per side; the predicted microphone signal
    distance = spec.structure.microphone_distance
    fs_out = 1.0 / (plan.k_out * plan.f_run_in.dt)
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
        rec[f"spl_{key}_db"] = acoustics.spl_at_distance(rec[f"lw_{key}_db"], distance, s.field_factor)
        rec[f"predicted_signal_{key}"] = acoustics.predicted_signal(
            acoustics.mean_square_pressure(rec[f"spl_{key}_db"]),
            fs_out,
            modes_hz=s.signal_modes_hz,
            damping=s.signal_damping,
            seed=int(s.signal_seed) + k,
        )
    return {name: rec[name] for name in TRACE_COLUMNS}


def _periodicity(plan: _Plan, history: list, report: list[_CycleRecord], n_run_in: int) -> dict[str, Any]:
    """``diagnostics["periodicity"]`` of a run (solve_transient, Returns)."""
    per_cycle: list[dict[str, Any]] = []
    for i, (r, m) in enumerate(history):
        span = 720.0 if r.complete else (float(r.phase[-1]) if r.phase.size else 0.0)
        per_cycle.append(
            {
                "cycle": i - n_run_in,
                "span_deg": span,
                "mismatch": None if m is None else max(m),
                "position": None if m is None else m[0],
                "velocity": None if m is None else m[1],
            }
        )
    last = history[-1][1]
    checked = _checked(plan, history, report, n_run_in)
    if not checked or any(history[i][1] is None for i in checked):
        reached = None
    else:
        reached = all(max(history[i][1]) <= plan.tol for i in checked)
    spans = sum(p["span_deg"] for p in per_cycle) / 720.0
    return {
        "tolerance": plan.tol,
        "measure": "max(|de|/C, |de'|/(C omega)) against the previous cycle at the same crank angles",
        "run_in": plan.run_in,
        "reached": reached,
        "cycles_run": spans,
        "run_in_cycles": sum(p["span_deg"] for p in per_cycle[:n_run_in]) / 720.0,
        "cycles_reported": len(report),
        "max_cycles": plan.max_cycles if plan.periodic else None,
        "initial_state": plan.init_kind,
        "pre_roll_deg": 720.0 * plan.n_pre / plan.n_cycle,
        "compared_with_previous_run": plan.reference is not None and history[0][1] is not None,
        "run_in_pressure": "mean of the trace's cycles" if plan.multi else "the trace",
        "last": None if last is None else max(last),
        "per_cycle": per_cycle,
    }


def _checked(plan: _Plan, history: list, report: list[_CycleRecord], n_run_in: int) -> list[int]:
    """The comparisons periodicity rests on (indices into history)."""
    if plan.max_steps is not None:
        return [len(history) - 1]
    if plan.multi:
        return [n_run_in - 1] if n_run_in else []
    return list(range(len(history) - min(plan.window, len(report)), len(history)))


def _diagnostics(
    s: TransientSettings,
    plan: _Plan,
    integ: _Integrator,
    report: list[_CycleRecord],
    before: _CycleRecord,
    wall0: float,
    periodicity: dict[str, Any],
) -> dict[str, Any]:
    """``diagnostics`` of a run: counts, the energy books of the reported
    cycles, the final state and the periodicity (solve_transient, Returns)."""
    book = _empty_book()
    for r in report:
        for key in book:
            book[key] = book[key] + r.book[key]
    film = plan.film
    return {
        "steps": integ.steps,
        "steps_per_cycle": plan.n_cycle,
        "dt_s": plan.f_run_in.dt,
        "dt_requested_s": float(s.dt),
        "output_every_steps": plan.k_out,
        "output_sample_rate_hz": 1.0 / (plan.k_out * plan.f_run_in.dt),
        "reynolds_solves": film.solves,
        "sor_sweeps": film.sweeps,
        "sensitivity_sweeps": film.sens_sweeps,
        "newton_iterations": integ.newton,
        "euler_fallbacks": integ.fallbacks,
        "wall_time_s": time.perf_counter() - wall0,
        "grid": tuple(plan.grid),
        "omega": film.omega,
        "film_temperature_k": plan.temp,
        "viscosity_pa_s": plan.rheo.eta_t,
        "backend": s.backend,
        "film_energy_signed_j": book["film_energy_signed_j"].tolist(),
        "film_work_on_piston_j": book["film_work_on_piston_j"],
        "external_work_j": book["external_work_j"],
        "kinetic_energy_change_j": report[-1].kinetic_end - before.kinetic_end if report else 0.0,
        "final_state": [float(x) for x in (*integ.e, *integ.v)],
        "periodicity": periodicity,
    }


def _warn_not_periodic(
    plan: _Plan, history: list, report: list[_CycleRecord], n_run_in: int, periodicity: dict[str, Any]
) -> None:
    """A fixed run-in whose reported cycles still differ: a ModelWarning."""
    checked = _checked(plan, history, report, n_run_in)
    worst = max(checked, key=lambda i: max(history[i][1]))
    m = history[worst][1]
    warnings.warn(
        f"transient EHL: cycle {worst - n_run_in} differs from the one before by {max(m):.3g} (positions "
        f"{m[0]:.2g} of the clearance, velocities {m[1]:.2g} of clearance x crank speed) after "
        f"{periodicity['run_in_cycles']:.3g} run-in cycles (run_in = {plan.run_in}), tolerance periodicity_tol = "
        f"{plan.tol:g}; run more cycles or let the run-in find periodicity (run_in = 'periodic')",
        ModelWarning,
        stacklevel=3,
    )


def _relabel(r: _CycleRecord, j: int, start_deg: float, t0: float, last_only: bool = False) -> dict[str, np.ndarray]:
    """Samples of a record as reported cycle ``j`` (crank angles from
    ``start_deg + 720 j``, times from ``t0``); ``last_only``: its closing
    sample as the one opening the reported window."""
    sl = slice(-1, None) if last_only else slice(None)
    out = {name: r.rec[name][sl].copy() for name in _STEP_COLUMNS}
    if last_only:
        out["crank_deg"] = np.array([start_deg])
        out["time_s"] = np.array([t0])
    else:
        out["crank_deg"] = r.rec["crank_deg"] - r.theta0 + start_deg + 720.0 * j
        out["time_s"] = r.rec["time_s"] + t0
    return out


def _generalised(mech: PistonMechanics) -> np.ndarray:
    """Map (lateral force at the pin, moment about the pin) to the forces
    conjugate to (e_t, e_b): virtual work ``F de(a) + M dbeta``."""
    L, a = mech.length, mech.a
    return np.array([[1.0 - a / L, 1.0 / L], [a / L, -1.0 / L]])


def run_transient(
    spec: EngineSpec,
    speed_rpm: float,
    pressure,
    *,
    settings: TransientSettings | Mapping[str, Any] | None = None,
    cycles: int = 3,
    progress: bool = False,
    **overrides: Any,
) -> dict[str, np.ndarray]:
    """Transient EHL traces keyed by the traces column names (CONTRACTS).

    Same as :func:`solve_transient` (see there for the parameters), returning
    only ``solution.traces``.
    """
    return solve_transient(
        spec, speed_rpm, pressure, settings=settings, cycles=cycles, progress=progress, **overrides
    ).traces
