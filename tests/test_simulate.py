"""simulate(): modes, pressure sources, multi-cycle pressure and speed
traces, overrides, the transient dispatch and bad input."""

import json
import sys
import types

import numpy as np
import pandas as pd
import pytest

from model.cylinder_pressure import PressureTrace, synthetic_pressure
from model.errors import ModelInputError, SpecError
from model.kinematics import crank_time
from model.simulation import simulate
from model.slap_events import REVERSAL_QS, REVERSAL_TRANSIENT, found_by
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
    r = simulate(
        "honda-crf450r",
        3500,
        mode="lumped",
        cycles=1,
        settings={"lumped": {"block_mass": 20.0, "block_stiffness": 8e8}},
    )
    assert r.summary["lumped"]["parameters"]["m_b"] == 20.0
    assert {"e_t_m", "block_accel_ts_m_s2", "contact_force_ts_n"} <= set(r.traces.columns)
    assert (r.events["method"] == "impact").sum() == r.impacts["primary"].sum()


def test_transient_mode_dispatches_to_solve_transient(monkeypatch):
    """simulate() hands the settings it does not know to model.transient,
    drops the transient channels' events of the start-up (skip_deg) and
    summarises the sound levels of eqs 8-17 (checked here on made-up
    traces with known levels)."""
    calls = {}

    def solve_transient(spec, speed_rpm, pressure, *, dt=5e-6, cycles=3, grid=(40, 20), progress=False, **kw):
        calls.update(speed=speed_rpm, cycles=cycles, dt=dt, kw=kw, n_cycles=pressure.n_cycles)
        th = np.arange(0, 720.0 * cycles, 0.5)
        t = th / (6 * speed_rpm)
        h = 20e-6 - 10e-6 * np.cos(np.deg2rad(th - 200))
        on = np.deg2rad(th) % (2 * np.pi) < np.pi  # TS radiates half of each revolution
        traces = {
            "time_s": t,
            "crank_deg": th,
            "side_force_n": np.sin(np.deg2rad(th)),
            "h_min_ts_m": h,
            "squeeze_velocity_ts_m_s": -np.gradient(h, t),
            "impact_power_ts_w": np.where(on, 2.0, 0.0),
            "impact_power_ats_w": np.full(th.size, 0.5),
            "lw_ts_db": np.where(on, 90.0, np.nan),
            "lw_ats_db": np.full(th.size, 80.0),
        }
        traces["spl_ts_db"] = traces["lw_ts_db"] + 10 * np.log10(2 / (4 * np.pi))
        traces["spl_ats_db"] = traces["lw_ats_db"] + 10 * np.log10(2 / (4 * np.pi))
        return types.SimpleNamespace(
            traces=traces, diagnostics={"steps": th.size, "grid": tuple(grid), "wall_time_s": np.float64(0.5)}
        )

    fake = types.ModuleType("model.transient")
    fake.solve_transient = solve_transient
    monkeypatch.setitem(sys.modules, "model.transient", fake)
    r = simulate(
        "honda-crf450r", 3500, mode="transient", cycles=2, settings={"dt": 1e-5, "grid": (10, 6), "skip_deg": 0.0}
    )
    assert calls == {"speed": 3500.0, "cycles": 2, "dt": 1e-5, "kw": {}, "n_cycles": 1}
    found = r.summary["events_found_by_method"]
    assert {REVERSAL_QS, REVERSAL_TRANSIENT, "minimum film thickness", "squeeze-velocity sign change"} <= set(found)
    # the made-up transient side force sin(theta) reverses at 0 and 360 deg to TS, at 180 and 540 deg to ATS; the
    # quasi-static one at 0 (TS), 180 (ATS), 286 (TS), 360 (ATS), 435 (TS) and 540 (ATS): one event where both
    # reverse to the same side, found by both; at 360 deg the sides differ and they stay two (the first cycle's
    # transient traces start at 0 deg, too late to see a reversal there)
    for k, same in ((0, [180, 540]), (1, [0, 180, 540])):
        ev = r.events[r.events["cycle"] == k]
        assert found_by(ev, REVERSAL_QS).sum() == 6
        both = ev[found_by(ev, REVERSAL_QS) & found_by(ev, REVERSAL_TRANSIENT)]
        np.testing.assert_allclose(both["crank_deg"], same, atol=0.5)
        alone = ev[found_by(ev, REVERSAL_TRANSIENT) & ~found_by(ev, REVERSAL_QS)]
        assert alone["crank_deg"].tolist() == pytest.approx([360.0], abs=0.5) and alone["side"].tolist() == ["TS"]
        assert set(both["method"]) == {REVERSAL_TRANSIENT}
    assert "side_force_qs_n" in r.traces and "cycle" in r.traces
    assert r.summary["per_cycle"][1]["force_reversals_qs"] == 6
    assert r.summary["transient"] == {"steps": 2880, "grid": [10, 6], "wall_time_s": 0.5}
    json.dumps(r.summary)
    ac = r.summary["acoustics"]
    assert ac["ts"]["lw_max_db"] == 90.0
    assert ac["ts"]["acoustic_power_mean_w"] == pytest.approx(0.5e-3)  # 1 mW half of the time
    assert ac["ts"]["attenuation_mean"] == pytest.approx(0.5e-3 / 1.0)
    assert ac["ats"]["spl_energy_average_db"] == pytest.approx(80.0 - 7.9818, abs=1e-4)
    # both sources at one microphone: 10 log10(0.5 * 10^9.0 + 10^8.0) over the hemisphere factor
    assert ac["combined_spl_energy_average_db"] == pytest.approx(10 * np.log10(0.5e9 + 1e8) - 7.9818, abs=1e-4)

    # the start-up of the transient traces: their events before skip_deg are dropped, not the quasi-static ones
    def start_up(res, channel):
        ev = res.events
        return set(ev[(ev["crank_deg"] + 720 * ev["cycle"] < 250.0) & (ev["channel"] == channel)]["methods"])

    early = simulate("honda-crf450r", 3500, mode="transient", cycles=2, settings={"skip_deg": 250.0})
    for channel in ("side_force_n", "h_min_ts_m"):
        assert start_up(r, channel) and not start_up(early, channel)
    assert start_up(early, "side_force_qs_n") == {REVERSAL_QS}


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


