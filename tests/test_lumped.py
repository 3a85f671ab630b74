"""Lumped 3-DOF model: limit cases with analytic answers, restitution of the
contact stop, static contact, convergence and the CRF450R run."""

import math

import numpy as np
import pytest
from scipy.integrate import trapezoid
from scipy.linalg import eigh

from model.errors import ModelInputError
from model.lumped import LumpedSystem, integrate, restitution_linear, run_lumped
from model.simulation import simulate
from model.slap_events import REVERSAL_QS, found_by
from model.spec import load_engine


def _system(**kw):
    base = dict(
        m_p=0.35,
        m_c=0.0,
        i_p=3e-4,
        m_b=12.0,
        k_b=4.7e8,
        c_b=0.0,
        k_p=0.0,
        c_p=0.0,
        k_t=0.0,
        c_t=0.0,
        k_c=4e8,
        c_c=0.0,
        clearance=50e-6,
        a=0.016,
        length=0.032,
    )
    base.update(kw)
    return LumpedSystem(**base)


def test_no_force_stays_at_rest():
    s = _system(k_p=1e7, c_p=100.0, k_t=50.0)
    t = np.linspace(0, 0.02, 2001)
    state, acc, contact, impacts = integrate(s, t, np.zeros_like(t), np.zeros_like(t))
    assert np.all(state == 0) and np.all(acc == 0) and np.all(contact == 0) and impacts == []


def test_free_oscillation_of_the_coupled_system_is_its_normal_mode():
    """Start in an undamped normal mode (no contact): the response is
    q(t) = v cos(w t) with (w^2, v) from the generalised eigenproblem K v = w^2 M v."""
    s = _system(m_c=0.35 * 0.003, i_p=3e-4 + 0.35 * 0.003**2, k_p=2e7, k_t=400.0, clearance=1e-3)
    M = np.array([[s.m_p, s.m_c, 0], [s.m_c, s.i_p, 0], [0, 0, s.m_b]])
    K = np.array([[s.k_p, 0, -s.k_p], [0, s.k_t, 0], [-s.k_p, 0, s.k_p + s.k_b]])
    w2, v = eigh(K, M)
    for mode in range(3):
        w = math.sqrt(w2[mode])
        shape = v[:, mode] / np.max(np.abs(v[:, mode][[0, 2]])) * 2e-6
        shape[1] = v[1, mode] / np.max(np.abs(v[:, mode][[0, 2]])) * 2e-6
        T = 2 * math.pi / w
        t = np.linspace(0, 5 * T, 2001)
        state, _, _, imp = integrate(
            s, t, np.zeros_like(t), y0=np.r_[shape, 0, 0, 0], rtol=1e-9, atol=1e-16, max_step=T / 50
        )
        expect = np.outer(np.cos(w * t), shape)
        assert not imp
        assert np.max(np.abs(state[:, :3] - expect)) < 1e-5 * np.max(np.abs(shape))


def test_free_piston_on_spring_to_a_massive_block_has_the_analytic_frequency():
    s = _system(k_p=1.63e7, m_b=1e12, k_b=0.0, clearance=1e-3)
    t = np.linspace(0, 0.01, 20001)
    state, _, _, _ = integrate(s, t, np.zeros_like(t), y0=[10e-6, 0, 0, 0, 0, 0], rtol=1e-9, atol=1e-15)
    y = state[:, 0]
    z = np.flatnonzero((y[:-1] > 0) & (y[1:] <= 0))
    tz = t[z] - y[z] * (t[z + 1] - t[z]) / (y[z + 1] - y[z])
    period = np.mean(np.diff(tz))
    assert period == pytest.approx(2 * math.pi * math.sqrt(s.m_p / s.k_p), rel=1e-6)


@pytest.mark.parametrize("zeta", [0.0, 0.05, 0.2, 0.5])
def test_free_impact_restitution_matches_the_damping(zeta):
    """Pure translation (COG at the pin at mid-skirt) onto a rigid wall: top
    and bottom land together, so the stop is 2 k_c, 2 c_c in parallel and
    e = restitution_linear(c_c / sqrt(2 k_c m))."""
    k, m = 4e8, 0.35
    c = zeta * math.sqrt(2 * k * m)
    s = _system(m_b=1e15, k_b=0.0, k_c=k, c_c=c)
    v0 = 0.5
    t = np.linspace(0, 2.2e-4, 2201)  # ends before the rebound reaches the other wall
    state, _, contact, imp = integrate(
        s, t, np.zeros_like(t), y0=[0, 0, 0, v0, 0, 0], rtol=1e-10, atol=1e-15, max_step=1e-6
    )
    assert len(imp) == 2 and {r["location"] for r in imp} == {"top", "bottom"}
    assert imp[0]["time_s"] == pytest.approx(50e-6 / v0, rel=1e-9)
    e = -state[-1, 3] / v0
    assert e == pytest.approx(restitution_linear(zeta), rel=1e-6)
    assert imp[0]["restitution"] == pytest.approx(restitution_linear(zeta), rel=1e-6)
    wd = math.sqrt(2 * k / m) * math.sqrt(1 - zeta**2)
    psi = 2 * math.asin(zeta)
    assert imp[0]["duration_s"] == pytest.approx((math.pi - psi) / wd, rel=1e-6)
    # energy bookkeeping of the stop without tension: the kinetic energy lost is
    # the dashpot work plus the spring energy left at release (k delta_r^2 for 2 k)
    t_on, t_off = imp[0]["time_s"], imp[0]["time_s"] + imp[0]["duration_s"]
    tt = np.linspace(t_on, t_off, 4001)
    st, _, _, _ = integrate(
        s, np.r_[0.0, tt], np.zeros(tt.size + 1), y0=[0, 0, 0, v0, 0, 0], rtol=1e-11, atol=1e-16, max_step=5e-7
    )
    vel, pen = st[1:, 3], st[1:, 0] - s.clearance
    dashpot = trapezoid(2 * c * vel**2, tt)
    lost = 0.5 * m * (v0**2 - state[-1, 3] ** 2)
    assert lost == pytest.approx(dashpot + k * pen[-1] ** 2, rel=1e-5, abs=1e-7 * 0.5 * m * v0**2)


