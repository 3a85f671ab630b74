"""Transient EHL model: mechanics limit cases, the implicit stepper against a
closed form, convergence in dt, energy bookkeeping of seed 004 eq 7, errors,
and (slow) the CRF450R cycle."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from model.cylinder_pressure import imep_from_torque, synthetic_pressure
from model.errors import ModelError, ModelInputError, ModelWarning
from model.lubricant import Rheology
from model.reynolds import solve
from model.spec import load_engine
from model.transient import (
    TRACE_COLUMNS,
    PistonMechanics,
    SkirtFilm,
    film_thickness,
    implicit_step,
    run_transient,
    skirt_pads,
    solve_transient,
)

SPEC = load_engine("honda-crf450r")
PRESSURE = synthetic_pressure(SPEC, 3500)
MECH = PistonMechanics(m=0.28, m_pin=0.07, inertia=3e-4, length=0.032, a=0.012, b=0.009, d_cog=0.0, d_p=0.0)


# ------------------------------------------------------------------ mechanics


def lateral_kinetic_hessian(mech: PistonMechanics) -> np.ndarray:
    """Hessian of T = 1/2 m e'(b)^2 + 1/2 (I + m d^2) beta'^2 + 1/2 m_pin e'(a)^2
    in (e_t', e_b'), written out independently of the equations of motion."""
    L = mech.length
    gb = np.array([1 - mech.b / L, mech.b / L])  # e'(b) = gb . u
    ga = np.array([1 - mech.a / L, mech.a / L])
    gt = np.array([1 / L, -1 / L])  # beta' = gt . u
    return (
        mech.m * np.outer(gb, gb)
        + (mech.inertia + mech.m * mech.d_cog**2) * np.outer(gt, gt)
        + mech.m_pin * np.outer(ga, ga)
    )


def generalised(mech):
    L, a = mech.length, mech.a
    return np.array([[1 - a / L, 1 / L], [a / L, -1 / L]])  # (F at pin, M about pin) -> (Q_t, Q_b)


@pytest.mark.parametrize("d_cog", [0.0, 0.8e-3])
def test_mass_matrix_is_the_kinetic_energy_hessian(d_cog):
    mech = dataclasses.replace(MECH, d_cog=d_cog)
    gm = generalised(mech) @ mech.mass_matrix()
    np.testing.assert_allclose(gm, gm.T, rtol=1e-12)  # symmetric: the moment row is consistent
    np.testing.assert_allclose(gm, lateral_kinetic_hessian(mech), rtol=1e-12)
    assert np.all(np.linalg.eigvalsh(gm) > 0)


def test_seed_004_moment_row_fails_the_translation_limit():
    """DESIGN errata: seed 004 eq 2 as printed is not a consistent rigid body."""
    m, I, L, a, b = MECH.m, MECH.inertia, MECH.length, MECH.a, MECH.b  # the pin has no moment about itself
    row = np.array([I / L + m * (a - b) * (1 - a / L), -(I / L + m * (a - b) * b / L)])
    needed = (a - b) * m  # moment of m A through the COG about the pin, per unit A (sign of beta)
    assert abs(row.sum() - needed) > 0.1 * abs(needed)
    assert MECH.mass_matrix()[1].sum() == pytest.approx(needed, rel=1e-12)


def test_limit_no_force_gives_no_acceleration():
    np.testing.assert_array_equal(MECH.accelerations(0.0, 0.0), [0.0, 0.0])


def test_limit_pure_translation():
    """A lateral force through the centre of gravity of piston + pin."""
    xi_c = (MECH.m * MECH.b + MECH.m_pin * MECH.a) / (MECH.m + MECH.m_pin)
    F = 750.0
    acc = MECH.accelerations(F, (MECH.a - xi_c) * F)
    np.testing.assert_allclose(acc, [F / (MECH.m + MECH.m_pin)] * 2, rtol=1e-12)


def test_limit_pure_tilt():
    """A pure couple turns the body about its centre of gravity."""
    xi_c = (MECH.m * MECH.b + MECH.m_pin * MECH.a) / (MECH.m + MECH.m_pin)
    i_g = MECH.inertia + MECH.m * (MECH.b - xi_c) ** 2 + MECH.m_pin * (MECH.a - xi_c) ** 2
    C = 2.5
    et, eb = MECH.accelerations(0.0, C)
    beta = (et - eb) / MECH.length
    assert beta == pytest.approx(C / i_g, rel=1e-12)
    lateral_at_cog = et - xi_c * beta
    assert abs(lateral_at_cog) < 1e-12 * abs(beta) * MECH.length
    # and about the pin when the pin is held (a pin reaction, no moment): pin moment of inertia
    i_pin = MECH.inertia + MECH.m * (MECH.a - MECH.b) ** 2
    u = np.array([MECH.a, -(MECH.length - MECH.a)])  # e'' field of a unit beta'' about the pin
    assert (MECH.mass_matrix() @ u)[1] == pytest.approx(i_pin, rel=1e-12)


def test_film_at_rest_stays_at_rest():
    """No side force, centred piston, entraining liner: TS and ATS films
    balance exactly and the piston does not move."""
    pads = skirt_pads(SPEC, (12, 8))
    film = SkirtFilm(pads, Rheology.constant(0.01, 850.0))
    e = v = np.zeros(2)
    e_prev, v_prev = e, v
    for n in range(20):
        scheme = "euler" if n == 0 else "bdf2"
        film.begin_step(-4.0, 1.5e5 if n else 1e5, -2e5 if n else -1e5, 0.5e5 if n else 0.0)
        res = implicit_step(film, scheme, 5e-6, e, v, e_prev, v_prev, MECH.mass_matrix(), np.zeros(2), np.zeros((2, 2)))
        assert res.ok
        film.accept()
        e_prev, v_prev, e, v = e, v, res.e, res.u
    np.testing.assert_array_equal(e, [0.0, 0.0])
    assert pads[0].p.max() > 1e3  # the films do carry pressure


def test_film_geometry():
    ts, ats = skirt_pads(SPEC, (9, 7))
    h = film_thickness(ts, 10e-6, -5e-6)
    # barrel profile of the spec: 20 um at the top, 0 at 40 %, 30 um at the bottom (piecewise linear)
    assert ts.profile[0] == pytest.approx(20e-6) and ts.profile[-1] == pytest.approx(30e-6)
    i = 3  # xi/L = 0.375: 1/16 of the way down from the crest's 0.4 towards the top
    assert ts.profile[i] == pytest.approx(20e-6 * (0.4 - 0.375) / 0.4, rel=1e-12)
    # pad centre: C + r(xi) - e(xi) with e linear between e_t and e_b; TS closes for e > 0
    e_i = 10e-6 + (-15e-6) * 0.375
    assert h[i, 3] == pytest.approx(SPEC.piston.clearance + ts.profile[i] - e_i, rel=1e-12)
    assert h[0, 3] < h[0, 0]  # towards the pad edges (cos psi < 1) the TS film opens
    # the eccentricity opens the ATS film as much as it closes the TS one
    both = film_thickness(ats, 10e-6, -5e-6) + h
    np.testing.assert_allclose(
        both, np.repeat(2 * (SPEC.piston.clearance + ts.profile)[:, None], 7, axis=1), rtol=1e-12
    )


# ------------------------------------------------------------------ stepper vs a closed form


class DiskFilm:
    """A circular disk squeezing a film: one DOF (the film thickness h, the
    disk moving in -h under a load).  The film interface of implicit_step."""

    row_scale = np.array([1.0])

    def __init__(self, R, eta, n=41):
        self.R, self.eta = R, eta
        x = np.linspace(-1.1 * R, 1.1 * R, n)
        X, Y = np.meshgrid(x, x, indexing="ij")
        self.phi = np.hypot(X, Y) - R
        self.dx = x[1] - x[0]
        self.p = None

    def hmin(self, e):
        return float(e[0])

    def forces(self, e, u):
        res = solve(
            np.full(self.phi.shape, e[0]),
            self.dx,
            self.dx,
            rheology=Rheology.constant(self.eta),
            h_t=float(u[0]),
            levelset=self.phi,
            p0=self.p,
            tol=1e-10,
        )
        self.p = res.p
        return np.array([res.load]), abs(res.load), res.converged

    def jacobian(self, e, u):
        res = solve(
            np.full(self.phi.shape, e[0]),
            self.dx,
            self.dx,
            rheology=Rheology.constant(self.eta),
            h_t=-1.0,
            levelset=self.phi,
            tol=1e-10,
        )
        return np.array([[-res.load]])  # load per unit approach speed, opposing


@pytest.mark.parametrize("scheme", ["bdf2", "euler"])
def test_stepper_constant_load_disk_squeeze(scheme):
    R, eta, h0, W = 0.02, 0.03, 20e-6, 2000.0
    film = DiskFilm(R, eta)
    mass = np.array([[1e-3]])  # nearly massless plate
    dt = 3e-4
    e = np.array([h0])
    v = np.zeros(1)
    # start on the inertia-free solution: V0 = 2 W h0^3 / (3 pi eta R^4)
    v = -np.array([2 * W * h0**3 / (3 * np.pi * eta * R**4)])
    e_prev, v_prev = e - dt * v, v
    hist = [h0]
    for n in range(150):
        res = implicit_step(
            film,
            scheme if n else "euler",
            dt,
            e,
            v,
            e_prev,
            v_prev,
            mass,
            np.array([-W]),
            np.zeros((1, 1)),
            tol=1e-8,
            max_newton=30,
        )
        assert res.ok, res.reason
        e_prev, v_prev, e, v = e, v, res.e, res.u
        hist.append(e[0])
    t = dt * np.arange(len(hist))
    exact = (1 / h0**2 + 4 * W * t / (3 * np.pi * eta * R**4)) ** -0.5  # 1/h^2 = 1/h0^2 + 4Wt/(3 pi eta R^4)
    assert exact[-1] < 0.5 * h0
    np.testing.assert_allclose(hist, exact, rtol=0.01 if scheme == "bdf2" else 0.02)


# ------------------------------------------------------------------ the coupled model


CYCLE_S = 720.0 / (6.0 * 3500.0)  # one engine cycle at 3500 rpm, s


def short_run(dt, t_end=96 * CYCLE_S / 3430, grid=(12, 8), **kw):
    steps = int(round(t_end / dt))  # 0.96 ms = 20.2 deg at 3500 rpm
    sol = solve_transient(SPEC, 3500, PRESSURE, dt=dt, cycles=1, grid=grid, max_steps=steps, out_deg=0.01, **kw)
    assert sol.diagnostics["dt_s"] == pytest.approx(dt, rel=1e-12)  # a whole number of steps per cycle: kept
    return sol


def test_convergence_in_dt():
    """BDF2 is second order: halving dt quarters the error of e at 20 deg
    (Newton and SOR tolerances tightened so that they do not mask it)."""
    tight = dict(tol=1e-8, reynolds_tol=1e-10, sensitivity_tol=1e-6)
    ref = short_run(CYCLE_S / 27440, **tight)
    t_end = ref.traces["time_s"][-1]
    errs = []
    for dt in (CYCLE_S / 3430, CYCLE_S / 6860, CYCLE_S / 13720):  # about 10, 5 and 2.5 us
        sol = short_run(dt, **tight)
        assert sol.traces["time_s"][-1] == pytest.approx(t_end, rel=1e-9)
        errs.append(
            np.abs(
                np.array([sol.traces["e_t_m"][-1], sol.traces["e_b_m"][-1]])
                - np.array([ref.traces["e_t_m"][-1], ref.traces["e_b_m"][-1]])
            ).max()
        )
    assert ref.traces["e_t_m"][-1] > 5e-6  # the piston has moved
    assert errs[0] / errs[1] > 3.0 and errs[1] / errs[2] > 3.0
    assert errs[1] < 0.01 * abs(ref.traces["e_t_m"][-1])


def test_energy_bookkeeping_over_a_cycle():
    """Seed 004 eq 7 summed over elements and steps is minus the work of the
    film forces on the piston, and the work of all forces is the change of
    the lateral kinetic energy."""
    sol = solve_transient(SPEC, 3500, PRESSURE, dt=1e-5, cycles=1, grid=(12, 8), initial_state=(0, 0, 0, 0), run_in=0)
    d = sol.diagnostics
    film_eq7 = sum(d["film_energy_signed_j"])
    assert film_eq7 == pytest.approx(-d["film_work_on_piston_j"], rel=1e-9)
    balance = d["film_work_on_piston_j"] + d["external_work_j"] - d["kinetic_energy_change_j"]
    assert abs(balance) < 1e-3 * abs(d["external_work_j"])
    # the squeezed-only energies of the traces are a part of the signed total's positive side
    squeezed = sol.traces["energy_ts_j"].sum() + sol.traces["energy_ats_j"].sum()
    assert squeezed >= film_eq7 > 0
    power = sol.traces["impact_power_ts_w"]
    np.testing.assert_allclose(power[1:], sol.traces["energy_ts_j"][1:] / (d["output_every_steps"] * d["dt_s"]))
    assert d["dt_s"] <= 1e-5 and CYCLE_S / d["dt_s"] == pytest.approx(d["steps"], abs=1e-6)


@pytest.mark.parametrize("cavitation", ["reynolds", "jfo"])
def test_traces_contract_and_reference_backend(cavitation):
    kw = dict(dt=5e-6, cycles=1, grid=(10, 6), max_steps=30, out_deg=0.1, cavitation=cavitation)
    fast = run_transient(SPEC, 3500, PRESSURE, **kw)
    assert tuple(fast) == TRACE_COLUMNS
    n = fast["time_s"].size
    assert all(v.shape == (n,) for v in fast.values())
    assert np.all(np.diff(fast["time_s"]) > 0) and np.all(fast["cycle"] == 0)
    assert np.all(fast["h_min_ts_m"] > 0) and np.all(fast["f_hyd_ts_n"] >= 0)
    ref = run_transient(SPEC, 3500, PRESSURE, backend="reference", **kw)
    np.testing.assert_allclose(ref["e_t_m"], fast["e_t_m"], rtol=1e-3, atol=1e-10)
    np.testing.assert_allclose(ref["f_hyd_ts_n"], fast["f_hyd_ts_n"], rtol=1e-3, atol=1e-3)


def test_jfo_film_ruptures_and_conserves_content_in_a_step():
    """Mass-conserving cavitation in the coupled model: after the power
    stroke's squeeze the ATS film (opening) has ruptured with theta < 1,
    and the solution of a step balances the content of the pad: the
    change of sum(rho theta h) over the step equals the flow in through the
    pad edges minus the flow out (both from the converged discrete fluxes)."""
    sol = solve_transient(
        SPEC, 3500, PRESSURE, dt=5e-6, cycles=1, grid=(12, 8), max_steps=300, cavitation="jfo", reynolds_tol=1e-10
    )
    assert np.isfinite(sol.traces["e_t_m"]).all()
    pads = skirt_pads(SPEC, (12, 8))
    film = SkirtFilm(pads, Rheology.constant(0.0115, 830.0), cavitation="jfo", reynolds_tol=1e-12, max_sweeps=100000)
    e = np.array([sol.traces["e_t_m"][-1], sol.traces["e_b_m"][-1]])
    u = np.array([sol.traces["e_t_dot_m_s"][-1], sol.traces["e_b_dot_m_s"][-1]])
    film.start(e - 5e-6 * u)
    dt, um = 5e-6, -3.0
    film.begin_step(um, 1 / dt, -1 / dt, 0.0)
    _, _, ok = film.forces(e, u)
    assert ok
    ats = pads[1]
    assert (ats.theta[1:-1, 1:-1] < 1).mean() > 0.2  # ruptured
    for pad, c_old in zip(pads, film.content_now, strict=True):
        c_new = 830.0 * pad.theta * pad.h
        inner = pad.free
        stored = ((c_new - c_old)[inner]).sum() * pad.dx * pad.dy / dt
        # flows across the edges of the free block: Poiseuille (from the edge nodes' p = 0) and upwind Couette
        g = 830.0 * pad.h**3 / 0.0115
        p = pad.p
        poiseuille = 0.0
        for sl_in, sl_out, d, width in (
            ((1, slice(1, -1)), (0, slice(1, -1)), pad.dx, pad.dy),
            ((-2, slice(1, -1)), (-1, slice(1, -1)), pad.dx, pad.dy),
            ((slice(1, -1), 1), (slice(1, -1), 0), pad.dy, pad.dx),
            ((slice(1, -1), -2), (slice(1, -1), -1), pad.dy, pad.dx),
        ):
            gf = 0.5 * (g[sl_in] + g[sl_out])
            poiseuille += (gf * (p[sl_out] - p[sl_in]) / d).sum() * width / 12.0  # inflow > 0
        c = 830.0 * pad.theta * pad.h
        # um < 0: the Couette flow runs towards -xi, entering at the bottom edge and leaving at the top
        couette = -um * (c[-1, 1:-1].sum() - c[1, 1:-1].sum()) * pad.dy
        assert stored == pytest.approx(poiseuille + couette, rel=1e-6, abs=1e-9 * abs(couette))


def test_measured_speed_trace_sets_the_crank_angle():
    """With a speed per angle the crank angle follows d(theta)/dt = 6 n(theta)."""
    from scipy.integrate import solve_ivp

    from model.cylinder_pressure import PressureTrace

    th = PRESSURE.crank_deg
    const = PressureTrace(th, PRESSURE.pressure, np.full(PRESSURE.pressure.shape, 3500.0))
    a = run_transient(SPEC, 3500, PRESSURE, grid=(10, 6), max_steps=40, out_deg=0.1)
    b = run_transient(SPEC, 1000, const, grid=(10, 6), max_steps=40, out_deg=0.1)  # the trace's speed wins
    np.testing.assert_allclose(b["crank_deg"], a["crank_deg"], atol=1e-9)
    np.testing.assert_allclose(b["e_t_m"], a["e_t_m"], rtol=1e-6, atol=1e-12)
    wobble = 3500.0 * (1 + 0.2 * np.sin(np.radians(2 * th)))[None, :]
    var = PressureTrace(th, PRESSURE.pressure, wobble)
    c = run_transient(SPEC, 3500, var, grid=(10, 6), max_steps=400, out_deg=0.5)
    rate = lambda t, y: [6.0 * float(var.speed_at(np.array([y[0]]))[0])]  # noqa: E731
    ode = solve_ivp(rate, (0, c["time_s"][-1]), [0.0], rtol=1e-10, atol=1e-9, dense_output=True)
    np.testing.assert_allclose(c["crank_deg"], ode.sol(c["time_s"])[0], atol=2e-3)


def test_errors():
    with pytest.raises(ModelInputError, match="unknown transient setting"):
        run_transient(SPEC, 3500, PRESSURE, grid=(10, 6), max_steps=5, tolerance=1e-3)
    with pytest.raises(ModelInputError, match="grid"):
        run_transient(SPEC, 3500, PRESSURE, grid=(3, 3), max_steps=5)
    for kw, key in (
        (dict(grid="40,20"), "grid"),
        (dict(dt="5e-6"), "dt"),
        (dict(cycles=1.5), "cycles"),
        (dict(max_newton=0), "max_newton"),
        (dict(omega="fast"), "omega"),
        (dict(initial_state=(0.0, 0.0)), "initial_state"),
        (dict(compressible=1), "compressible"),
    ):
        with pytest.raises(ModelInputError, match=key):
            run_transient(SPEC, 3500, PRESSURE, **{"grid": (10, 6), "max_steps": 5, **kw})
    with pytest.raises(ModelInputError, match="speed_rpm"):
        run_transient(SPEC, -10, PRESSURE, grid=(10, 6), max_steps=5)
    for kw, key in (
        (dict(run_in="sometimes"), "run_in"),
        (dict(run_in=-1), "run_in"),
        (dict(max_cycles=0), "max_cycles"),
        (dict(pre_roll_deg=720), "pre_roll_deg"),
        (dict(periodicity_tol=0), "periodicity_tol"),
        (dict(initial_state="warm"), "initial_state"),
        (dict(initial_state=object()), "initial_state"),
    ):
        with pytest.raises(ModelInputError, match=key):
            run_transient(SPEC, 3500, PRESSURE, grid=(10, 6), **kw)
    with pytest.raises(ModelInputError, match="max_steps = 5 truncates"):
        run_transient(SPEC, 3500, PRESSURE, grid=(10, 6), max_steps=5, run_in=2)
    with pytest.raises(ModelInputError, match="max_cycles = 1 with cycles = 1.*expected max_cycles >= 2"):
        run_transient(SPEC, 3500, PRESSURE, grid=(10, 6), cycles=1, max_cycles=1)
    varying = synthetic_pressure(SPEC, 3500, cycles=2, cov_imep=0.05, seed=0)  # run-in (2 cycles) + reported
    with pytest.raises(ModelInputError, match="max_cycles = 3 with cycles = 2.*expected max_cycles >= 4"):
        run_transient(SPEC, 3500, varying, grid=(10, 6), cycles=2, max_cycles=3)
    with pytest.raises(ModelError, match=r"crank angle .* deg \(step \d+ of"):
        run_transient(SPEC, 3500, PRESSURE, grid=(10, 6), max_steps=20, max_newton=1, tol=1e-12)
    with pytest.raises(ModelError, match=r"crank angle -35\d\.\d+ deg \(step 1 of \d+ of the pre-roll"):
        run_transient(SPEC, 3500, PRESSURE, grid=(10, 6), max_newton=1, tol=1e-12)
    with pytest.raises(ModelError, match="thinner than h_floor"):
        run_transient(SPEC, 3500, PRESSURE, grid=(10, 6), max_steps=400, h_floor=45e-6)


@pytest.mark.parametrize("rpm, torque", [(3500.0, 40.0), (4250.0, 42.0)])  # seed 004 sections 8.1, 8.2
def test_crf450r_cycle_shape(rpm, torque):
    """A periodic cycle (coarse grid, 10 us) with the pressure of the torque
    (peak 68-72 bar): six side-force reversals per cycle (seed 004 section
    8.1), eccentricities of tens of micrometres inside the clearance plus
    profile, and the acoustic columns obeying eqs 8-15."""
    pressure = synthetic_pressure(SPEC, rpm, imep=imep_from_torque(SPEC, torque, rpm), step_deg=0.25)
    assert 60e5 < pressure.pressure.max() < 80e5  # realistic SI peak (seed 004 Fig 11 axis: 80 bar)
    sol = solve_transient(SPEC, rpm, pressure, dt=1e-5, cycles=1, grid=(16, 8))
    tr, d = sol.traces, sol.diagnostics
    per = d["periodicity"]
    assert per["reached"] and per["last"] < 0.01 and per["cycles_run"] < 3  # half-cycle pre-roll + 2 cycles
    th = tr["crank_deg"]
    one = th < 720.0  # the cycle, without the sample closing it
    f = tr["side_force_n"][one]
    # reversals of a periodic force: sign changes around the cycle, the wrap from 720 to 0 included
    s = np.sign(f[np.abs(f) > 1.0])
    assert np.count_nonzero(s != np.roll(s, 1)) == 6
    for key in ("e_t_m", "e_b_m"):
        e = tr[key][one]
        assert 10e-6 < np.abs(e).max() < SPEC.piston.clearance + 30e-6
        assert abs(tr[key][-1] - tr[key][0]) < per["tolerance"] * SPEC.piston.clearance  # it closes on itself
    assert 1e3 < tr["side_force_n"].max() < 1e4  # kN range of seed 004 Fig 8
    assert np.nanmax(tr["lw_ts_db"]) > np.nanmax(tr["lw_ats_db"])  # the power-stroke slap on TS is the loudest
    check_acoustic_columns(tr, sol.diagnostics, grid=(16, 8))


# ------------------------------------------------------------------ periodicity

FAST = dict(grid=(10, 6), dt=2e-5)  # 0.42 deg steps: coarse, but the run-in behaves as on the fine grid
CENTRED = (0.0, 0.0, 0.0, 0.0)  # at rest at firing TDC, no pre-roll: the start-up of seed 004


def mismatch_from_traces(tr, k, clearance, speed_rpm):
    """Periodicity measure of cycle k against cycle k - 1, from the traces of
    a fixed run (each cycle sampled at the same crank angles)."""
    th = np.asarray(tr["crank_deg"])
    cur = (th > 720.0 * k + 1e-6) & (th <= 720.0 * (k + 1) + 1e-6)
    prev = (th > 720.0 * (k - 1) + 1e-6) & (th <= 720.0 * k + 1e-6)
    np.testing.assert_allclose(th[cur] - 720.0, th[prev], atol=1e-9)
    omega = 2 * np.pi * speed_rpm / 60
    pos = max(np.abs(tr[c][cur] - tr[c][prev]).max() for c in ("e_t_m", "e_b_m")) / clearance
    vel = max(np.abs(tr[c][cur] - tr[c][prev]).max() for c in ("e_t_dot_m_s", "e_b_dot_m_s")) / (clearance * omega)
    return pos, vel


@pytest.fixture(scope="module")
def fixed_three():
    """Three cycles from the centred start, no run-in, an unreachable tolerance: a warning."""
    with pytest.warns(
        ModelWarning,
        match=r"cycle 1 differs from the one before by [2-9]\.\d+ .* after 0 run-in "
        r"cycles \(run_in = 0\), tolerance periodicity_tol = 1e-09",
    ):
        return solve_transient(
            SPEC, 3500, PRESSURE, cycles=3, initial_state=CENTRED, run_in=0, periodicity_tol=1e-9, **FAST
        )


def test_fixed_run_records_the_mismatch_of_each_cycle(fixed_three):
    per = fixed_three.diagnostics["periodicity"]
    assert per["reached"] is False and per["run_in_cycles"] == 0 and per["cycles_run"] == 3
    assert [c["cycle"] for c in per["per_cycle"]] == [0, 1, 2] and per["per_cycle"][0]["mismatch"] is None
    for k in (1, 2):
        pos, vel = mismatch_from_traces(fixed_three.traces, k, SPEC.piston.clearance, 3500)
        c = per["per_cycle"][k]
        assert c["position"] == pytest.approx(pos, rel=1e-9) and c["velocity"] == pytest.approx(vel, rel=1e-9)
        assert c["mismatch"] == max(pos, vel)
    # the start-up cycle differs by most of the clearance; the next ones repeat to the solver's noise
    assert per["per_cycle"][1]["mismatch"] > 1.0 and per["per_cycle"][2]["mismatch"] < 0.02


def test_run_in_stops_once_periodic(fixed_three):
    """From the centred start the run-in takes the start-up cycle and the one
    it is compared with, then stops (well before max_cycles); the reported
    cycle is the fixed run's third, relabelled to cycle 0 at t = 0."""
    sol = solve_transient(SPEC, 3500, PRESSURE, cycles=1, initial_state=CENTRED, **FAST)
    per = sol.diagnostics["periodicity"]
    assert per["reached"] is True and per["cycles_run"] == 3 and per["run_in_cycles"] == 2
    assert per["max_cycles"] == 9 and per["tolerance"] == 0.05
    ms = [c["mismatch"] for c in per["per_cycle"]]
    assert [c["cycle"] for c in per["per_cycle"]] == [-2, -1, 0] and ms[0] is None
    assert ms[1] > 100 * ms[2] and ms[2] <= per["tolerance"] and per["last"] == ms[2]
    ref = fixed_three.traces
    third = ref["crank_deg"] >= 1440.0 - 1e-6
    np.testing.assert_allclose(sol.traces["crank_deg"], ref["crank_deg"][third] - 1440.0, atol=1e-9)
    np.testing.assert_allclose(sol.traces["time_s"], ref["time_s"][third] - ref["time_s"][third][0], atol=1e-12)
    assert sol.traces["time_s"][0] == 0.0 and sol.traces["cycle"][0] == 0 and sol.traces["cycle"][-2] == 0
    for col in ("e_t_m", "e_b_dot_m_s", "side_force_n", "energy_ts_j", "lw_ts_db"):
        np.testing.assert_allclose(sol.traces[col], ref[col][third], rtol=1e-9, atol=1e-15)
    assert sol.diagnostics["steps"] == fixed_three.diagnostics["steps"]  # nothing integrated twice
    d = sol.diagnostics  # the energy books of the reported cycle alone still balance
    balance = d["film_work_on_piston_j"] + d["external_work_j"] - d["kinetic_energy_change_j"]
    assert abs(balance) < 1e-3 * abs(d["external_work_j"])


