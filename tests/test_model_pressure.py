"""Pressure traces: synthetic Wiebe/polytropic cycle, exact peak/IMEP
scaling, first-law consistency, periodic lookup and the CSV loader."""

import numpy as np
import pytest

from model.cylinder_pressure import (
    PressureTrace,
    cylinder_volume,
    friction_mep,
    imep,
    imep_from_torque,
    load_pressure,
    synthetic_pressure,
)
from model.errors import ModelInputError
from model.kinematics import slider_crank
from model.spec import load_engine


@pytest.fixture(scope="module")
def honda():
    return load_engine("honda-crf450r")


@pytest.mark.parametrize("kind", ["net", "gross"])
def test_imep_scaling_is_exact(honda, kind):
    target = 12.34e5
    tr = synthetic_pressure(honda, 3500, imep=target, imep_kind=kind, step_deg=0.5)
    got = imep(tr.crank_deg, tr.pressure[0], honda.geometry, kind)
    assert got == pytest.approx(target, rel=1e-12)


@pytest.mark.parametrize("peak", [35e5, 55e5, 80e5])
def test_peak_scaling_is_exact(honda, peak):
    tr = synthetic_pressure(honda, 3500, peak_pressure=peak, step_deg=0.25)
    assert tr.pressure.max() == pytest.approx(peak, rel=1e-13)
    # a fired SI cycle peaks after TDC
    assert 0 < tr.crank_deg[np.argmax(tr.pressure[0])] < 30


def test_motored_cycle_is_the_polytropic_closed_form(honda):
    tr = synthetic_pressure(honda, motored=True, step_deg=0.5)
    th, p = tr.crank_deg, tr.pressure[0]
    n, ivc, evo = honda.combustion.polytropic_exponent, honda.valves.ivc, honda.valves.evo
    v = cylinder_volume(honda.geometry, th)
    v_ivc = cylinder_volume(honda.geometry, [ivc])[0]
    closed = (th >= ivc) | (th <= evo)
    np.testing.assert_allclose(p[closed], honda.operating.intake_pressure * (v_ivc / v[closed]) ** n, rtol=1e-12)
    # motored: the closed loop does (almost) no net work, only the pumping loop remains
    assert abs(imep(th, p, honda.geometry)) < 0.05e5


def test_fired_cycle_satisfies_the_first_law(honda):
    """dp/dtheta = (n-1)/V dQ/dtheta - n p/V dV/dtheta with Q = Q_total x_b (Wiebe)."""
    tr = synthetic_pressure(honda, peak_pressure=60e5, step_deg=0.05)
    th, p = tr.crank_deg, tr.pressure[0]
    cb, n = honda.combustion, honda.combustion.polytropic_exponent
    q_total = tr.meta["heat_release_j"][0]
    un = np.where(th >= 600, th, th + 720.0)
    sel = (un > 690) & (un < 830)
    v = cylinder_volume(honda.geometry, un)
    y = np.clip((un - (720 + cb.start_deg)) / cb.duration_deg, 0, 1)
    xb = np.where(un < 720 + cb.start_deg, 0, 1 - np.exp(-cb.wiebe_a * y ** (cb.wiebe_m + 1)))
    order = np.argsort(un)
    u, pp, vv, qq = un[order], p[order], v[order], q_total * xb[order]
    dp = np.gradient(pp, u)
    rhs = (n - 1) / vv * np.gradient(qq, u) - n * pp / vv * np.gradient(vv, u)
    s = sel[order]
    assert np.max(np.abs(dp[s] - rhs[s])) < 2e-3 * np.max(np.abs(dp[s]))


def test_cycle_to_cycle_variation_is_reproducible(honda):
    a = synthetic_pressure(honda, imep=11e5, cycles=20, cov_imep=0.05, seed=3)
    b = synthetic_pressure(honda, imep=11e5, cycles=20, cov_imep=0.05, seed=3)
    np.testing.assert_array_equal(a.pressure, b.pressure)
    im = imep(a.crank_deg, a.pressure, honda.geometry)
    assert a.n_cycles == 20 and np.std(im) > 0.01 * np.mean(im)


def test_torque_to_imep_and_friction():
    s = load_engine("honda-crf450r")
    vd = s.geometry.displacement
    assert imep_from_torque(s, 40.0, 3500.0) == pytest.approx(4 * np.pi * 40 / vd + friction_mep(3500.0))
    assert friction_mep(3000.0) == pytest.approx((97 + 45 + 45) * 1e3)


def test_bad_synthetic_requests(honda):
    with pytest.raises(ModelInputError, match="not both"):
        synthetic_pressure(honda, peak_pressure=50e5, imep=10e5)
    with pytest.raises(ModelInputError, match="motored peak"):
        synthetic_pressure(honda, peak_pressure=5e5)
    with pytest.raises(ModelInputError, match="whole multiple"):
        synthetic_pressure(honda, step_deg=0.7)
    with pytest.raises(ModelInputError, match="below the motored"):
        synthetic_pressure(honda, imep=-5e5)