def test_every_spec_value_can_be_overridden_for_sweeps():
    """Each dotted key of a spec takes an override (here its own value, so
    the spec stays valid), and the override is recorded in the provenance."""
    from model.spec import apply_overrides

    spec = load_engine("honda-crf450r")
    keys = sorted(spec.provenance)
    assert len(keys) == 63
    for key in keys:
        table, field = key.split(".")
        value = getattr(getattr(spec, table), field)
        new = apply_overrides(spec, {key: value})
        assert getattr(getattr(new, table), field) == value
        assert new.provenance[key].startswith("override")


def test_transient_sweep_of_the_microphone_distance_follows_eq_16():
    """An override reaches the transient model: twice the distance, 6.02 dB
    less SPL (seed 004 eq 16) with the same sound power."""
    kw = dict(mode="transient", cycles=1, settings={"grid": (10, 6), "max_steps": 300, "out_deg": 0.5, "skip_deg": 0.0})
    near = simulate("honda-crf450r", 3500, **kw)
    far = simulate("honda-crf450r", 3500, overrides={"structure.microphone_distance": "2 m"}, **kw)
    assert far.spec.structure.microphone_distance == 2.0
    np.testing.assert_allclose(far.traces["lw_ts_db"], near.traces["lw_ts_db"], rtol=1e-12)
    ok = np.isfinite(near.traces["spl_ts_db"])
    assert ok.sum() > 10
    np.testing.assert_allclose((near.traces["spl_ts_db"] - far.traces["spl_ts_db"])[ok], 10 * np.log10(4), rtol=1e-9)
    assert near.summary["acoustics"]["combined_spl_energy_average_db"] - far.summary["acoustics"][
        "combined_spl_energy_average_db"
    ] == pytest.approx(10 * np.log10(4), rel=1e-9)