def test_not_periodic_within_max_cycles_is_a_model_error():
    with pytest.raises(
        ModelError,
        match=r"not periodic after 2 cycles \(max_cycles = 2\): the last cycle differs "
        r"from the one before by \d\.\d+ .*periodicity_tol = 0\.05; raise "
        r"max_cycles",
    ):
        solve_transient(SPEC, 3500, PRESSURE, cycles=1, initial_state=CENTRED, max_cycles=2, **FAST)


def test_rest_start_with_pre_roll_and_continuation_of_a_run(fixed_three):
    """The default start (at rest half a cycle before, at gas-exchange TDC)
    reaches the periodic motion by firing TDC, so the first full cycle is
    already reported; a run continued from a previous one compares its
    first cycle with that run's last and needs no run-in."""
    sol = solve_transient(SPEC, 3500, PRESSURE, cycles=2, **FAST)
    per = sol.diagnostics["periodicity"]
    assert per["initial_state"] == "rest" and per["pre_roll_deg"] == pytest.approx(360.0, abs=0.5)
    assert per["reached"] and per["run_in_cycles"] == pytest.approx(0.5, abs=1e-3)
    assert per["cycles_run"] == pytest.approx(2.5, abs=1e-3)  # the centred start needs 2 + 2
    assert [c["span_deg"] for c in per["per_cycle"]] == [pytest.approx(360.0, abs=0.5), 720.0, 720.0]
    periodic = fixed_three.traces  # its cycle 2 is periodic to ~1e-2: the pre-rolled cycle 0 lies as close
    late = periodic["crank_deg"] >= 1440.0 - 1e-6
    first = sol.traces["crank_deg"] <= 720.0 + 1e-6
    assert np.abs(sol.traces["e_t_m"][first] - periodic["e_t_m"][late]).max() < 0.05 * SPEC.piston.clearance
    more = solve_transient(SPEC, 3500, PRESSURE, cycles=1, initial_state=sol, **FAST)
    per = more.diagnostics["periodicity"]
    assert per["initial_state"] == "previous run" and per["compared_with_previous_run"]
    assert per["reached"] and per["cycles_run"] == 1 and per["run_in_cycles"] == 0
    assert [more.traces[c][0] for c in ("e_t_m", "e_b_m", "e_t_dot_m_s", "e_b_dot_m_s")] == sol.diagnostics[
        "final_state"
    ]
    with pytest.raises(ModelInputError, match="ends at crank angle 1440 deg, not at this run's start"):
        solve_transient(SPEC, 3500, PRESSURE, cycles=1, initial_state=sol, start_deg=90.0, **FAST)