def test_trace_lookup_is_periodic_per_cycle_and_continuous():
    th = np.arange(0, 720, 1.0)
    p = np.vstack([1e5 + 10 * th, 2e5 + 10 * th])
    tr = PressureTrace(th, p)
    np.testing.assert_allclose(tr.at([10.0, 730.0, 1450.0]), [1e5 + 100, 2e5 + 100, 1e5 + 100])
    # within the last interval of cycle 0 the trace runs into cycle 1's first sample
    assert tr.at([719.5])[0] == pytest.approx(0.5 * (1e5 + 7190) + 0.5 * 2e5)
    # negative angles belong to the last cycle of the trace
    assert tr.at([-710.0])[0] == pytest.approx(2e5 + 100)
    assert tr.cycle(3).pressure[0, 5] == p[1, 5]
    np.testing.assert_allclose(tr.mean().pressure[0], p.mean(axis=0))


@pytest.mark.parametrize(
    "th, p, match",
    [
        (np.arange(0, 720, 1.0), -np.ones(720), "> 0 Pa"),
        (np.arange(0, 700, 1.0), np.ones(700), "full cycle"),
        (np.r_[np.arange(0, 360, 1.0), np.arange(360, 720, 2.0)], np.ones(540), "uniform"),
        (np.arange(0, 720, 1.0), np.ones((2, 700)), "shape"),
    ],
)
def test_trace_validation(th, p, match):
    with pytest.raises(ModelInputError, match=match):
        PressureTrace(th, p)


def test_load_pressure_one_cycle_in_bar_wrapped(tmp_path, honda):
    ref = synthetic_pressure(honda, peak_pressure=50e5, step_deg=0.5)
    th = ref.crank_deg
    shifted = np.where(th >= 360, th - 720, th)
    order = np.argsort(shifted)
    f = tmp_path / "p.csv"
    np.savetxt(
        f,
        np.c_[shifted[order], ref.pressure[0][order] / 1e5],
        delimiter=",",
        header="crank_deg,pressure_bar",
        comments="",
    )
    tr = load_pressure(f)
    np.testing.assert_allclose(tr.crank_deg, th)
    np.testing.assert_allclose(tr.pressure[0], ref.pressure[0], rtol=1e-12)


def test_load_pressure_several_cycles_and_speed(tmp_path):
    th = np.arange(0, 720, 2.0)
    f = tmp_path / "p.csv"
    np.savetxt(
        f,
        np.c_[th, 1e5 + th, 2e5 + th, 3000 + th / 10],
        delimiter=",",
        header="crank_deg,pressure_pa_1,pressure_pa_2,speed_rpm",
        comments="",
    )
    tr = load_pressure(f)
    assert tr.n_cycles == 2 and tr.speed_rpm.shape == (2, 360)
    np.testing.assert_allclose(tr.pressure[1], 2e5 + th)
    # an unwrapped angle over several cycles with one column
    th3 = np.arange(0, 3 * 720, 1.0)
    g = tmp_path / "q.csv"
    np.savetxt(g, np.c_[th3, 1e5 + th3], delimiter=",", header="crank_deg,pressure_kpa", comments="")
    tr3 = load_pressure(g)
    assert tr3.n_cycles == 3
    np.testing.assert_allclose(tr3.pressure[2, :3], (1e5 + 1440 + np.arange(3)) * 1e3)


@pytest.mark.parametrize(
    "text, match",
    [
        ("angle,pressure_pa\n0,1\n", "no 'crank_deg'"),
        ("crank_deg,temp\n0,1\n1,2\n", "no pressure column"),
        ("crank_deg,pressure_pa\n" + "".join(f"{i},{1e5}\n" for i in range(0, 360)), "whole cycle"),
        ("crank_deg,pressure_pa\n" + "".join(f"{i},{'x' if i == 5 else 1e5}\n" for i in range(720)), "non-numeric"),
        ("crank_deg,pressure_pa\n" + "".join(f"{i},{'' if i == 5 else 1e5}\n" for i in range(720)), "row 7"),
        ("crank_deg,pressure_pa\n" + "".join(f"{719 - i},{1e5}\n" for i in range(720)), "increase"),
        ("", "cannot read"),
    ],
)
def test_load_pressure_bad_files(tmp_path, text, match):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(ModelInputError, match=match):
        load_pressure(f)
    with pytest.raises(ModelInputError, match="not found"):
        load_pressure(tmp_path / "absent.csv")


def test_volume_matches_kinematics(honda):
    th = np.linspace(0, 720, 73)
    v = cylinder_volume(honda.geometry, th)
    x = slider_crank(honda.geometry, th, 1.0).x
    np.testing.assert_allclose(v, honda.geometry.clearance_volume + honda.geometry.bore_area * x)
    assert v.max() / v.min() == pytest.approx(honda.geometry.compression_ratio, rel=1e-9)
