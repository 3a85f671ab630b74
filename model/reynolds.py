"""Two-dimensional Reynolds equation on a uniform grid, with cavitation.

The equation solved (seed 004 eq 3 with no side leakage, V_av = 0)::

    d/dx(rho h^3/eta dp/dx) + d/dy(rho h^3/eta dp/dy)
        = 12 U d(rho h)/dx + 12 d(rho h)/dt

``x`` is the entrainment direction (first array axis), ``y`` the transverse
one (second axis), ``U`` the mean entrainment speed (u1 + u2)/2 of the two
surfaces, ``h(x, y)`` the film thickness, ``eta(p)``/``rho(p)`` the
Roelands/Dowson-Higginson laws of :class:`model.lubricant.Rheology`.  The
time derivative is ``d(rho h)/dt = rho dh/dt + h drho/dt`` with ``dh/dt``
given and ``drho/dt = c0 (rho(p) - rho0) + r`` from the caller's
time-stepping formula (backward Euler: ``c0 = 1/dt``,
``r = -(rho_old - rho0)/dt``; written with the excess over ``rho0``
because ``c0 rho`` and ``r`` alone are huge and nearly cancel); the ``c0``
part is treated implicitly, the rest lagged.

Boundaries: ``p = 0`` (ambient, gauge) on the edges of the grid and, when a
level set ``phi`` is given, on its zero contour (``phi < 0`` is the
lubricated domain), located between nodes to second order by the
Shortley-Weller stencil.  Cavitation by the Reynolds (Swift-Stieber)
condition ``p >= p_cav`` with ``dp/dn = 0`` at the film rupture, which the
complementarity problem ``p >= p_cav, L(p) - f >= 0, (p - p_cav)(L(p) - f) = 0``
expresses.

Optionally (``cavitation="jfo"``) the mass-conserving Jakobsson-Floberg-Olsson
condition in the Elrod-Adams p-theta form (Ausas, Jai and Buscaglia, J.
Tribol. 131 (2009) 031702): ``d(rho theta h)/dt`` and the Couette flux of the
film content ``theta`` replace ``rho h``, with ``p > 0 => theta = 1`` and
``p = 0 => 0 <= theta <= 1``; the film ruptures and re-forms where the oil
carried by the flow runs out or suffices again.

Discretisation: central differences with face conductances ``rho h^3/eta``
averaged between nodes (second order); the lubricant laws are evaluated at
the current pressure and refreshed every few sweeps (fixed point).

Two solvers of the same discrete problem:

* :func:`solve` -- projected successive over-relaxation (Gauss-Seidel in
  lexicographic order, projection onto ``p >= p_cav``; Cryer 1971),
  compiled with numba and warm-started from a previous pressure field.
* :func:`solve_reference` -- plain numpy/scipy: the same equations assembled
  independently, a sparse direct solve inside a primal-dual active-set loop
  for the cavitation condition (for JFO: full-film nodes with unknown p,
  cavitated ones with unknown content) and a fixed-point loop for the
  lubricant laws.
  Slow, but shares no code with :func:`solve`; the tests compare the two.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from model.errors import ModelInputError
from model.lubricant import Rheology, _drho_dp, _rho

__all__ = ["ReynoldsResult", "solve", "solve_reference", "optimal_omega"]


@dataclass(frozen=True)
class ReynoldsResult:
    """Solution of one Reynolds problem.

    Attributes
    ----------
    p : ndarray, shape (nx, ny)
        Pressure, Pa (gauge); 0 outside the domain and on its boundary.
    load : float
        Integral of ``p`` over the grid, N (``sum p dx dy``: the trapezoidal
        rule, since ``p = 0`` on the boundary).
    sweeps : int
        Iterations used (SOR sweeps; outer iterations for the reference).
    change : float
        Last relative change ``sum|dp| / sum|p|``.
    converged : bool
        Whether ``change <= tol`` was reached within the allowed iterations.
    theta : ndarray or None
        Fractional film content (1 in the full film, < 1 where cavitated)
        of the mass-conserving (``cavitation="jfo"``) solution; None for the
        Reynolds condition.
    """

    p: np.ndarray
    load: float
    sweeps: int
    change: float
    converged: bool
    theta: np.ndarray | None = None

    @property
    def cavitated(self) -> np.ndarray:
        """Nodes inside the domain where the film has ruptured (``p = p_cav``)."""
        return self.p <= 0.0


# --------------------------------------------------------------------------- inputs


def optimal_omega(nx: int, ny: int, dx: float, dy: float) -> float:
    """SOR factor optimal for the constant-coefficient problem on this grid
    (Young): ``2 / (1 + sqrt(1 - rho_J^2))`` with the Jacobi spectral radius
    ``rho_J = (cos(pi/(nx-1))/dx^2 + cos(pi/(ny-1))/dy^2) / (1/dx^2 + 1/dy^2)``.
    """
    cx, cy = 1.0 / dx**2, 1.0 / dy**2
    rj = (cx * math.cos(math.pi / max(nx - 1, 2)) + cy * math.cos(math.pi / max(ny - 1, 2))) / (cx + cy)
    return 2.0 / (1.0 + math.sqrt(max(1.0 - rj * rj, 0.0)))


def _prepare(h, dx, dy, u_mean, h_t, rheology, density_rate, levelset, p0, p_cav):
    h = np.ascontiguousarray(h, dtype=float)
    if h.ndim != 2 or min(h.shape) < 3:
        raise ModelInputError(f"film thickness h has shape {h.shape}: expected a 2-D grid of at least 3 x 3 nodes")
    if not (np.isfinite(dx) and np.isfinite(dy) and dx > 0 and dy > 0):
        raise ModelInputError(f"grid spacings dx={dx!r}, dy={dy!r} m: expected finite values > 0")
    if not np.all(np.isfinite(h)):
        raise ModelInputError("film thickness h holds NaN or inf: expected finite values")
    if rheology is None:
        raise ModelInputError("rheology is required: give model.lubricant.rheology(...) or Rheology.constant(eta)")
    shape = h.shape
    ht = np.zeros(shape) if h_t is None else np.ascontiguousarray(np.broadcast_to(np.asarray(h_t, float), shape))
    if density_rate is None:
        c0, rh = 0.0, np.zeros(shape)
    else:
        c0 = float(density_rate[0])
        rh = np.ascontiguousarray(np.broadcast_to(np.asarray(density_rate[1], float), shape))
        if c0 < 0:
            raise ModelInputError(f"density_rate c0 = {c0!r} 1/s: expected >= 0 (an implicit time-step factor)")
    free = np.zeros(shape, dtype=np.bool_)
    free[1:-1, 1:-1] = True
    if levelset is not None:
        phi = np.asarray(levelset, dtype=float)
        if phi.shape != shape:
            raise ModelInputError(f"levelset has shape {phi.shape}: expected the grid shape {shape}")
        free &= phi < 0.0
        phi = np.ascontiguousarray(phi)
    else:
        phi = None
    if np.any(h[free] <= 0.0):
        raise ModelInputError(
            f"film thickness reaches {h[free].min():.3g} m inside the domain: expected h > 0 (surfaces in contact)"
        )
    if p_cav > 0:
        raise ModelInputError(f"p_cav = {p_cav!r} Pa: the cavitation pressure must be <= 0 (gauge, ambient = 0)")
    p = np.zeros(shape) if p0 is None else np.array(p0, dtype=float, copy=True)
    if p.shape != shape:
        raise ModelInputError(f"initial pressure p0 has shape {p.shape}: expected {shape}")
    p[~free] = 0.0
    np.maximum(p, p_cav, out=p, where=free)
    return h, ht, c0, rh, free, phi, p


def _fractions(free, phi):
    """Distances to the Dirichlet boundary in units of dx/dy, per direction
    (east, west, north, south); 1 where the neighbour is a grid node of the
    domain or a grid-edge node."""
    shape = free.shape
    f = np.ones((4,) + shape)
    if phi is None:
        return f
    nb = [(1, 0), (-1, 0), (0, 1), (0, -1)]
    pad = np.pad(phi, 1, mode="edge")
    for k, (di, dj) in enumerate(nb):
        phin = pad[1 + di : 1 + di + shape[0], 1 + dj : 1 + dj + shape[1]]
        cut = free & (phin >= 0.0)
        frac = np.ones(shape)
        frac[cut] = phi[cut] / (phi[cut] - phin[cut])
        f[k] = np.clip(frac, 1e-6, 1.0)
    return f


# --------------------------------------------------------------------------- numba


@njit(cache=True, error_model="numpy")
def _assemble(p, h, ht, rh, c0, dx, dy, u_mean, eta_t, k, z, p_r, rho0, a, b, free, frac, coef):
    """Coefficients of ``p = cE pE + cW pW + cN pN + cS pS + cB`` per free
    node, normalised by the diagonal ``aP``: ``coef[0:6]`` = (cE, cW, cN,
    cS, 1/aP, cB)."""
    nx, ny = h.shape
    g = np.empty((nx, ny))
    rhoh = np.empty((nx, ny))
    for i in range(nx):
        for j in range(ny):
            pij = p[i, j]
            hij = h[i, j]
            if pij == 0.0:  # cavitated or boundary: the ambient state, no transcendental
                g[i, j] = rho0 * hij * hij * hij / eta_t
                rhoh[i, j] = rho0 * hij
            else:
                r = _rho(pij, rho0, a, b)
                eta = eta_t * math.exp(k * (math.exp(z * math.log1p(pij / p_r)) - 1.0))  # model.lubricant._eta
                g[i, j] = r * hij * hij * hij / eta
                rhoh[i, j] = r * hij
    for i in range(1, nx - 1):
        for j in range(1, ny - 1):
            if not free[i, j]:
                continue
            fe = frac[0, i, j]
            fw = frac[1, i, j]
            fn = frac[2, i, j]
            fs = frac[3, i, j]
            gij = g[i, j]
            ge = gij + 0.5 * fe * (g[i + 1, j] - gij)
            gw = gij + 0.5 * fw * (g[i - 1, j] - gij)
            gn = gij + 0.5 * fn * (g[i, j + 1] - gij)
            gs = gij + 0.5 * fs * (g[i, j - 1] - gij)
            de = fe * dx
            dw = fw * dx
            dn = fn * dy
            ds = fs * dy
            mx = 0.5 * (de + dw)
            my = 0.5 * (dn + ds)
            ae = ge / (de * mx)
            aw = gw / (dw * mx)
            an = gn / (dn * my)
            as_ = gs / (ds * my)
            pij = p[i, j]
            r = _rho(pij, rho0, a, b)
            dr = _drho_dp(pij, rho0, a, b)
            hij = h[i, j]
            # seed 004 eq 3: wedge 12 U d(rho h)/dx, squeeze 12 (rho dh/dt + h drho/dt)
            f = 12.0 * u_mean * (rhoh[i + 1, j] - rhoh[i - 1, j]) / (2.0 * dx)
            # drho/dt = c0 (rho(p) - rho0) + rh: the excess over rho0 keeps c0 rho free of cancellation
            xs = rho0 * a * pij / (1.0 + b * pij)
            f += 12.0 * (r * ht[i, j] + hij * (c0 * (xs - dr * pij) + rh[i, j]))
            inv = 1.0 / (ae + aw + an + as_ + 12.0 * hij * c0 * dr)
            coef[0, i, j] = ae * inv
            coef[1, i, j] = aw * inv
            coef[2, i, j] = an * inv
            coef[3, i, j] = as_ * inv
            coef[4, i, j] = inv
            coef[5, i, j] = -f * inv


@njit(cache=True, error_model="numpy")
def _psor(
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
    a,
    b,
    frac,
):
    """Projected SOR sweeps in place; returns (sweeps, change, converged).

    With pressure-dependent laws the coefficients are re-evaluated every
    ``refresh`` sweeps and whenever the sweeps converge; the result is
    accepted when the first sweep after a re-evaluation meets ``tol``."""
    nx, ny = p.shape
    variable = (k != 0.0) or (a != 0.0)
    _assemble(p, h, ht, rh, c0, dx, dy, u_mean, eta_t, k, z, p_r, rho0, a, b, free, frac, coef)
    since = 0
    change = np.inf
    for sweep in range(1, max_sweeps + 1):
        dsum = 0.0
        psum = 0.0
        for i in range(1, nx - 1):
            for j in range(1, ny - 1):
                if not free[i, j]:
                    continue
                pij = p[i, j]
                pgs = (
                    coef[0, i, j] * p[i + 1, j]
                    + coef[1, i, j] * p[i - 1, j]
                    + coef[2, i, j] * p[i, j + 1]
                    + coef[3, i, j] * p[i, j - 1]
                    + coef[5, i, j]
                )
                pn = pij + omega * (pgs - pij)
                if pn < p_cav:
                    pn = p_cav
                dsum += abs(pn - pij)
                psum += abs(pn)
                p[i, j] = pn
        since += 1
        if not np.isfinite(psum):  # runaway (e.g. piezoviscous divergence): give up, unconverged
            return sweep, np.inf, False
        change = dsum / psum if psum > 0.0 else (0.0 if dsum == 0.0 else np.inf)
        if change <= tol:
            if not variable or since == 1:
                return sweep, change, True
            # laws evaluated at an older pressure: refresh and confirm
            _assemble(p, h, ht, rh, c0, dx, dy, u_mean, eta_t, k, z, p_r, rho0, a, b, free, frac, coef)
            since = 0
        elif variable and since >= refresh:
            _assemble(p, h, ht, rh, c0, dx, dy, u_mean, eta_t, k, z, p_r, rho0, a, b, free, frac, coef)
            since = 0
    return max_sweeps, change, False


@njit(cache=True)
def _linear_sor(x, coef, active, rhs, omega, tol, max_sweeps):
    """SOR for ``aP x = aE xE + aW xW + aN xN + aS xS + rhs`` on the
    ``active`` nodes with ``x = 0`` elsewhere, with the (normalised)
    coefficients of a converged :func:`_psor` (the linearised problem of a pressure
    sensitivity ``dp/du`` with the cavitated set frozen).  In place;
    returns the number of sweeps."""
    nx, ny = x.shape
    for i in range(nx):
        for j in range(ny):
            if not active[i, j]:
                x[i, j] = 0.0
    for sweep in range(1, max_sweeps + 1):
        dsum = 0.0
        xsum = 0.0
        for i in range(1, nx - 1):
            for j in range(1, ny - 1):
                if not active[i, j]:
                    continue
                xij = x[i, j]
                xg = (
                    coef[0, i, j] * x[i + 1, j]
                    + coef[1, i, j] * x[i - 1, j]
                    + coef[2, i, j] * x[i, j + 1]
                    + coef[3, i, j] * x[i, j - 1]
                    + rhs[i, j] * coef[4, i, j]
                )
                xn = xij + omega * (xg - xij)
                dsum += abs(xn - xij)
                xsum += abs(xn)
                x[i, j] = xn
        if xsum == 0.0 or dsum <= tol * xsum:
            return sweep
    return max_sweeps


@njit(cache=True, error_model="numpy")
def _jfo_psor(
    p,
    theta,
    coef,
    free,
    omega,
    tol,
    max_sweeps,
    refresh,
    h,
    hist,
    c0,
    dx,
    dy,
    u_mean,
    eta_t,
    k,
    z,
    p_r,
    rho0,
    a,
    b,
    frac,
):
    """Mass-conserving (JFO) p-theta Gauss-Seidel in place (Ausas, Jai and
    Buscaglia 2009); returns (sweeps, change, converged).

    Per free node, with the film content ``c = rho theta h``, the upwind
    (first-order, conservative) Couette flux and the time term
    ``12 d c/dt = 12 (c0 c + hist)``::

        sum a_nb p_nb - aP p = K c - kU c_up + 12 hist,  kU = 12 |U|/dx,  K = kU + 12 c0

    full film (theta = 1): solved for p (SOR), cavitated (p = 0): for theta.
    Nodes outside the domain are flooded (theta = 1, p = 0)."""
    # Kept whole on purpose: the sweep below is the transient model's hot loop.  Its node update reads and
    # writes p and theta in place, switches between the pressure and the content unknown and accumulates
    # three convergence sums; a per-node helper would have to return all of them (a tuple per node that
    # numba does not always keep in registers) and be called 10^8 times a run.
    nx, ny = p.shape
    variable = (k != 0.0) or (a != 0.0)
    zero = np.zeros((nx, ny))
    _assemble(p, h, zero, zero, 0.0, dx, dy, 0.0, eta_t, k, z, p_r, rho0, a, b, free, frac, coef)
    ku = 12.0 * abs(u_mean) / dx
    kk = ku + 12.0 * c0
    up = -1 if u_mean >= 0.0 else 1
    n_free = 0
    for i in range(nx):
        for j in range(ny):
            if free[i, j]:
                n_free += 1
            else:
                theta[i, j] = 1.0
    since = 0
    change = np.inf
    for sweep in range(1, max_sweeps + 1):
        dp = 0.0
        psum = 0.0
        dth = 0.0
        for ii in range(1, nx - 1):
            i = ii if up < 0 else nx - 1 - ii  # march downstream
            iu = i + up
            for j in range(1, ny - 1):
                if not free[i, j]:
                    continue
                inv = coef[4, i, j]
                ap = 1.0 / inv
                s = ap * (
                    coef[0, i, j] * p[i + 1, j]
                    + coef[1, i, j] * p[i - 1, j]
                    + coef[2, i, j] * p[i, j + 1]
                    + coef[3, i, j] * p[i, j - 1]
                )
                pu = p[iu, j]
                cu = _rho(pu, rho0, a, b) * theta[iu, j] * h[iu, j]
                base = s + ku * cu - 12.0 * hist[i, j]
                pij = p[i, j]
                hij = h[i, j]
                if pij > 0.0 or theta[i, j] >= 1.0:
                    r = _rho(pij, rho0, a, b)
                    dr = _drho_dp(pij, rho0, a, b)
                    pstar = (base - kk * hij * (r - dr * pij)) / (ap + kk * hij * dr)
                    pn = pij + omega * (pstar - pij)
                    if pn > 0.0:
                        dp += abs(pn - pij)
                        psum += pn
                        dth += 1.0 - theta[i, j]
                        p[i, j] = pn
                        theta[i, j] = 1.0
                        continue
                    dp += pij
                    p[i, j] = 0.0
                if kk > 0.0:
                    th = base / (kk * rho0 * hij)
                    if th > 1.0:
                        th = 1.0  # refilled: the node carries pressure from the next sweep on
                    elif th < 0.0:
                        th = 0.0
                    dth += abs(th - theta[i, j])
                    theta[i, j] = th
        since += 1
        if not np.isfinite(psum):
            return sweep, np.inf, False
        change = (dp / psum if psum > 0.0 else (0.0 if dp == 0.0 else np.inf)) + dth / max(n_free, 1)
        if change <= tol:
            if not variable or since == 1:
                return sweep, change, True
            _assemble(p, h, zero, zero, 0.0, dx, dy, 0.0, eta_t, k, z, p_r, rho0, a, b, free, frac, coef)
            since = 0
        elif variable and since >= refresh:
            _assemble(p, h, zero, zero, 0.0, dx, dy, 0.0, eta_t, k, z, p_r, rho0, a, b, free, frac, coef)
            since = 0
    return max_sweeps, change, False


def _check_cavitation(cavitation, h_t, density_rate, levelset, p_cav) -> bool:
    if cavitation not in ("reynolds", "jfo"):
        raise ModelInputError(
            f"cavitation = {cavitation!r}: expected 'reynolds' (Swift-Stieber) or 'jfo' (mass conserving)"
        )
    if cavitation == "jfo":
        if h_t is not None or density_rate is not None:
            raise ModelInputError("cavitation 'jfo' takes its time dependence as content_rate, not h_t/density_rate")
        if levelset is not None:
            raise ModelInputError("cavitation 'jfo' works on the rectangular grid only (no levelset)")
        if p_cav != 0.0:
            raise ModelInputError(f"cavitation 'jfo' ruptures at ambient pressure: p_cav must be 0, not {p_cav!r}")
    return cavitation == "jfo"


def _jfo_inputs(shape, theta0, content_rate, free):
    theta = np.ones(shape) if theta0 is None else np.array(theta0, dtype=float, copy=True)
    if theta.shape != shape or not np.all(np.isfinite(theta)) or theta.min() < 0 or theta.max() > 1:
        raise ModelInputError(f"theta0 must be finite fractions in [0, 1] of the grid shape {shape}")
    theta[~free] = 1.0
    if content_rate is None:
        return theta, 0.0, np.zeros(shape)
    c0 = float(content_rate[0])
    if c0 < 0:
        raise ModelInputError(f"content_rate c0 = {c0!r} 1/s: expected >= 0 (an implicit time-step factor)")
    return theta, c0, np.ascontiguousarray(np.broadcast_to(np.asarray(content_rate[1], float), shape))


def solve(
    h: np.ndarray,
    dx: float,
    dy: float,
    *,
    rheology: Rheology,
    u_mean: float = 0.0,
    h_t: np.ndarray | float | None = None,
    density_rate: tuple[float, np.ndarray | float] | None = None,
    levelset: np.ndarray | None = None,
    p0: np.ndarray | None = None,
    p_cav: float = 0.0,
    omega: float | None = None,
    tol: float = 1e-6,
    max_sweeps: int = 20000,
    refresh: int = 4,
    cavitation: str = "reynolds",
    theta0: np.ndarray | None = None,
    content_rate: tuple[float, np.ndarray | float] | None = None,
) -> ReynoldsResult:
    """Solve the Reynolds equation by projected SOR (numba).

    Parameters
    ----------
    h : ndarray, shape (nx, ny)
        Film thickness at the grid nodes, m; ``x`` (axis 0) is the
        entrainment direction.  Must be > 0 inside the domain.
    dx, dy : float
        Node spacings, m.
    rheology : Rheology
        Lubricant laws (``model.lubricant.rheology(...)`` or
        ``Rheology.constant(eta)``).
    u_mean : float
        Mean entrainment speed ``(u1 + u2)/2`` along ``+x``, m/s.
    h_t : ndarray or float, optional
        ``dh/dt`` at the nodes, m/s (negative = squeezing).
    density_rate : (c0, r), optional
        ``drho/dt = c0 (rho(p) - rho0) + r`` (1/s, kg/m^3/s) from the
        time-stepping formula (backward Euler: ``c0 = 1/dt``,
        ``r = -(rho_old - rho0)/dt``); omitted: density constant in time.
    levelset : ndarray, optional
        ``phi < 0`` marks the lubricated domain; ``p = 0`` on ``phi = 0``.
    p0 : ndarray, optional
        Starting pressure (warm start), Pa.
    p_cav : float
        Cavitation pressure (gauge, <= 0), Pa.
    omega : float, optional
        Over-relaxation factor; default :func:`optimal_omega` of the grid.
    tol : float
        Stop when ``sum|dp| / sum|p|`` of a sweep is at most ``tol``.
    max_sweeps : int
        Sweep limit; the result says whether ``tol`` was reached.
    refresh : int
        Sweeps between evaluations of the lubricant laws.
    cavitation : "reynolds" | "jfo"
        ``"reynolds"``: Swift-Stieber, ``p >= p_cav`` (not mass conserving).
        ``"jfo"``: Jakobsson-Floberg-Olsson, mass conserving (Elrod-Adams
        p-theta form, :func:`_jfo_psor`): the film ruptures and re-forms
        with the content ``theta`` carried by the Couette flow; the Couette
        term is upwinded (first order); ``p_cav = 0``, no ``levelset``, and
        the time dependence through ``content_rate`` instead of
        ``h_t``/``density_rate``.
    theta0 : ndarray, optional
        Starting film content for ``"jfo"`` (default 1, full film).
    content_rate : (c0, r), optional
        ``"jfo"`` only: ``d(rho theta h)/dt = c0 rho theta h + r`` from the
        time-stepping formula (backward Euler: ``c0 = 1/dt``,
        ``r = -(rho theta h)_old / dt``); omitted: steady.

    Returns
    -------
    ReynoldsResult
    """
    jfo = _check_cavitation(cavitation, h_t, density_rate, levelset, p_cav)
    h, ht, c0, rh, free, phi, p = _prepare(h, dx, dy, u_mean, h_t, rheology, density_rate, levelset, p0, p_cav)
    frac = _fractions(free, phi)
    if omega is None:
        omega = optimal_omega(h.shape[0], h.shape[1], dx, dy)
    if not (0.0 < omega < 2.0):
        raise ModelInputError(f"omega = {omega!r}: the SOR factor must lie in (0, 2)")
    coef = np.zeros((6,) + h.shape)
    sor = (float(omega), float(tol), int(max_sweeps), int(refresh))
    if jfo:
        theta, c0, hist = _jfo_inputs(h.shape, theta0, content_rate, free)
        return _solve_jfo(p, theta, coef, free, sor, h, hist, c0, dx, dy, u_mean, rheology, frac)
    return _solve_swift_stieber(p, coef, free, sor, p_cav, h, ht, rh, c0, dx, dy, u_mean, rheology, frac)


def _solve_jfo(p, theta, coef, free, sor, h, hist, c0, dx, dy, u_mean, rheology: Rheology, frac) -> ReynoldsResult:
    """The mass-conserving solve of :func:`solve` (``sor``: omega, tol, max_sweeps, refresh)."""
    omega, tol, max_sweeps, refresh = sor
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
        hist,
        c0,
        float(dx),
        float(dy),
        float(u_mean),
        *rheology.as_tuple(),
        frac,
    )
    return ReynoldsResult(
        p=p,
        load=float(p.sum() * dx * dy),
        sweeps=int(sweeps),
        change=float(change),
        converged=bool(ok),
        theta=theta,
    )


def _solve_swift_stieber(
    p, coef, free, sor, p_cav, h, ht, rh, c0, dx, dy, u_mean, rheology: Rheology, frac
) -> ReynoldsResult:
    """The Swift-Stieber solve of :func:`solve` (``sor``: omega, tol, max_sweeps, refresh)."""
    omega, tol, max_sweeps, refresh = sor
    sweeps, change, ok = _psor(
        p,
        coef,
        free,
        omega,
        float(p_cav),
        tol,
        max_sweeps,
        refresh,
        h,
        ht,
        rh,
        c0,
        float(dx),
        float(dy),
        float(u_mean),
        *rheology.as_tuple(),
        frac,
    )
    return ReynoldsResult(
        p=p, load=float(p.sum() * dx * dy), sweeps=int(sweeps), change=float(change), converged=bool(ok)
    )


# --------------------------------------------------------------------------- reference


def _assemble_reference(p, h, ht, rh, c0, dx, dy, u_mean, rheo: Rheology, free, frac):
    """The discrete equations of :func:`_assemble`, written with numpy."""
    rho = rheo.rho0 * (1.0 + rheo.a * p / (1.0 + rheo.b * p))
    eta = rheo.eta_t * np.exp(rheo.k * ((1.0 + p / rheo.p_r) ** rheo.z - 1.0))
    drho = rheo.rho0 * rheo.a / (1.0 + rheo.b * p) ** 2
    g = rho * h**3 / eta
    rhoh = rho * h
    c = (slice(1, -1), slice(1, -1))
    nbr = {
        "e": (slice(2, None), slice(1, -1)),
        "w": (slice(None, -2), slice(1, -1)),
        "n": (slice(1, -1), slice(2, None)),
        "s": (slice(1, -1), slice(None, -2)),
    }
    fe, fw, fn, fs = (frac[k][c] for k in range(4))
    gface = {key: g[c] + 0.5 * f * (g[nbr[key]] - g[c]) for key, f in zip("ewns", (fe, fw, fn, fs), strict=True)}
    mx = 0.5 * (fe + fw) * dx
    my = 0.5 * (fn + fs) * dy
    a = {
        "e": gface["e"] / (fe * dx * mx),
        "w": gface["w"] / (fw * dx * mx),
        "n": gface["n"] / (fn * dy * my),
        "s": gface["s"] / (fs * dy * my),
    }
    rhs = 12.0 * u_mean * (rhoh[nbr["e"]] - rhoh[nbr["w"]]) / (2.0 * dx)
    excess = rheo.rho0 * rheo.a * p / (1.0 + rheo.b * p)
    rhs = rhs + 12.0 * (rho[c] * ht[c] + h[c] * (c0 * (excess[c] - drho[c] * p[c]) + rh[c]))
    ap = a["e"] + a["w"] + a["n"] + a["s"] + 12.0 * h[c] * c0 * drho[c]
    return a, ap, -rhs


def solve_reference(
    h: np.ndarray,
    dx: float,
    dy: float,
    *,
    rheology: Rheology,
    u_mean: float = 0.0,
    h_t: np.ndarray | float | None = None,
    density_rate: tuple[float, np.ndarray | float] | None = None,
    levelset: np.ndarray | None = None,
    p0: np.ndarray | None = None,
    p_cav: float = 0.0,
    tol: float = 1e-10,
    max_iter: int = 200,
    cavitation: str = "reynolds",
    theta0: np.ndarray | None = None,
    content_rate: tuple[float, np.ndarray | float] | None = None,
) -> ReynoldsResult:
    """Solve the same discrete problem as :func:`solve` with numpy/scipy:
    sparse LU inside a primal-dual active-set loop (cavitation) inside a
    fixed-point loop (lubricant laws).  Parameters as :func:`solve`;
    ``max_iter`` bounds the outer loops.  For ``cavitation="jfo"`` the
    active set splits the nodes into full-film ones (unknown p) and
    cavitated ones (unknown content theta) instead."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    jfo = _check_cavitation(cavitation, h_t, density_rate, levelset, p_cav)
    h, ht, c0, rh, free, phi, p = _prepare(h, dx, dy, u_mean, h_t, rheology, density_rate, levelset, p0, p_cav)
    frac = _fractions(free, phi)
    if jfo:
        theta, c0, hist = _jfo_inputs(h.shape, theta0, content_rate, free)
        return _jfo_reference(p, theta, h, hist, c0, dx, dy, u_mean, rheology, free, frac, tol, max_iter)
    nx, ny = h.shape
    inner = free[1:-1, 1:-1]
    idx = -np.ones((nx, ny), dtype=np.int64)
    idx[free] = np.arange(int(free.sum()))
    n = int(free.sum())
    iic, jjc = np.nonzero(free)
    offsets = {"e": (1, 0), "w": (-1, 0), "n": (0, 1), "s": (0, -1)}
    cav = np.zeros(n, dtype=bool)
    change = np.inf
    it = 0
    converged = False
    variable = rheology.k != 0.0 or rheology.a != 0.0
    for it in range(1, max_iter + 1):  # noqa: B007 - the count is reported after the loop
        a, ap, b = _assemble_reference(p, h, ht, rh, c0, dx, dy, u_mean, rheology, free, frac)
        ap_f, b_f = ap[inner], b[inner]
        rows, cols, vals = [np.arange(n)], [np.arange(n)], [ap_f]
        for key, (di, dj) in offsets.items():
            coeff = a[key][inner]
            nb = idx[iic + di, jjc + dj]
            ok = nb >= 0
            rows.append(np.arange(n)[ok])
            cols.append(nb[ok])
            vals.append(-coeff[ok])
        A = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
        # primal-dual active set for p >= p_cav, A p - b >= 0, complementary
        for _ in range(max(4 * n, 50)):
            act = ~cav
            x = np.full(n, float(p_cav))
            if act.any():
                Aaa = A[act][:, act]
                rhs = b_f[act] - A[act][:, cav] @ x[cav]
                x[act] = spla.spsolve(Aaa.tocsc(), rhs)
            w = A @ x - b_f  # multiplier of the constraint; 0 on the active nodes
            new_cav = (act & (x < p_cav)) | (cav & (w > 0.0))
            if np.array_equal(new_cav, cav):
                break
            cav = new_cav
        x = np.maximum(x, p_cav)
        p_new = np.zeros((nx, ny))
        p_new[free] = x
        dsum = np.abs(p_new - p).sum()
        psum = np.abs(p_new).sum()
        change = dsum / psum if psum > 0 else (0.0 if dsum == 0 else np.inf)
        p = p_new
        if not variable or change <= tol:
            converged = True
            break
    return ReynoldsResult(p=p, load=float(p.sum() * dx * dy), sweeps=it, change=float(change), converged=converged)