def test_cycle_to_cycle_pressure_runs_in_on_the_mean_cycle():
    """A trace of two different cycles never repeats: the run-in uses their
    mean until periodic, then each reported cycle k is driven by trace
    cycle k; their mismatches are recorded, the variation shows in them."""
    varying = synthetic_pressure(SPEC, 3500, cycles=2, cov_imep=0.1, seed=3, step_deg=0.5)
    sol = solve_transient(SPEC, 3500, varying, cycles=2, **FAST)
    per = sol.diagnostics["periodicity"]
    assert per["run_in_pressure"] == "mean of the trace's cycles" and per["reached"]
    assert per["run_in_cycles"] == pytest.approx(2.5, abs=1e-3)  # pre-roll, one cycle and its check
    run_in_check, c1 = (per["per_cycle"][i]["mismatch"] for i in (-3, -1))
    assert run_in_check <= per["tolerance"] < c1  # the reported cycles differ: cycle-to-cycle variation
    from model.kinematics import slider_crank
    from model.quasistatic import quasi_static

    tr = sol.traces
    kin = slider_crank(SPEC.geometry, tr["crank_deg"], 3500.0)
    np.testing.assert_allclose(
        tr["gas_force_n"][1:], quasi_static(SPEC, kin, varying.at(tr["crank_deg"])).gas_force[1:], rtol=1e-9
    )
    assert varying.pressure[0].max() != pytest.approx(varying.pressure[1].max(), rel=1e-3)