def test_model_never_imports_slapsig():
    """DESIGN.md: slapsig may import model; model never imports slapsig (a
    fresh interpreter importing every model module loads no slapsig module)."""
    import pkgutil
    import subprocess

    import model

    mods = sorted(f"model.{m.name}" for m in pkgutil.iter_modules(model.__path__))
    assert {"model.simulation", "model.transient", "model.reynolds", "model.acoustics"} <= set(mods)
    code = (
        "import importlib, sys\n"
        f"for m in {mods!r}: importlib.import_module(m)\n"
        "bad = sorted(m for m in sys.modules if m == 'slapsig' or m.startswith('slapsig.'))\n"
        "print(len(bad)); sys.exit(1 if bad else 0)\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    assert res.stdout.strip() == "0"


def test_transient_run_continues_from_a_previous_result():
    """A transient SimulationResult as initial_state: the new run starts from
    its end, compares its first cycle with the old run's last and needs no
    run-in; the summary names the setting without dumping the result."""
    kw = dict(mode="transient", cycles=1)
    fast = {"grid": (10, 6), "dt": 2e-5}
    first = simulate("honda-crf450r", 3500, settings=fast, **kw)
    p1 = first.summary["transient"]["periodicity"]
    assert p1["reached"] and p1["run_in_cycles"] > 0 and first.summary["acoustics"]["skip_deg"] == 0.0
    more = simulate("honda-crf450r", 3500, settings={**fast, "initial_state": first}, **kw)
    p2 = more.summary["transient"]["periodicity"]
    assert p2["compared_with_previous_run"] and p2["cycles_run"] == 1 and p2["run_in_cycles"] == 0
    assert more.summary["settings"]["initial_state"].startswith("previous run (SimulationResult")
    for col in ("e_t_m", "e_b_m"):
        assert more.traces[col].iloc[0] == first.traces[col].iloc[-1]
        # periodic to within the tolerance: the continued cycle retraces the first run's
        np.testing.assert_allclose(more.traces[col], first.traces[col], atol=0.05 * 50e-6)
    json.dumps(more.summary)


def test_merge_tolerance_setting_reaches_the_events():
    """Lumped slaps follow the quasi-static reversals by 7-39 deg at 3500 rpm: the default 2 deg keeps them
    apart, a 45 deg tolerance makes each pair one event with the impact as its primary."""
    kw = dict(mode="lumped", cycles=1)
    apart = simulate("honda-crf450r", 3500, settings={"step_deg": 0.5}, **kw)
    assert apart.summary["events_by_method"] == {REVERSAL_QS: 6, "impact": 6}
    joined = simulate("honda-crf450r", 3500, settings={"step_deg": 0.5, "merge_tol_deg": 45.0}, **kw)
    ev = joined.events
    assert ev["method"].tolist() == ["impact"] * 6 and set(ev["methods"]) == {f"impact; {REVERSAL_QS}"}
    np.testing.assert_allclose(ev["crank_deg"], apart.events[apart.events["method"] == "impact"]["crank_deg"])
    assert joined.summary["per_cycle"][0]["force_reversals_qs"] == 6
    with pytest.raises(ModelInputError, match="merge_tol_deg"):
        simulate("honda-crf450r", 3500, settings={"merge_tol_deg": "wide"}, **kw)


def test_simulation_settings_dataclass_and_the_settings_mapping():
    import dataclasses

    from model.simulation import SETTINGS, SimulationSettings

    s = SimulationSettings(step_deg=0.5, seed=3)
    assert s.step_deg == 0.5 and s.skip_deg is None and s.merge_tol_deg == 2.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.step_deg = 1.0  # type: ignore[misc]
    with pytest.raises(ModelInputError) as info:
        SimulationSettings(step_deg=0.7)
    assert str(info.value) == (
        "simulation setting step_deg = 0.7: expected an output crank-angle step > 0 deg of the quasi-static and "
        "lumped modes that divides 720"
    )
    with pytest.raises(ModelInputError, match=r"simulation setting seed = -1: expected .*whole number >= 0"):
        SimulationSettings(seed=-1)
    with pytest.raises(ModelInputError, match=r"simulation setting rtol = True: expected"):
        SimulationSettings(rtol=True)
    assert set(SETTINGS) == {f.name for f in dataclasses.fields(SimulationSettings)}
    # unknown keys outside the transient mode: refused with the accepted ones
    with pytest.raises(ModelInputError, match=r"unknown setting\(s\) grid for mode 'lumped'; accepted: step_deg, "):
        simulate("honda-crf450r", 3500, mode="lumped", settings={"grid": (10, 6)})
