"""simulate(): modes, pressure sources, multi-cycle pressure and speed
traces, overrides, the transient dispatch and bad input."""

import json
import sys
import types

import numpy as np
import pandas as pd
import pytest

from model.errors import ModelInputError, SpecError
from model.kinematics import crank_time
from model.pressure import PressureTrace, imep, synthetic_pressure
from model.simulate import simulate
from model.spec import load_engine


def test_quasi_static_run_on_every_bundled_engine():
    from model.spec import list_engines

    for name in list_engines():
        r = simulate(name, cycles=2)
        tr = r.traces
        assert r.mode == "quasi-static" and len(tr) == 2 * 720 * 4
        assert tr["time_s"].is_monotonic_increasing and tr["time_s"].iloc[0] == 0
        assert set(tr["cycle"]) == {0, 1}
        assert all(c["force_reversals_qs"] >= 4 for c in r.summary["per_cycle"])
        json.dumps(r.summary)  # plain data


def test_crf450r_summary_counts_six_reversals_every_cycle():
    r = simulate("honda-crf450r", 3500.0, cycles=3)
    assert [c["force_reversals_qs"] for c in r.summary["per_cycle"]] == [6, 6, 6]
    assert r.summary["pressure"]["peak_pa"][0] == pytest.approx(60e5)
    ev = r.events
    assert ev["crank_deg"].between(0, 720).all()
    np.testing.assert_allclose(ev["time_s"], (ev["crank_deg"] + 720 * ev["cycle"]) / (6 * 3500.0), rtol=1e-9)


def test_pressure_source_order_torque_and_settings():
    spec = load_engine("honda-crf450r")
    r = simulate(spec, 3500.0, torque_nm=40.0, cycles=1)
    assert "40 N m" in r.summary["pressure"]["source"]
    assert r.summary["pressure"]["imep_net_pa"][0] == pytest.approx(13.29e5, rel=1e-3)
    r2 = simulate(spec, 3500.0, torque_nm=40.0, cycles=1, settings={"peak_pressure": 45e5})
    assert r2.pressure.pressure.max() == pytest.approx(45e5)


def test_multi_cycle_pressure_carries_cycle_to_cycle_variation():
    spec = load_engine("honda-crf450r")
    tr = synthetic_pressure(spec, imep=11e5, cycles=2, cov_imep=0.1, seed=1, step_deg=0.25)
    r = simulate(spec, 3500.0, pressure=tr, cycles=4)
    p = r.traces["pressure_pa"].to_numpy().reshape(4, -1)
    np.testing.assert_allclose(p[0], tr.pressure[0])
    np.testing.assert_allclose(p[1], tr.pressure[1])
    np.testing.assert_allclose(p[2], tr.pressure[0])  # the trace's cycles repeat
    peaks = [c["side_force_qs_max_ts_n"] for c in r.summary["per_cycle"]]
    assert peaks[0] != pytest.approx(peaks[1], rel=1e-3) and peaks[0] == pytest.approx(peaks[2])


def test_measured_speed_trace_sets_time_and_crank_acceleration():
    spec = load_engine("honda-crf450r")
    base = synthetic_pressure(spec, peak_pressure=50e5, step_deg=0.5)
    th = base.crank_deg
    speed = 3500.0 + 150.0 * np.sin(np.deg2rad(th - 60))  # firing-order speed ripple
    tr = PressureTrace(th, base.pressure, speed)
    r = simulate(spec, 3500.0, pressure=tr, cycles=1, settings={"step_deg": 0.5})
    np.testing.assert_allclose(r.traces["time_s"], crank_time(th, speed), rtol=1e-12)
    r0 = simulate(spec, 3500.0, pressure=PressureTrace(th, base.pressure), cycles=1, settings={"step_deg": 0.5})
    # the crank acceleration changes the inertia term: side forces differ where the gas force is small
    d = np.abs(r.traces["side_force_qs_n"] - r0.traces["side_force_qs_n"]).to_numpy()
    assert d[(th > 250) & (th < 330)].max() > 20.0
    assert r.summary["pressure"]["has_speed_trace"]