def check_acoustic_columns(tr, diag, grid):
    """Seed 004 eqs 8, 13, 15, 16 hold between the per-side columns, and the
    radiated power stays under its eq 9-13 ceiling for the run's velocities."""
    ratio = 1.0 * 1.204 * 343.2 * (2800.0 * 5.25e-3) / (2753.0 * 16e-3)  # sigma rho_a c_a rho_v h_v / rho_r h_r
    pad = skirt_pads(SPEC, grid)[0]
    u_max = max(np.abs(tr["e_t_dot_m_s"]).max(), np.abs(tr["e_b_dot_m_s"]).max())
    for key in ("ts", "ats"):
        lw, eta, z, pv = (
            tr[f"{c}_{key}{u}"]
            for c, u in (("lw", "_db"), ("attenuation", ""), ("impedance", "_n_s_m"), ("impact_power", "_w"))
        )
        pa = 1e-12 * 10 ** (lw / 10)  # eq 15 inverted
        ok = np.isfinite(lw)
        assert ok.mean() > 0.5
        np.testing.assert_array_equal(np.isfinite(eta), ok)
        np.testing.assert_allclose(eta[ok] * pv[ok], pa[ok], rtol=1e-9)  # eq 8
        eq13 = ratio * pad.area / z[ok]  # eq 13 with the eq 14 impedance, no element capped at eta = 1
        assert np.all(eta[ok] <= eq13 * (1 + 1e-9)) and np.all(eta[ok] <= 1.0 + 1e-12)
        assert np.mean(np.isclose(eta[ok], eq13, rtol=1e-9)) > 0.9  # the cap bites only on unloaded elements
        loud = pv[ok] > 0.1 * np.nanmax(pv)
        assert np.all(eta[ok][loud] < 1e-3)  # the block radiates a tiny part of the impact power
        # every element approaches at most at max(|e_t'|, |e_b'|): P_a <= ratio A_pad u_max^2 (eqs 9-13)
        assert pa[ok].max() <= ratio * pad.xi.size * pad.psi.size * pad.area * u_max**2
        np.testing.assert_allclose(tr[f"spl_{key}_db"][ok], lw[ok] + 10 * np.log10(2 / (4 * np.pi)), rtol=1e-12)


