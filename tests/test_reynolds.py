"""Reynolds solver against closed forms, with grid convergence, and the
numba solver against the independent numpy/scipy reference."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp
from scipy.optimize import brentq

from model.errors import ModelInputError
from model.lubricant import Rheology, rheology
from model.reynolds import solve, solve_reference
from model.spec import Lubricant

ETA = 0.03
LUB = Lubricant(eta0=0.01, rho0=850.0, roelands_z=0.6, roelands_s0=1.1, t0=373.15)


def slider(nx, m=1.0, *, B=0.01, ny=41, width=10.0, h_out=10e-6, U=5.0, rheo=None, tol=1e-10):
    """Plane slider h = h_out (1 + m (1 - x/B)), runner at U along +x; a pad
    ``width`` times as wide as long so that its centre line is the infinitely
    wide slider (side leakage decays like exp(-pi y / B))."""
    x = np.linspace(0.0, B, nx)
    y = np.linspace(0.0, width * B, ny)
    h = np.outer(h_out * (1 + m * (1 - x / B)), np.ones(ny))
    res = solve(h, x[1] - x[0], y[1] - y[0], rheology=rheo or Rheology.constant(ETA), u_mean=U / 2, tol=tol)
    return x, res.p[:, ny // 2], res


# ------------------------------------------------------------------ plane slider


def test_plane_slider_load_and_grid_convergence():
    B, U, h_out = 0.01, 5.0, 10e-6
    closed = 6.0 / 1.0**2 * (np.log(2.0) - 2.0 / 3.0)  # 6/m^2 [ln(1+m) - 2m/(2+m)], m = 1
    assert closed == pytest.approx(0.1589, abs=1e-4)
    errs = []
    for nx in (21, 41, 81):
        x, p, res = slider(nx)
        assert res.converged
        w = np.trapezoid(p, x) * h_out**2 / (ETA * U * B**2)
        errs.append(abs(w / closed - 1))
    assert errs[-1] < 1e-3  # well inside 1 %
    # second order: each halving of the spacing cuts the error about 4x
    assert errs[0] / errs[1] > 3.5 and errs[1] / errs[2] > 3.5


@pytest.mark.parametrize("m", [0.5, 2.0, 4.0])
def test_plane_slider_other_ratios_and_profile(m):
    B, U, h_out = 0.01, 5.0, 10e-6
    x, p, _ = slider(81, m)
    closed = 6.0 / m**2 * (np.log(1 + m) - 2 * m / (2 + m))
    assert np.trapezoid(p, x) * h_out**2 / (ETA * U * B**2) == pytest.approx(closed, rel=3e-3)
    # pressure profile, closed form of the inclined slider (X = x/B):
    # p = 6 eta U B / h_out^2  m X (1 - X) / ((2 + m) (1 + m (1 - X))^2)
    X = x / B
    exact = 6 * ETA * U * B / h_out**2 * m * X * (1 - X) / ((2 + m) * (1 + m * (1 - X)) ** 2)
    np.testing.assert_allclose(p, exact, atol=2e-3 * exact.max())


# ------------------------------------------------------------------ short journal bearing


def ocvirk(eps, *, R=0.025, c=25e-6, LD=1 / 40, U=10.0, nth=181, ny=21):
    L = 2 * R * LD
    th = np.linspace(0, 2 * np.pi, nth)
    y = np.linspace(-L / 2, L / 2, ny)
    h = np.outer(c * (1 + eps * np.cos(th)), np.ones(ny))
    res = solve(h, R * (th[1] - th[0]), y[1] - y[0], rheology=Rheology.constant(ETA), u_mean=U / 2, tol=1e-10)
    dA = R * (th[1] - th[0]) * (y[1] - y[0])
    w_r = -(res.p * np.cos(th)[:, None]).sum() * dA  # along the line of centres
    w_t = (res.p * np.sin(th)[:, None]).sum() * dA
    # Ocvirk (short bearing, Guembel/half-Sommerfeld cavitation)
    w_r0 = ETA * U * L**3 * eps**2 / (c**2 * (1 - eps**2) ** 2)
    w_t0 = np.pi * ETA * U * L**3 * eps / (4 * c**2 * (1 - eps**2) ** 1.5)
    return (
        np.hypot(w_r, w_t),
        np.arctan2(w_t, w_r),
        np.hypot(w_r0, w_t0),
        np.arctan(np.pi * np.sqrt(1 - eps**2) / (4 * eps)),
        res,
    )


@pytest.mark.parametrize("eps", [0.3, 0.6, 0.8])
def test_ocvirk_short_bearing_load_and_attitude(eps):
    w_c, phi_c, w0, phi0, res = ocvirk(eps, nth=181, ny=21)
    w_f, phi_f, _, _, res_f = ocvirk(eps, nth=361, ny=41)
    assert abs(w_f / w0 - 1) < 0.01
    assert abs(w_f / w0 - 1) < abs(w_c / w0 - 1)  # converging with the grid
    assert np.degrees(abs(phi_f - phi0)) < 0.3
    # Swift-Stieber: the divergent half cavitates, pressures never negative
    assert res_f.p.min() >= 0.0
    th = np.linspace(0, 2 * np.pi, 361)
    assert np.all(res_f.p[(th > np.pi * 1.05) & (th < np.pi * 1.95)] == 0.0)


# ------------------------------------------------------------------ squeeze films


def rect_squeeze_load(a, b, eta, V, h, terms=200):
    """Load of a rectangular plate a x b approaching at V: Poisson series."""
    n = np.arange(1, 2 * terms, 2)
    S = 12 * eta * V / h**3
    k = n * np.pi / a
    return float(np.sum(4 * S * a**2 / (np.pi**3 * n**3) * (2 / k) * (b - (2 / k) * np.tanh(k * b / 2))))


def test_rectangular_plate_squeeze_series_and_convergence():
    a, b, V, h0 = 0.02, 0.03, 1e-3, 15e-6
    exact = rect_squeeze_load(a, b, ETA, V, h0)
    errs = []
    for n in (11, 21, 41):
        x = np.linspace(0, a, n)
        y = np.linspace(0, b, int(1.5 * (n - 1)) + 1)
        res = solve(
            np.full((x.size, y.size), h0), x[1] - x[0], y[1] - y[0], rheology=Rheology.constant(ETA), h_t=-V, tol=1e-11
        )
        errs.append(abs(res.load / exact - 1))
    assert errs[-1] < 0.01
    assert errs[0] > errs[1] > errs[2]


def test_long_plate_squeeze_per_unit_length():
    a, V, h0 = 0.01, 2e-3, 8e-6
    x = np.linspace(0, a, 61)
    y = np.linspace(0, 12 * a, 61)
    res = solve(
        np.full((x.size, y.size), h0), x[1] - x[0], y[1] - y[0], rheology=Rheology.constant(ETA), h_t=-V, tol=1e-11
    )
    per_length = np.trapezoid(res.p[:, 30], x)
    assert per_length == pytest.approx(ETA * V * a**3 / h0**3, rel=1e-3)  # W/l = eta V a^3 / h^3


def disk(n, *, R=0.02, V=1e-3, h0=20e-6, eta=ETA):
    x = np.linspace(-1.1 * R, 1.1 * R, n)
    X, Y = np.meshgrid(x, x, indexing="ij")
    res = solve(
        np.full((n, n), h0),
        x[1] - x[0],
        x[1] - x[0],
        rheology=Rheology.constant(eta),
        h_t=-V,
        levelset=np.hypot(X, Y) - R,
        tol=1e-11,
    )
    return res


def test_disk_squeeze_closed_form_and_convergence():
    R, V, h0 = 0.02, 1e-3, 20e-6
    w0 = 3 * np.pi * ETA * R**4 * V / (2 * h0**3)  # W = 3 pi eta R^4 V / (2 h^3)
    p0 = 3 * ETA * V * R**2 / h0**3  # p(r) = 3 eta V (R^2 - r^2) / h^3
    errs = []
    for n in (21, 41, 81):
        res = disk(n)
        errs.append(abs(res.load / w0 - 1))
        assert res.p[n // 2, n // 2] == pytest.approx(p0, rel=2e-3)
    assert errs[-1] < 1e-3
    assert errs[0] > errs[1] > errs[2]


def test_constant_load_disk_squeeze_history():
    """h(t) under a constant load: 1/h^2 = 1/h0^2 + 4 W t / (3 pi eta R^4)."""
    R, h0, W = 0.02, 20e-6, 2000.0
    unit = disk(41, R=R, V=1.0, h0=1.0).load  # load for V = 1 at h = 1; scales as V / h^3 (linear problem)
    t_end = 0.1
    sol = solve_ivp(lambda t, h: [-W * h[0] ** 3 / unit], (0, t_end), [h0], rtol=1e-10, atol=1e-16, dense_output=True)
    t = np.linspace(0, t_end, 6)
    exact = (1 / h0**2 + 4 * W * t / (3 * np.pi * ETA * R**4)) ** -0.5
    np.testing.assert_allclose(sol.sol(t)[0], exact, rtol=5e-3)
    assert exact[-1] < 0.5 * h0  # the film really thins


# ------------------------------------------------------------------ lubricant laws in the solver


def test_piezoviscous_slider_obeys_reduced_pressure():
    """For any eta(p) (incompressible), q = int_0^p eta0/eta dp solves the
    iso-viscous problem: the Roelands solution maps onto it."""
    rheo = rheology(LUB, 373.15, compressible=False)
    kw = dict(B=0.01, h_out=2e-6, U=10.0, ny=21, width=8.0)
    x, p_iso, _ = slider(161, rheo=Rheology.constant(rheo.eta_t), **kw)
    _, p_roe, res = slider(161, rheo=rheo, **kw)
    assert res.converged and p_roe.max() > 1.5 * p_iso.max()  # a strong effect (p ~ 1e8 Pa)
    q = np.array([quad(lambda s: rheo.eta_t / rheo.viscosity(s), 0, pi)[0] for pi in p_roe])
    np.testing.assert_allclose(q, p_iso, atol=3e-3 * p_iso.max())


def test_compressible_piezoviscous_slider_against_ode():
    """Roelands + Dowson-Higginson, infinitely wide slider: rho h^3/(12 eta) p'
    = U_m (rho h - m) with p(0) = p(B) = 0 (shooting on the flux m)."""
    rheo = rheology(LUB, 363.15)
    B, h_out, U, m_r = 0.01, 3e-6, 10.0, 1.0
    h = lambda s: h_out * (1 + m_r * (1 - s / B))  # noqa: E731

    def shoot(flux):
        def f(s, p):
            return [
                12
                * rheo.viscosity(p[0])
                * (U / 2)
                * (rheo.density(p[0]) * h(s) - flux)  # noqa: E731
                / (rheo.density(p[0]) * h(s) ** 3)
            ]

        return solve_ivp(f, (0, B), [0.0], rtol=1e-10, atol=1.0, dense_output=True)

    flux = brentq(lambda fl: shoot(fl).y[0, -1], 850 * h_out, 850 * 2 * h_out, xtol=1e-16)
    sol = shoot(flux)
    x, p, res = slider(161, B=B, h_out=h_out, U=U, ny=21, width=8.0, rheo=rheo)
    assert res.converged
    np.testing.assert_allclose(p, sol.sol(x)[0], atol=3e-3 * p.max())


def test_density_rate_fixed_point_is_consistent():
    """drho/dt = c0 (rho(p) - rho(p*)) vanishes at the solution p*: the
    implicit density term must then leave the solution unchanged (the
    history r is given with the excess over rho0, as the API asks)."""
    rheo = rheology(LUB, 373.15)
    x, _, res = slider(41, h_out=3e-6, rheo=rheo, ny=11, width=4.0)
    h = np.outer(3e-6 * (2 - x / 0.01), np.ones(11))
    c0 = 1 / 5e-6
    r = -c0 * (rheo.density(res.p) - rheo.rho0)
    again = solve(h, x[1] - x[0], 0.04 / 10, rheology=rheo, u_mean=2.5, density_rate=(c0, r), p0=None, tol=1e-12)
    np.testing.assert_allclose(again.p, res.p, atol=1e-6 * res.p.max())


# ------------------------------------------------------------------ numba vs reference, warm start


def skirt_like_problem(n=(24, 14)):
    """A tilted barrel pad with wedge, squeeze, cavitation and full rheology."""
    nx, ny = n
    L = 0.03
    x = np.linspace(0, L, nx)
    psi = np.linspace(-0.5, 0.5, ny)
    prof = np.interp(x / L, [0, 0.4, 1], [20e-6, 0, 30e-6])
    e = 40e-6 + (10e-6 - 40e-6) * x / L
    h = 50e-6 + prof[:, None] - e[:, None] * np.cos(psi)[None, :]
    ht = -(0.02 + (-0.05 - 0.02) * x / L)[:, None] * np.cos(psi)[None, :]
    rho_old = np.full((nx, ny), 851.0)
    return h, ht, x[1] - x[0], 0.048 * (psi[1] - psi[0]), rho_old


def test_numba_matches_reference_with_cavitation_and_rheology():
    h, ht, dx, dy, rho_old = skirt_like_problem()
    rheo = rheology(LUB, 373.15)
    kw = dict(rheology=rheo, u_mean=-4.0, h_t=ht, density_rate=(1 / 5e-6, -(rho_old - rheo.rho0) / 5e-6))
    fast = solve(h, dx, dy, tol=1e-12, **kw)
    ref = solve_reference(h, dx, dy, tol=1e-12, **kw)
    assert fast.converged and ref.converged
    cav = fast.cavitated[1:-1, 1:-1]
    assert 0.1 < cav.mean() < 0.9  # both regimes present
    np.testing.assert_allclose(fast.p, ref.p, atol=1e-7 * ref.p.max())
    assert fast.load == pytest.approx(ref.load, rel=1e-8)
    np.testing.assert_array_equal(fast.cavitated, ref.cavitated)


def test_disk_reference_matches():
    n, R = 31, 0.02
    x = np.linspace(-1.1 * R, 1.1 * R, n)
    X, Y = np.meshgrid(x, x, indexing="ij")
    kw = dict(rheology=Rheology.constant(ETA), h_t=-1e-3, levelset=np.hypot(X, Y) - R)
    h = np.full((n, n), 20e-6) + 5e-6 * X / R  # a tilted disk
    np.testing.assert_allclose(
        solve(h, x[1] - x[0], x[1] - x[0], tol=1e-12, **kw).p,
        solve_reference(h, x[1] - x[0], x[1] - x[0], **kw).p,
        rtol=1e-7,
        atol=1e-3,
    )


def test_warm_start_converges_faster():
    h, ht, dx, dy, _ = skirt_like_problem()
    rheo = rheology(LUB, 373.15)
    cold = solve(h, dx, dy, rheology=rheo, u_mean=-4.0, h_t=ht, tol=1e-8)
    again = solve(h, dx, dy, rheology=rheo, u_mean=-4.0, h_t=ht, tol=1e-8, p0=cold.p)
    assert again.sweeps <= 2
    near = solve(h * 1.001, dx, dy, rheology=rheo, u_mean=-4.0, h_t=ht, tol=1e-8, p0=cold.p)
    colder = solve(h * 1.001, dx, dy, rheology=rheo, u_mean=-4.0, h_t=ht, tol=1e-8)
    assert near.sweeps < 0.7 * colder.sweeps
    np.testing.assert_allclose(near.p, colder.p, atol=1e-5 * colder.p.max())
    assert cold.p is not again.p  # inputs are not mutated
    assert np.all(cold.p >= 0)


def test_bad_inputs():
    h = np.full((10, 10), 1e-5)
    with pytest.raises(ModelInputError, match="h > 0"):
        solve(np.where(np.eye(10, dtype=bool), -1e-6, h), 1e-3, 1e-3, rheology=Rheology.constant(ETA))
    with pytest.raises(ModelInputError, match="shape"):
        solve(h, 1e-3, 1e-3, rheology=Rheology.constant(ETA), p0=np.zeros((5, 5)))
    with pytest.raises(ModelInputError, match="p_cav"):
        solve(h, 1e-3, 1e-3, rheology=Rheology.constant(ETA), p_cav=1e5)
    with pytest.raises(ModelInputError, match="omega"):
        solve(h, 1e-3, 1e-3, rheology=Rheology.constant(ETA), omega=2.5)
    with pytest.raises(ModelInputError, match="spacings"):
        solve(h, 0.0, 1e-3, rheology=Rheology.constant(ETA))
    with pytest.raises(ModelInputError, match="rheology"):
        solve(h, 1e-3, 1e-3, rheology=None)


# ------------------------------------------------------------------ mass-conserving cavitation (JFO)


def wide_pad(hfun, nx, *, B=0.01, U=5.0, ny=21, **kw):
    x = np.linspace(0.0, B, nx)
    y = np.linspace(0.0, 8 * B, ny)
    h = np.outer(hfun(x), np.ones(ny))
    res = solve(
        h, x[1] - x[0], y[1] - y[0], rheology=Rheology.constant(ETA), u_mean=U / 2, tol=1e-11, max_sweeps=400000, **kw
    )
    assert res.converged
    return x, res.p[:, ny // 2], res


def test_jfo_equals_swift_stieber_without_reformation():
    """Convergent-divergent film, flooded inlet: JFO and Reynolds rupture
    alike (p = dp/dx = 0) and nothing re-forms, so the loads agree; JFO's
    upwind Couette term is first order (Richardson-extrapolated here), and
    downstream of the rupture theta h is the Couette flux, constant."""
    B = 0.01
    hfun = lambda s: 5e-6 + (s - B / 2) ** 2 / 2.0  # noqa: E731  (parabola, R = 1 m)
    loads, errs = [], []
    for nx in (161, 321):
        x, pr, _ = wide_pad(hfun, nx)
        _, pj, res = wide_pad(hfun, nx, cavitation="jfo")
        loads.append((np.trapezoid(pj, x), np.trapezoid(pr, x)))
        errs.append(abs(loads[-1][0] / loads[-1][1] - 1))
        th = res.theta[:, 10]
        cav = np.nonzero(pj == 0)[0]
        cav = cav[(cav > np.argmax(pj)) & (cav < nx - 1)]
        flux = th[cav] * hfun(x[cav])
        np.testing.assert_allclose(flux, flux[0], rtol=1e-9)
        assert hfun(x[cav[0] - 1]) < flux[0] / th[cav[0]] and 0.5 < flux[0] / hfun(x[cav[0]]) <= 1.0
    assert errs[0] / errs[1] == pytest.approx(2.0, rel=0.1)  # first order
    richardson = 2 * loads[1][0] - loads[0][0]
    assert richardson == pytest.approx(loads[1][1], rel=2e-3)


def test_jfo_reformation_against_semi_analytic_solution():
    """Pocket then exit constriction: the film ruptures at the inlet and
    carries theta h = h_in through the pocket; it re-forms at x_r where the
    flux balance int_{x_r}^{B} (h - h_in)/h^3 dx = 0 allows p(B) = 0, and
    p = 6 eta U int_{x_r}^x (h - h_in)/h^3 downstream.  Swift-Stieber,
    blind to the missing oil, carries about ten times the load."""
    B, U = 0.01, 5.0
    um = lambda X: 10.0 + 20.0 * np.sin(np.pi * X) ** 2 - 2.0 * X**3  # noqa: E731  film in um, X = x/B
    hfun = lambda s: 1e-6 * um(s / B)  # noqa: E731
    kern = lambda X: (um(X) - 10.0) / um(X) ** 3  # noqa: E731  in um^-2
    xr = brentq(lambda X: quad(kern, X, 1.0, limit=200)[0], 0.4, 0.95)
    exact = lambda X: 6 * ETA * U * B * 1e12 * quad(kern, xr, X, limit=200)[0] if xr < X else 0.0  # noqa: E731
    loads, errs = [], []
    for nx in (161, 321):
        x, pj, res = wide_pad(hfun, nx, cavitation="jfo")
        ex = np.array([exact(X) for X in x / B])
        w0 = np.trapezoid(ex, x)
        loads.append(np.trapezoid(pj, x))
        errs.append(abs(loads[-1] / w0 - 1))
        assert np.abs(pj - ex).max() < 0.12 * ex.max()
        cav = (x > 0) & (x < (xr - 0.05) * B)
        np.testing.assert_allclose(res.theta[cav, 10] * hfun(x[cav]), 10e-6, rtol=1e-9)  # h_c = h(0)
    assert errs[0] / errs[1] == pytest.approx(2.0, rel=0.1)
    assert 2 * loads[1] - loads[0] == pytest.approx(w0, rel=5e-3)
    x, pr, _ = wide_pad(hfun, 161)
    assert np.trapezoid(pr, x) > 5 * w0


def test_jfo_numba_matches_reference_with_time_term_and_rheology():
    h, _, dx, dy, _ = skirt_like_problem()
    rng = np.random.default_rng(1)
    theta0 = np.clip(rng.uniform(0.5, 1.2, h.shape), 0, 1)
    for rheo in (Rheology.constant(0.01, 850.0), rheology(LUB, 373.15)):
        for u in (-4.0, 3.0):
            kw = dict(
                rheology=rheo,
                u_mean=u,
                cavitation="jfo",
                theta0=theta0,
                content_rate=(1 / 5e-6, -850.0 * theta0 * h * 1.001 / 5e-6),
            )
            fast = solve(h, dx, dy, tol=1e-12, max_sweeps=100000, **kw)
            ref = solve_reference(h, dx, dy, tol=1e-12, **kw)
            assert fast.converged and ref.converged
            assert (fast.theta[1:-1, 1:-1] < 1).mean() > 0.2 and (fast.p[1:-1, 1:-1] > 0).mean() > 0.05
            np.testing.assert_allclose(fast.p, ref.p, atol=1e-9 * ref.p.max())
            np.testing.assert_allclose(fast.theta, ref.theta, atol=1e-9)


def test_jfo_bad_inputs():
    h = np.full((10, 10), 1e-5)
    with pytest.raises(ModelInputError, match="content_rate"):
        solve(h, 1e-3, 1e-3, rheology=Rheology.constant(ETA), cavitation="jfo", h_t=-1e-3)
    with pytest.raises(ModelInputError, match="levelset"):
        solve(h, 1e-3, 1e-3, rheology=Rheology.constant(ETA), cavitation="jfo", levelset=-np.ones((10, 10)))
    with pytest.raises(ModelInputError, match="cavitation"):
        solve(h, 1e-3, 1e-3, rheology=Rheology.constant(ETA), cavitation="elrod")
    with pytest.raises(ModelInputError, match="theta0"):
        solve(h, 1e-3, 1e-3, rheology=Rheology.constant(ETA), cavitation="jfo", theta0=np.full((10, 10), 1.5))