def test_pressure_csv_path_and_overrides(tmp_path):
    spec = load_engine("honda-crf450r")
    tr = synthetic_pressure(spec, peak_pressure=50e5, step_deg=1.0)
    f = tmp_path / "p.csv"
    pd.DataFrame({"crank_deg": tr.crank_deg, "pressure_pa": tr.pressure[0]}).to_csv(f, index=False)
    r = simulate("honda-crf450r", 3500, pressure=f, cycles=1, overrides={"piston.clearance": 20e-6})
    assert r.spec.piston.clearance == 20e-6
    assert r.summary["pressure"]["source"].startswith("measured")
    assert r.traces["pressure_pa"].max() == pytest.approx(50e5, rel=1e-3)


def test_lumped_mode_with_a_mobility_style_override():
    r = simulate("honda-crf450r", 3500, mode="lumped", cycles=1,
                 settings={"lumped": {"block_mass": 20.0, "block_stiffness": 8e8}})
    assert r.summary["lumped"]["parameters"]["m_b"] == 20.0
    assert {"e_t_m", "block_accel_ts_m_s2", "contact_force_ts_n"} <= set(r.traces.columns)
    assert (r.events["method"] == "impact").sum() == r.impacts["primary"].sum()


def test_transient_mode_dispatches_to_run_transient(monkeypatch):
    calls = {}

    def run_transient(spec, speed_rpm, pressure, *, dt=5e-6, cycles=3, grid=(40, 20), progress=False, **kw):
        calls.update(speed=speed_rpm, cycles=cycles, dt=dt, kw=kw, n_cycles=pressure.n_cycles)
        th = np.arange(0, 720.0 * cycles, 0.5)
        t = th / (6 * speed_rpm)
        h = 20e-6 - 10e-6 * np.cos(np.deg2rad(th - 200))
        return {"time_s": t, "crank_deg": th, "side_force_n": np.sin(np.deg2rad(th)),
                "h_min_ts_m": h, "squeeze_velocity_ts_m_s": -np.gradient(h, t)}

    fake = types.ModuleType("model.transient")
    fake.run_transient = run_transient
    monkeypatch.setitem(sys.modules, "model.transient", fake)
    r = simulate("honda-crf450r", 3500, mode="transient", cycles=2, settings={"dt": 1e-5, "grid": (10, 6)})
    assert calls == {"speed": 3500.0, "cycles": 2, "dt": 1e-5, "kw": {}, "n_cycles": 1}
    methods = set(r.events["method"])
    assert {"lateral-force reversal", "minimum film thickness", "squeeze-velocity sign change"} <= methods
    assert "side_force_qs_n" in r.traces and "cycle" in r.traces
    assert r.summary["per_cycle"][1]["force_reversals_qs"] == 6


def test_transient_mode_unavailable_is_an_input_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "model.transient", None)
    with pytest.raises(ModelInputError, match="transient mode not available"):
        simulate("honda-crf450r", 3500, mode="transient", cycles=1)


@pytest.mark.parametrize(
    "kwargs, err, match",
    [
        ({"mode": "fancy"}, ModelInputError, "mode"),
        ({"cycles": 0}, ModelInputError, "cycles"),
        ({"settings": {"stepdeg": 1}}, ModelInputError, "stepdeg"),
        ({"settings": {"step_deg": 0.7}}, ModelInputError, "step_deg"),
        ({"overrides": {"piston.clearance": -1}}, SpecError, "piston.clearance"),
        ({"pressure": 42}, ModelInputError, "PressureTrace"),
    ],
)
def test_bad_input(kwargs, err, match):
    with pytest.raises(err, match=match):
        simulate("honda-crf450r", 3500, **kwargs)
    with pytest.raises(ModelInputError, match="speed"):
        simulate("honda-crf450r", -5)