def test_transient_settings_dataclass_checks_each_field_in_one_line():
    import dataclasses

    from model.transient import TransientSettings, transient_settings

    s = TransientSettings(grid=[12.0, 8], max_newton=6.0, run_in=2.0, signal_modes_hz=[700, 1300])
    assert s.grid == (12, 8) and isinstance(s.grid[0], int) and s.max_newton == 6 and s.run_in == 2
    assert s.signal_modes_hz == (700.0, 1300.0) and s.dt == 5e-6 and s.cavitation == "reynolds"
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.dt = 1e-5  # type: ignore[misc]
    for kw, text in (
        ({"dt": 2e-3}, "transient setting dt = 0.002: expected a time step 0 < dt <= 1e-3 s"),
        ({"grid": (40, 3)}, "transient setting grid = (40, 3): expected two whole numbers >= 5"),
        ({"cavitation": "half"}, "transient setting cavitation = 'half': expected 'reynolds' (Swift-Stieber) or 'jfo'"),
        ({"max_newton": 0}, "transient setting max_newton = 0: expected a whole number >= 1"),
        ({"piezoviscous": "yes"}, "transient setting piezoviscous = 'yes': expected true or false"),
        ({"pre_roll_deg": float("nan")}, "transient setting pre_roll_deg = nan: expected an angle 0 <= deg < 720"),
    ):
        with pytest.raises(ModelInputError) as info:
            TransientSettings(**kw)
        assert str(info.value).startswith(text) and "\n" not in str(info.value)
    with pytest.raises(ModelInputError, match=r"unknown transient setting\(s\) jfo; accepted: backend, cavitation"):
        TransientSettings.from_mapping({"jfo": True, "dt": 1e-5})
    # the edge: a mapping, a TransientSettings and keyword overrides give the same settings
    base = TransientSettings(dt=1e-5, grid=(10, 6))
    assert transient_settings({"dt": 1e-5, "grid": (10, 6)}) == base
    assert transient_settings(base, max_steps=5) == dataclasses.replace(base, max_steps=5)
    with pytest.raises(ModelInputError, match="expected a TransientSettings or a mapping"):
        transient_settings([("dt", 1e-5)])


def test_solve_transient_takes_the_settings_object_or_keywords_alike():
    from model.transient import TransientSettings

    kw = dict(grid=(10, 6), dt=2e-5, max_steps=30)
    a = solve_transient(SPEC, 3500, PRESSURE, cycles=1, **kw)
    b = solve_transient(SPEC, 3500, PRESSURE, cycles=1, settings=TransientSettings(**kw))
    c = solve_transient(SPEC, 3500, PRESSURE, cycles=1, settings={"grid": (10, 6)}, dt=2e-5, max_steps=30)
    for other in (b, c):
        for key in ("e_t_m", "e_b_m", "side_force_n"):
            np.testing.assert_array_equal(other.traces[key], a.traces[key])