def _jfo_reference(p, theta, h, hist, c0, dx, dy, u_mean, rheo: Rheology, free, frac, tol, max_iter):
    """Active-set solution of the discrete JFO problem of :func:`_jfo_psor`."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    nx, ny = h.shape
    n = int(free.sum())
    idx = -np.ones((nx, ny), dtype=np.int64)
    idx[free] = np.arange(n)
    ii, jj = np.nonzero(free)
    ku = 12.0 * abs(u_mean) / dx
    kk = ku + 12.0 * c0
    up = -1 if u_mean >= 0.0 else 1
    full = (p[free] > 0) | (theta[free] >= 1.0)
    zero = np.zeros(h.shape)
    change, it, converged = np.inf, 0, False
    variable = rheo.k != 0.0 or rheo.a != 0.0
    for it in range(1, max_iter + 1):  # noqa: B007 - the count is reported after the loop
        a, ap, _ = _assemble_reference(p, h, zero, zero, 0.0, dx, dy, 0.0, rheo, free, frac)
        inner = free[1:-1, 1:-1]
        a = {key: v[inner] for key, v in a.items()}
        ap = ap[inner]
        rho = rheo.rho0 * (1.0 + rheo.a * p / (1.0 + rheo.b * p))
        drho = rheo.rho0 * rheo.a / (1.0 + rheo.b * p) ** 2
        lin0 = (rho - drho * p) * h  # content of a full-film node: lin0 + lin1 p
        lin1 = drho * h
        for _ in range(max(4 * n, 50)):
            rows, cols, vals = [], [], []
            rhs = 12.0 * hist[free].copy()
            rows.append(np.arange(n))
            cols.append(np.arange(n))
            # own unknown: p (full film) or the content c (cavitated)
            vals.append(np.where(full, -ap - kk * lin1[free], -kk))
            rhs += np.where(full, kk * lin0[free], 0.0)
            for key, (di, dj) in {"e": (1, 0), "w": (-1, 0), "n": (0, 1), "s": (0, -1)}.items():
                nb = idx[ii + di, jj + dj]
                ok = nb >= 0
                okf = ok.copy()
                okf[ok] = full[nb[ok]]  # a cavitated neighbour has p = 0
                rows.append(np.arange(n)[okf])
                cols.append(nb[okf])
                vals.append(a[key][okf])
            nb = idx[ii + up, jj]  # upwind content
            inside = nb >= 0
            rhs -= np.where(inside, 0.0, ku * rheo.rho0 * h[ii + up, jj])  # flooded supply from outside
            nbi = nb[inside]
            fu = np.zeros(n, dtype=bool)
            fu[inside] = full[nbi]
            rows.append(np.arange(n)[inside])
            cols.append(nbi)
            vals.append(np.where(fu[inside], ku * lin1[ii + up, jj][inside], ku))
            rhs -= np.where(inside & fu, ku * lin0[ii + up, jj], 0.0)
            A = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
            x = spla.spsolve(A.tocsc(), rhs)
            pf = np.where(full, x, 0.0)
            cap = rheo.rho0 * h[free]
            new_full = (full & (pf > 0.0)) | (~full & (x > cap))
            if np.array_equal(new_full, full):
                break
            full = new_full
        p_new = np.zeros(h.shape)
        p_new[free] = np.where(full, np.maximum(x, 0.0), 0.0)
        th = np.ones(h.shape)
        th[free] = np.where(full, 1.0, np.clip(x / cap, 0.0, 1.0))
        dsum = np.abs(p_new - p).sum()
        psum = p_new.sum()
        change = (dsum / psum if psum > 0 else 0.0) + np.abs(th - theta).sum() / max(n, 1)
        p, theta = p_new, th
        if not variable or change <= tol:
            converged = True
            break
    return ReynoldsResult(
        p=p, load=float(p.sum() * dx * dy), sweeps=it, change=float(change), converged=converged, theta=theta
    )
