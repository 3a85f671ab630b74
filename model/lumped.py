"""Lumped 3-DOF piston-slap model: piston lateral and tilt, block lateral,
with clearance stops at the skirt top and bottom (seed 001 eq 7, seed 002
eqs 1-2, seed 000 eq 4.34).

Coordinates (signs of :mod:`model.spec`): ``y`` pin lateral displacement,
``beta`` tilt (skirt top towards TS), ``x_b`` block lateral displacement.
The skirt top (xi = 0) and bottom (xi = L) move ``u_top = y + a beta - x_b``
and ``u_bot = y - (L - a) beta - x_b`` relative to the liner.

Equations of motion, from the rigid piston + pin with small tilt (the COG
lies ``h = a - b`` above the pin; moments about the accelerating pin):

    m_p y''            + m_pis h beta''   = F_t + F_s + N_top + N_bot
    m_pis h y'' + (I + m_pis h^2) beta''  = M_s - k_t beta - c_t beta'
                                            + a N_top - (L - a) N_bot
    m_b x_b'' + c_b x_b' + k_b x_b        = -F_s - N_top - N_bot

with F_t the quasi-static side force and M_s the tilting moment
(:mod:`model.quasistatic`, seed 004 eqs 1-2), ``F_s = -k_p (y - x_b) -
c_p (y' - x_b')`` the permanent skirt coupling of seed 001 eq 7 (K_p, C_p),
``m_p`` the lateral dynamic mass (``lumped.skirt_mass``), and contact forces
N from a linear spring-dashpot stop (seed 002 eq 2, K_cp, C_cp) acting while
the penetration ``delta = |u| - C`` is positive and the force
``k_c delta + c_c delta'`` is compressive (no tension: the stop releases
when that force reaches zero).  For a free impact this gives the
restitution ``e = exp(-zeta (pi - psi) / sqrt(1 - zeta^2))`` with
``zeta = c_c / (2 sqrt(k_c m))`` and ``tan psi = 2 zeta sqrt(1 - zeta^2) / (1 - 2 zeta^2)``.

Integration: scipy ``solve_ivp`` (RK45 by default), restarted at every
contact onset and release located by its event functions, so each smooth
piece is integrated with the RHS of its contact state.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

from model.errors import ModelError, ModelInputError
from model.spec import EngineSpec, Lumped

__all__ = ["LumpedSystem", "LumpedResult", "integrate", "run_lumped", "restitution_linear"]


def restitution_linear(zeta: float) -> float:
    """Coefficient of restitution of a linear spring-dashpot stop that cannot
    pull (release when the force reaches zero), for damping ratio ``zeta`` < 1/sqrt(2)."""
    if zeta <= 0:
        return 1.0
    wd = math.sqrt(1.0 - zeta**2)
    psi = math.atan2(2.0 * zeta * wd, 1.0 - 2.0 * zeta**2)
    return math.exp(-zeta * (math.pi - psi) / wd)


@dataclass(frozen=True)
class LumpedSystem:
    """Parameters of the lumped model in SI.

    m_p : lateral mass; m_c : coupling m_pis h; i_p : tilt inertia about the pin;
    m_b, k_b, c_b : block; k_p, c_p : skirt coupling; k_t, c_t : tilt;
    k_c, c_c : contact stop; clearance : radial clearance; a : pin from skirt
    top; length : skirt length.
    """

    m_p: float
    m_c: float
    i_p: float
    m_b: float
    k_b: float
    c_b: float
    k_p: float
    c_p: float
    k_t: float
    c_t: float
    k_c: float
    c_c: float
    clearance: float
    a: float
    length: float

    @classmethod
    def from_spec(cls, spec: EngineSpec, lumped: Lumped | Mapping[str, float] | None = None) -> LumpedSystem:
        """Build from the spec's [piston] and [lumped] tables; ``lumped``
        replaces the latter (a :class:`~model.spec.Lumped`, e.g. from
        mobility identification, or a mapping of some of its fields)."""
        lp = spec.lumped
        if isinstance(lumped, Lumped):
            lp = lumped
        elif isinstance(lumped, Mapping):
            unknown = set(lumped) - set(asdict(lp))
            if unknown:
                raise ModelInputError(
                    f"lumped override: unknown field(s) {sorted(unknown)}; expected {sorted(asdict(lp))}"
                )
            lp = replace(lp, **{k: float(v) for k, v in lumped.items()})
        elif lumped is not None:
            raise ModelInputError(f"lumped = {type(lumped).__name__}: expected a model.spec.Lumped or a mapping")
        for k, v in asdict(lp).items():
            ok = v > 0 if k in ("skirt_mass", "block_mass", "contact_stiffness") else v >= 0
            if not (math.isfinite(v) and ok):
                raise ModelInputError(f"lumped.{k} = {v!r} is invalid (masses and contact stiffness > 0, others >= 0)")
        pis = spec.piston
        h = pis.pin_from_skirt_top - pis.cog_from_skirt_top
        sysm = cls(
            m_p=lp.skirt_mass,
            m_c=pis.mass * h,
            i_p=pis.inertia + pis.mass * h * h,
            m_b=lp.block_mass,
            k_b=lp.block_stiffness,
            c_b=lp.block_damping,
            k_p=lp.skirt_stiffness,
            c_p=lp.skirt_damping,
            k_t=lp.tilt_stiffness,
            c_t=lp.tilt_damping,
            k_c=lp.contact_stiffness,
            c_c=lp.contact_damping,
            clearance=pis.clearance,
            a=pis.pin_from_skirt_top,
            length=pis.skirt_length,
        )
        if sysm.m_p * sysm.i_p - sysm.m_c**2 <= 0:
            raise ModelInputError(
                f"lumped.skirt_mass = {lp.skirt_mass:g} kg is too small for the piston's COG coupling "
                f"(mass matrix not positive definite); use at least piston.mass = {pis.mass:g} kg"
            )
        return sysm


@dataclass
class LumpedResult:
    """Traces on the output grid, impacts and a summary of the run."""

    traces: dict[str, np.ndarray]
    impacts: pd.DataFrame
    info: dict[str, Any]
    state: np.ndarray  # (n, 6): y, beta, x_b and their rates


_IMPACT_COLUMNS = [
    "cycle",
    "time_s",
    "crank_deg",
    "side",
    "location",
    "impact_velocity_m_s",
    "duration_s",
    "peak_force_n",
    "restitution",
]
# plus "primary": the first contact after crossing the clearance (the slap)


def _forcing(t_grid: np.ndarray, force: np.ndarray, moment: np.ndarray):
    t0 = float(t_grid[0])
    n = t_grid.size
    uniform = n > 2 and np.allclose(np.diff(t_grid), t_grid[1] - t_grid[0], rtol=1e-9, atol=0)
    f_list, m_list = force.tolist(), moment.tolist()
    if uniform:
        dt = float(t_grid[1] - t_grid[0])

        def fm(t: float) -> tuple[float, float]:
            s = (t - t0) / dt
            i = int(s)
            if i < 0:
                return f_list[0], m_list[0]
            if i >= n - 1:
                return f_list[-1], m_list[-1]
            w = s - i
            return (f_list[i] + w * (f_list[i + 1] - f_list[i]), m_list[i] + w * (m_list[i + 1] - m_list[i]))
    else:

        def fm(t: float) -> tuple[float, float]:
            return float(np.interp(t, t_grid, force)), float(np.interp(t, t_grid, moment))

    return fm


def integrate(
    system: LumpedSystem,
    t_grid: np.ndarray,
    force: np.ndarray,
    moment: np.ndarray | None = None,
    *,
    y0: np.ndarray | None = None,
    rtol: float = 1e-6,
    atol: float | None = None,
    max_step: float = 2e-5,
    method: str = "RK45",
    max_events: int = 200000,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
    """Integrate the lumped model over ``t_grid`` with side force and tilting
    moment given on it (linear interpolation in between).

    Steps: the equations of motion and contact stops (:func:`_dynamics`),
    smooth pieces between contact switches (:func:`_pieces`), and the
    pieces sampled on the grid (:func:`_sample_pieces`).

    Returns
    -------
    state : ndarray (n, 6)
        y, beta, x_b, y', beta', x_b' at ``t_grid``.
    accel : ndarray (n, 3)
        y'', beta'', x_b''.
    contact : ndarray (n, 2)
        Force of the piston on the TS and ATS walls, N (>= 0).
    impacts : list of dict
        time_s, side, location, impact_velocity_m_s, duration_s, peak_force_n, restitution.
    """
    t_grid = np.asarray(t_grid, dtype=float)
    force = np.asarray(force, dtype=float)
    moment = np.zeros_like(force) if moment is None else np.asarray(moment, dtype=float)
    if t_grid.ndim != 1 or t_grid.size < 2 or np.any(np.diff(t_grid) <= 0):
        raise ModelInputError("lumped model: the time grid must increase strictly and hold >= 2 points")
    if force.shape != t_grid.shape or moment.shape != t_grid.shape:
        raise ModelInputError("lumped model: force and moment must have the time grid's shape")
    s = system
    dyn = _dynamics(s, _forcing(t_grid, force, moment))
    cl = s.clearance
    atol_v: float | np.ndarray
    if atol is None:
        atol_v = np.array([1e-3 * cl, 1e-3 * cl / max(s.length, 1e-3), 1e-3 * cl, 1e-4, 1e-4, 1e-4])
    else:
        atol_v = atol
    q = np.zeros(6) if y0 is None else np.asarray(y0, dtype=float).copy()
    solver = dict(method=method, rtol=rtol, atol=atol_v, max_step=max_step)
    segments, impacts = _pieces(dyn, q, float(t_grid[0]), float(t_grid[-1]), solver, max_events)
    state, acc, contact = _sample_pieces(dyn, segments, t_grid, force, moment)
    return state, acc, contact, impacts


@dataclass(frozen=True)
class _Dynamics:
    """The model's pieces as closures (:func:`_dynamics`); they work on
    scalars (the solver's RHS and events) and on arrays (sampling the
    pieces on the output grid) alike."""

    gap: Callable  # (q, p) -> displacement and velocity of contact point p (0 top, 1 bottom) rel. to the liner
    stop_force: Callable  # (side, u, du) -> compressive stop force, negative once it would pull
    accelerations: Callable  # (f_t, m_s, q, ny, nb) -> y'', beta'', x_b''
    make_rhs: Callable  # contact states -> solve_ivp right-hand side
    onset_event: Callable  # (p, side) -> terminal event: point p reaches the stop on side
    release_event: Callable  # (p, side) -> terminal event: the stop force reaches zero
    lev: tuple[float, float]
    clearance: float
    k_c: float
    c_c: float


def _dynamics(s: LumpedSystem, fm: Callable) -> _Dynamics:
    """Equations of motion and contact stops of the module docstring as
    closures over the parameters (local lookups: the RHS is the hot path)."""
    det = s.m_p * s.i_p - s.m_c * s.m_c
    inv00, inv01, inv11 = s.i_p / det, -s.m_c / det, s.m_p / det
    lev = (s.a, s.a - s.length)  # lever arms of the top and bottom contact points about the pin
    cl, kc, cc = s.clearance, s.k_c, s.c_c

    def gap(q, p):
        """Displacement and velocity of contact point ``p`` (0 top, 1 bottom) relative to the liner."""
        return q[0] + lev[p] * q[1] - q[2], q[3] + lev[p] * q[4] - q[5]

    def stop_force(st, u, du):
        """Compressive force of the stop on side ``st`` (+1 TS, -1 ATS; seed 002 eq 2's K_cp, C_cp);
        negative once it would pull."""
        return kc * (st * u - cl) + cc * st * du

    def accelerations(f_t, m_s, q, ny, nb):
        """y'', beta'', x_b'' from the forcing, the state and the contact force and moment (module notes)."""
        y, b, xb, vy, vb, vxb = q
        fs = -s.k_p * (y - xb) - s.c_p * (vy - vxb)  # skirt coupling K_p, C_p (seed 001 eq 7)
        qy = f_t + fs + ny
        qb = m_s - s.k_t * b - s.c_t * vb + nb
        qx = -fs - ny - s.k_b * xb - s.c_b * vxb
        return inv00 * qy + inv01 * qb, inv01 * qy + inv11 * qb, qx / s.m_b

    def contact_terms(q, states):
        ny = nb = 0.0
        for p in (0, 1):
            st = states[p]
            if st:
                f = stop_force(st, *gap(q, p))
                if f > 0.0:
                    n = -st * f
                    ny += n
                    nb += lev[p] * n
        return ny, nb

    def make_rhs(states):
        def rhs(t, q):
            q = q.tolist()  # Python floats: cheaper arithmetic than numpy scalars in this hot callback
            f_t, m_s = fm(t)
            return (q[3], q[4], q[5], *accelerations(f_t, m_s, q, *contact_terms(q, states)))

        return rhs

    def onset_event(p, side):
        def g(t, q):
            u, du = gap(q, p)
            d = side * u - cl
            return min(d, d + (cc / kc) * side * du)

        # solve_ivp reads an event's options from attributes of the function, which mypy does not model
        g.terminal = True  # type: ignore[attr-defined]
        g.direction = 1.0  # type: ignore[attr-defined]
        return g

    def release_event(p, side):
        def g(t, q):
            return stop_force(side, *gap(q, p))

        # solve_ivp reads an event's options from attributes of the function, which mypy does not model
        g.terminal = True  # type: ignore[attr-defined]
        g.direction = -1.0  # type: ignore[attr-defined]
        return g

    return _Dynamics(gap, stop_force, accelerations, make_rhs, onset_event, release_event, lev, cl, kc, cc)


class _ContactBook:
    """Contact state of the top and bottom points (0 free, +1 on TS, -1 on
    ATS) and the impacts: opened at onset, closed at release."""

    def __init__(self, dyn: _Dynamics, q: np.ndarray):
        self.dyn = dyn
        self.states = [0, 0]
        for p in (0, 1):
            u, _ = dyn.gap(q, p)
            if abs(u) > dyn.clearance:
                self.states[p] = 1 if u > 0 else -1
        self.open: dict[int, dict] = {}
        self.impacts: list[dict] = []

    def events(self) -> tuple[list, list]:
        """The event functions of the next piece and their (kind, point, side) tags."""
        evs, tags = [], []
        for p in (0, 1):
            if self.states[p] == 0:
                for side in (1, -1):
                    evs.append(self.dyn.onset_event(p, side))
                    tags.append(("on", p, side))
            else:
                evs.append(self.dyn.release_event(p, self.states[p]))
                tags.append(("off", p, self.states[p]))
        return evs, tags

    def peak_forces(self, y: np.ndarray) -> None:
        """Peak contact forces of open contacts over a piece (its solver steps)."""
        for p, rec in self.open.items():
            f = self.dyn.stop_force(self.states[p], *self.dyn.gap(y, p))
            rec["peak_force_n"] = max(rec["peak_force_n"], float(np.max(f)))

    def switch(self, kind: str, p: int, side: int, q: np.ndarray, te: float) -> None:
        _, du = self.dyn.gap(q, p)
        if kind == "on":
            self.states[p] = side
            self.open[p] = {
                "time_s": te,
                "side": "TS" if side > 0 else "ATS",
                "location": "top" if p == 0 else "bottom",
                "impact_velocity_m_s": float(side * du),
                "peak_force_n": 0.0,
            }
        else:
            self.states[p] = 0
            rec = self.open.pop(p, None)
            if rec is not None:
                rec["duration_s"] = te - rec["time_s"]
                v_in = rec["impact_velocity_m_s"]
                rec["restitution"] = float(-side * du / v_in) if v_in > 0 else float("nan")
                self.impacts.append(rec)

    def switch_the_other(self, p: int, q: np.ndarray, te: float) -> None:
        """A second point reaching its switch at the same instant (e.g. pure
        translation: top and bottom land together) would start a piece with
        its event function at zero and be missed; switch it here."""
        dyn = self.dyn
        cl, kc, cc = dyn.clearance, dyn.k_c, dyn.c_c
        tol_d = 1e-9 * cl
        for p2 in (0, 1):
            if p2 == p:
                continue
            u, du = dyn.gap(q, p2)
            if self.states[p2] == 0:
                for side2 in (1, -1):
                    d = side2 * u - cl
                    if min(d, d + (cc / kc) * side2 * du) >= -tol_d and side2 * du > 0:
                        self.switch("on", p2, side2, q, te)
                        break
            else:
                st = self.states[p2]
                if dyn.stop_force(st, u, du) <= tol_d * kc and st * du < 0:
                    self.switch("off", p2, st, q, te)

    def close(self, t_end: float) -> list[dict]:
        """Contacts still closed at the end; the impacts in time order."""
        for rec in self.open.values():
            rec["duration_s"] = t_end - rec["time_s"]
            rec["restitution"] = float("nan")
            self.impacts.append(rec)
        self.impacts.sort(key=lambda r: r["time_s"])
        return self.impacts


def _pieces(
    dyn: _Dynamics, q: np.ndarray, t0: float, t_end: float, solver: dict, max_events: int
) -> tuple[list[tuple[float, float, tuple[int, int], Any]], list[dict]]:
    """Integrate from ``t0`` to ``t_end`` in smooth pieces, each with the RHS
    of its contact state, restarted at every contact onset and release
    located by the event functions.  Returns the pieces (start, end, contact
    states, dense output) and the impacts."""
    book = _ContactBook(dyn, q)
    segments: list[tuple[float, float, tuple[int, int], Any]] = []
    n_events = 0
    while True:
        evs, tags = book.events()
        states = (book.states[0], book.states[1])
        sol = solve_ivp(dyn.make_rhs(states), (t0, t_end), q, events=evs, dense_output=True, **solver)
        if sol.status < 0:
            raise ModelError(f"lumped model: solve_ivp failed at t = {sol.t[-1]:.6g} s ({sol.message})")
        segments.append((t0, float(sol.t[-1]), states, sol.sol))
        book.peak_forces(sol.y)
        if sol.status != 1:
            break
        te, i = min((float(te[0]), i) for i, te in enumerate(sol.t_events) if len(te))
        kind, p, side = tags[i]
        q = np.array(sol.y_events[i][0], dtype=float)
        book.switch(kind, p, side, q, te)
        book.switch_the_other(p, q, te)
        t0 = te
        n_events += 1
        if n_events > max_events:
            raise ModelError(
                f"lumped model: more than {max_events} contact events before t = {te:.6g} s "
                "(chattering); increase contact_damping or check the forcing"
            )
        if t0 >= t_end:
            break
    return segments, book.close(t_end)


def _sample_pieces(
    dyn: _Dynamics, segments: list, t_grid: np.ndarray, force: np.ndarray, moment: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """State, accelerations and wall contact forces of every piece on the
    output grid (vectorised RHS)."""
    n = t_grid.size
    state = np.empty((n, 6))
    acc = np.empty((n, 3))
    contact = np.zeros((n, 2))
    starts = np.array([seg[0] for seg in segments])
    which = np.clip(np.searchsorted(starts, t_grid, side="right") - 1, 0, len(segments) - 1)
    for j in np.unique(which):
        idx = np.flatnonzero(which == j)
        _, _, st, dense = segments[j]
        Y = dense(t_grid[idx])
        ny = np.zeros(idx.size)
        nb = np.zeros(idx.size)
        for p in (0, 1):
            if st[p]:
                f = np.maximum(dyn.stop_force(st[p], *dyn.gap(Y, p)), 0.0)
                ny += -st[p] * f
                nb += dyn.lev[p] * (-st[p] * f)
                contact[idx, 0 if st[p] > 0 else 1] += f
        state[idx] = Y.T
        acc[idx] = np.column_stack(dyn.accelerations(force[idx], moment[idx], Y, ny, nb))
    return state, acc, contact


def run_lumped(
    spec: EngineSpec,
    time_s,
    crank_deg,
    side_force,
    tilt_moment=None,
    *,
    lumped: Lumped | Mapping[str, float] | None = None,
    rtol: float = 1e-6,
    max_step: float = 2e-5,
    method: str = "RK45",
) -> LumpedResult:
    """Lumped model driven by the quasi-static side force and tilting moment.

    Parameters
    ----------
    spec : EngineSpec
    time_s, crank_deg : ndarray
        Output grid (crank angle unwrapped, 0 = firing TDC).
    side_force, tilt_moment : ndarray
        Forcing on the grid (N, N m), e.g. from :mod:`model.quasistatic`.
    lumped : Lumped or mapping, optional
        Replaces the spec's [lumped] (e.g. from mobility identification).

    Returns
    -------
    LumpedResult
        Traces ``e_t_m, e_b_m`` (relative to the liner), ``e_t_dot_m_s,
        e_b_dot_m_s, tilt_rad, block_accel_ts_m_s2, block_accel_ats_m_s2,
        contact_force_ts_n, contact_force_ats_n``; impacts with crank angle,
        cycle and ``primary`` (the first contact after crossing the
        clearance, i.e. the slap; the others are rebounds and rocking).
    """
    system = LumpedSystem.from_spec(spec, lumped)
    t = np.asarray(time_s, dtype=float)
    th = np.asarray(crank_deg, dtype=float)
    state, acc, contact, impacts = integrate(
        system,
        t,
        np.asarray(side_force, float),
        None if tilt_moment is None else np.asarray(tilt_moment, float),
        rtol=rtol,
        max_step=max_step,
        method=method,
    )
    y, b, xb, vy, vb, vxb = state.T
    a, length = system.a, system.length
    traces = {
        "e_t_m": y + a * b - xb,
        "e_b_m": y - (length - a) * b - xb,
        "e_t_dot_m_s": vy + a * vb - vxb,
        "e_b_dot_m_s": vy - (length - a) * vb - vxb,
        "tilt_rad": b,
        "block_accel_ts_m_s2": acc[:, 2],  # sensors read along their outward normals
        "block_accel_ats_m_s2": -acc[:, 2],
        "contact_force_ts_n": contact[:, 0],
        "contact_force_ats_n": contact[:, 1],
    }
    imp = pd.DataFrame(impacts, columns=[c for c in _IMPACT_COLUMNS if c not in ("cycle", "crank_deg")])
    if len(imp):
        ang = np.interp(imp["time_s"].to_numpy(float), t, th)
        imp.insert(0, "crank_deg", ang)
        imp.insert(0, "cycle", np.floor(ang / 720.0).astype(int))
    else:
        imp = pd.DataFrame(
            {c: pd.Series(dtype=object if c in ("side", "location") else float) for c in _IMPACT_COLUMNS}
        )
    imp = imp[_IMPACT_COLUMNS]
    # a slap is the first contact after the piston crossed the clearance;
    # rebounds and rocking on the same wall follow it
    sides = imp["side"].tolist()
    imp["primary"] = [i == 0 or sides[i] != sides[i - 1] for i in range(len(sides))]
    zeta = system.c_c / (2.0 * math.sqrt(system.k_c * system.m_p))
    info = {
        "parameters": {k: float(v) for k, v in asdict(system).items()},
        "source": "override" if lumped is not None else "spec [lumped]",
        "contact_model": "linear spring-dashpot stop without tension at skirt top and bottom",
        "contact_damping_ratio": zeta,
        "restitution_free_impact": restitution_linear(zeta) if zeta < 1 / math.sqrt(2) else None,
        "n_impacts": int(len(imp)),
        "n_slaps": int(imp["primary"].sum()) if len(imp) else 0,
        "max_block_accel_m_s2": float(np.max(np.abs(acc[:, 2]))),
        "solver": {"method": method, "rtol": rtol, "max_step_s": max_step},
    }
    return LumpedResult(traces=traces, impacts=imp, info=info, state=state)