def test_steady_push_rests_on_the_wall_with_the_static_penetration():
    s = _system(m_b=1e15, k_b=0.0, c_c=2000.0, c_p=500.0)
    t = np.linspace(0, 0.03, 3001)
    f = np.full_like(t, 1200.0)
    state, acc, contact, imp = integrate(s, t, f)
    assert imp[0]["side"] == "TS"
    assert state[-1, 0] == pytest.approx(s.clearance + 1200.0 / (2 * s.k_c), rel=1e-4)
    assert contact[-1, 0] == pytest.approx(1200.0, rel=1e-4) and contact[-1, 1] == 0
    assert np.all(contact[:, 1] == 0)


def test_block_reaction_and_sign_convention():
    """A push to TS ends with the block displaced towards TS by F / k_b."""
    s = _system(c_c=3000.0, c_b=20000.0, c_p=300.0)
    t = np.linspace(0, 0.05, 5001)
    state, acc, contact, imp = integrate(s, t, np.full_like(t, 800.0))
    assert state[-1, 2] == pytest.approx(800.0 / s.k_b, rel=1e-3)
    ms = simulate("honda-crf450r", 3500, mode="lumped", cycles=1)
    np.testing.assert_array_equal(ms.traces["block_accel_ats_m_s2"], -ms.traces["block_accel_ts_m_s2"])


@pytest.fixture(scope="module")
def crf():
    return simulate("honda-crf450r", 3500, mode="lumped", cycles=2)


def test_crf450r_slaps_follow_the_force_reversals(crf):
    ev = crf.events
    rev = ev[found_by(ev, REVERSAL_QS)]
    assert len(rev) == 12  # six a cycle, two cycles
    slaps = ev[ev["method"] == "impact"]
    c = crf.spec.piston.clearance
    # every reversal is followed by a slap on the side the force now points to
    for _, r in rev.iterrows():
        later = slaps[(slaps["time_s"] > r["time_s"]) & (slaps["time_s"] < r["time_s"] + 0.004)]
        assert len(later) >= 1 and later.iloc[0]["side"] == r["side"], r
    # eccentricities of tens of micrometres: within the clearance plus the contact penetration
    pen = crf.traces[["contact_force_ts_n", "contact_force_ats_n"]].to_numpy().max() / crf.spec.lumped.contact_stiffness
    for col in ("e_t_m", "e_b_m"):
        e = crf.traces[col].to_numpy()
        assert np.max(np.abs(e)) <= c + pen + 1e-9 and np.max(e) > 0.9 * c and np.min(e) < -0.9 * c
    assert crf.summary["per_cycle"][1]["slaps_ts"] == 3 and crf.summary["per_cycle"][1]["slaps_ats"] == 3
    assert np.max(np.abs(crf.traces["block_accel_ts_m_s2"])) > 10.0


def test_crf450r_impacts_converge_with_the_tolerance(crf):
    tr = crf.traces
    spec = crf.spec
    fine = run_lumped(
        spec, tr["time_s"], tr["crank_deg"], tr["side_force_qs_n"], np.zeros(len(tr)), rtol=1e-9, max_step=5e-6
    )
    coarse = run_lumped(
        spec, tr["time_s"], tr["crank_deg"], tr["side_force_qs_n"], np.zeros(len(tr)), rtol=1e-6, max_step=2e-5
    )
    a = coarse.impacts[coarse.impacts["primary"]]
    b = fine.impacts[fine.impacts["primary"]]
    assert len(a) == len(b)
    np.testing.assert_allclose(a["crank_deg"], b["crank_deg"], atol=0.02)
    np.testing.assert_allclose(a["impact_velocity_m_s"], b["impact_velocity_m_s"], rtol=2e-3)


def test_lumped_override_and_errors():
    spec = load_engine("honda-crf450r")
    s = LumpedSystem.from_spec(spec, {"contact_stiffness": 1e9})
    assert s.k_c == 1e9 and s.m_p == spec.lumped.skirt_mass
    with pytest.raises(ModelInputError, match="unknown field"):
        LumpedSystem.from_spec(spec, {"contact_stifness": 1e9})
    with pytest.raises(ModelInputError, match="skirt_mass"):
        LumpedSystem.from_spec(spec, {"skirt_mass": 1e-6})
    with pytest.raises(ModelInputError):
        LumpedSystem.from_spec(spec, {"block_damping": -1.0})
