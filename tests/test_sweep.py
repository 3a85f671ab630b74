"""Model sweeps (slapsig.batch.sweep, ``slapsig simulate --sweep``): on a
real LocalCluster (processes, loopback only, 2 workers) each case equals a
direct ``model.simulation.simulate`` call; its row equals numbers computed
here from that call's traces, impacts and events; the pin offset moves the
quasi-static reversals by the slider-crank's asin(offset / r); bad sweep
files get one-line errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from model.simulation import simulate
from model.slap_events import REVERSAL_QS, REVERSAL_TRANSIENT, found_by
from slapsig.batch import SWEEP_COLUMNS, SweepFileError, load_sweep, sweep
from slapsig.cli import main

ENGINE = "honda-crf450r"

LUMPED = """
[sweep]
engine = "honda-crf450r"
mode = "lumped"
cycles = 1
torque = 40

[set]
step_deg = 1.0

[grid]
"piston.clearance" = ["30 um", 50e-6]
rpm = [3000, 3500]
"""

QUASI_STATIC = """
[sweep]
mode = "quasi-static"
cycles = 1
rpm = 3500

[[case]]
name = "centred"
"geometry.pin_offset" = 0.0
torque = 40

[[case]]
name = "offset"
"geometry.pin_offset" = "0.5 mm"
torque = 40

[[case]]
name = "offset, cool oil, half load"
"geometry.pin_offset" = "0.5 mm"
"operating.oil_temperature" = "60 degC"
torque = 20
"""


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed", reason="sweeps run on dask.distributed (the batch extra)")
    lc = distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        memory_limit="1GiB",
        silence_logs=40,
    )
    try:
        yield lc.scheduler_address
    finally:
        lc.close()


def _toml(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


@pytest.fixture(scope="module")
def lumped(cluster, tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    return sweep(_toml(d, LUMPED), scheduler=cluster, out=d / "out")


def test_lumped_grid_equals_direct_simulate(lumped):
    t = lumped.table
    assert list(t["status"]) == ["ok"] * 4
    assert list(t.columns) == ["case", "name", "status", "error", "piston.clearance", *SWEEP_COLUMNS]
    # clearance outer, rpm inner (the grid's last key varies fastest)
    np.testing.assert_allclose(t["piston.clearance"], [30e-6, 30e-6, 50e-6, 50e-6], rtol=1e-12)
    assert list(t["speed_rpm"]) == [3000.0, 3500.0, 3000.0, 3500.0]
    assert t.loc[0, "name"] == "piston.clearance=30 um, rpm=3000"
    for k, row in t.iterrows():
        r = simulate(
            ENGINE,
            row["speed_rpm"],
            torque_nm=40.0,
            mode="lumped",
            cycles=1,
            overrides={"piston.clearance": row["piston.clearance"]},
            settings={"step_deg": 1.0},
        )
        ev = lumped.events[lumped.events["case"] == k].drop(columns="case").reset_index(drop=True)
        pd.testing.assert_frame_equal(ev, r.events, check_dtype=False)
        tr = r.traces
        assert row["side_force_max_ts_n"] == pytest.approx(tr["side_force_qs_n"].max(), rel=1e-12)
        assert row["side_force_max_ats_n"] == pytest.approx(-tr["side_force_qs_n"].min(), rel=1e-12)
        acc = tr["block_accel_ts_m_s2"].to_numpy()
        assert row["block_accel_db"] == pytest.approx(10 * math.log10(np.mean(acc**2) / 1e-12), abs=1e-9)
        assert row["block_accel_max_m_s2"] == pytest.approx(np.abs(acc).max(), rel=1e-12)
        assert row["impact_velocity_max_m_s"] == pytest.approx(r.impacts["impact_velocity_m_s"].abs().max())
        slaps = r.impacts[r.impacts["primary"].astype(bool)]  # the lumped model's own count of slaps
        assert row["slap_method"] == "impact"
        assert row["slaps_ts_per_cycle"] == (slaps["side"] == "TS").sum() > 0
        assert row["slaps_ats_per_cycle"] == (slaps["side"] == "ATS").sum() > 0
        assert row["events_per_cycle"] == len(r.events)
        assert row["imep_net_pa"] == pytest.approx(np.mean(r.summary["pressure"]["imep_net_pa"]), rel=1e-12)
        assert np.isnan(row["spl_db"])  # lumped: no acoustics
    # a larger clearance lets the piston hit faster (more free flight before the wall)
    v = t["impact_velocity_max_m_s"].to_numpy()
    assert (v[2:] > v[:2]).all()  # rows 2, 3: 50 um; rows 0, 1: 30 um, at the same speeds


def test_outputs_and_figures(lumped):
    out = lumped.out
    assert set(lumped.files) == {"sweep.csv", "events.csv", "sweep_piston_clearance.png", "sweep_rpm.png"} | {
        "summary.json"
    }
    assert sorted(p.name for p in out.iterdir()) == sorted([*lumped.files, ".slapsig-manifest.json"])
    assert sorted(json.loads((out / ".slapsig-manifest.json").read_text())["files"]) == sorted(lumped.files)
    t = pd.read_csv(out / "sweep.csv", keep_default_na=False, na_values=[""])
    assert t["error"].isna().all() and (lumped.table["error"] == "").all()  # an empty field
    pd.testing.assert_frame_equal(t.drop(columns="error"), lumped.table.drop(columns="error"), check_dtype=False)
    ev = pd.read_csv(out / "events.csv")
    assert ev.columns[0] == "case" and len(ev) == len(lumped.events)


def test_quasi_static_cases_and_pin_offset(tmp_path):
    res = sweep(_toml(tmp_path, QUASI_STATIC), engine=ENGINE, workers=0)  # in this process, no cluster
    t = res.table
    assert list(t["name"]) == ["centred", "offset", "offset, cool oil, half load"]
    assert res.spec.swept == ("geometry.pin_offset", "torque", "operating.oil_temperature")
    assert list(t["geometry.pin_offset"]) == pytest.approx([0.0, 0.5e-3, 0.5e-3])
    assert t.loc[2, "operating.oil_temperature"] == pytest.approx(333.15)
    assert t.loc[0, "operating.oil_temperature"] == pytest.approx(363.15)  # the spec's 90 degC, unswept there
    for k, row in t.iterrows():
        r = simulate(
            ENGINE,
            3500.0,
            torque_nm=row["torque_nm"],
            mode="quasi-static",
            cycles=1,
            overrides={
                "geometry.pin_offset": row["geometry.pin_offset"],
                "operating.oil_temperature": row["operating.oil_temperature"],
            },
        )
        ev = res.events[res.events["case"] == k].drop(columns="case").reset_index(drop=True)
        pd.testing.assert_frame_equal(ev, r.events, check_dtype=False)
        assert row["side_force_max_ts_n"] == pytest.approx(r.traces["side_force_qs_n"].max(), rel=1e-12)
    # slider crank: the rod is parallel to the bore where r sin(theta) + e = 0, so the reversals at BDC and
    # at the gas-exchange TDC move by asin(e / r) (seeds 001/002 eq 2 geometry)
    r_crank = 0.0621 / 2
    shift = math.degrees(math.asin(0.5e-3 / r_crank))
    for k, expect in ((0, 0.0), (1, shift)):
        ev = res.events[res.events["case"] == k]
        rev = ev[found_by(ev, REVERSAL_QS)]
        ang = rev["crank_deg"].to_numpy()
        assert np.min(np.abs(ang - (180.0 + expect))) < 0.01
        assert np.min(np.abs(ang - (360.0 - expect))) < 0.01
    assert t.loc[2, "side_force_max_ts_n"] < t.loc[1, "side_force_max_ts_n"]  # half the load, less thrust


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[grid]\nrpm = []\n", "[grid] rpm = []: expected a non-empty list"),
        ("[grid]\nrpm = 3000\n", "[grid] rpm = 3000: expected a non-empty list"),
        ("[grid]\nrpm = [3000, 3000]\n", "[grid] rpm lists a value twice"),
        ("[grid]\nrpm = [0, 3000]\n", "rpm = 0: expected a positive number"),
        ('[grid]\n"piston.clearence" = [1e-5]\n', "override piston.clearence: unknown key"),
        ('[grid]\n"piston.clearance" = ["-3 um"]\n', "piston.clearance"),
        ('[grid]\n"operating.speed_rpm" = [3000]\n', "sweep the speed with rpm"),
        ("[grid]\nstepdeg = [1]\n", "[grid] stepdeg: not rpm, torque, a dotted engine-spec key"),
        ("[sweep]\nmode = 'fast'\n[grid]\nrpm = [1000]\n", "mode = 'fast': expected one of"),
        ("[sweep]\ncycles = 0\n[grid]\nrpm = [1000]\n", "cycles = 0: expected a whole number >= 1"),
        ("[sweep]\nspeed = 3\n[grid]\nrpm = [1000]\n", "[sweep] has unknown key(s) speed"),
        ("[sweeps]\n", "unknown table(s) sweeps"),
        ("[sweep]\nmode = 'lumped'\n", "nothing to sweep"),
        ("[[case]]\nname = 'a'\nrpm = 1000\n[[case]]\nname = 'a'\nrpm = 2000\n", "name 'a' given twice"),
        ("[grid]\nrpm = [1000]\n[[case]]\nrpm = 2000\n", "both set rpm"),
        ("[sweep]\nengine = 'no-such-engine'\n[grid]\nrpm = [1000]\n", "unknown engine 'no-such-engine'"),
        ("[sweep]\npressure = 'p.csv'\n[grid]\nrpm = [1000]\n", "pressure = 'p.csv': no such file"),
        ("[grid\nrpm = [1]\n", "TOML syntax error"),
        ("[sweep.x]\n[grid]\nrpm = [1]\n", "[sweep] has unknown key(s) x"),
    ],
)
def test_bad_sweep_files(tmp_path, text, message):
    p = _toml(tmp_path, text)
    with pytest.raises(SweepFileError) as info:
        load_sweep(p, engine=ENGINE)
    msg = str(info.value)
    assert message in msg and str(p) in msg and "\n" not in msg


def test_cli(cluster, lumped, tmp_path, capsys):
    """The command line gives the base (engine, rpm, mode), the file what varies and where it runs."""
    text = LUMPED.replace('engine = "honda-crf450r"\nmode = "lumped"\n', f'scheduler = "{cluster}"\n')
    f = _toml(tmp_path, text)
    out = tmp_path / "out"
    argv = ["simulate", "--engine", ENGINE, "--rpm", "3500", "--mode", "lumped", "--sweep", str(f), "--out", str(out)]
    assert main(argv) == 0
    cap = capsys.readouterr()
    assert "4 cases of honda-crf450r, lumped, 1 cycle(s) each, sweeping piston.clearance, rpm: 4 ok" in cap.out
    assert (out / "sweep_piston_clearance.png").is_file() and (out / "sweep_rpm.png").is_file()
    pd.testing.assert_frame_equal(  # the same cases as the API's: the same file
        pd.read_csv(out / "sweep.csv"), pd.read_csv(lumped.out / "sweep.csv"), check_exact=True
    )
    # a setting the model refuses, in one case: the whole file is refused before anything runs
    bad = _toml(
        tmp_path, text + '\n[[case]]\nname = "fine"\n\n[[case]]\nname = "bad step"\nstep_deg = 7.0\n', "bad.toml"
    )
    assert main([*argv[:-3], str(bad), "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {bad}: case 4 (bad step; piston.clearance=30 um, rpm=3000): ")
    assert "step_deg = 7.0" in err and err.count("\n") == 1
    assert not (tmp_path / "bad").exists()
    assert main(["simulate", "--engine", ENGINE, "--rpm", "3500", "--sweep", str(tmp_path / "none.toml")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: sweep file") and err.count("\n") == 1


def test_transient_levels_and_a_failing_case(tmp_path, capsys):
    """The transient columns, through the command line in this process: a short, coarse run (as
    tests/test_simulate.py) at twice the microphone distance has 20 log10(2) dB less SPL from the same sound
    power (seed 004 eq 16) and equals the direct call; a case whose film floor exceeds the clearance fails in
    the solver (ModelError) and is its row's error, the others carry on (exit 1)."""
    text = """
[sweep]
mode = "transient"
cycles = 1
workers = 0

[set]
grid = [10, 6]
max_steps = 300
out_deg = 0.5
skip_deg = 0.0

[grid]
"structure.microphone_distance" = ["1 m", "2 m"]

[[case]]
name = "film"

[[case]]
name = "contact"
h_floor = 1e-3
"""
    out = tmp_path / "out"
    argv = ["simulate", "--engine", ENGINE, "--rpm", "3500", "--sweep", str(_toml(tmp_path, text)), "--out", str(out)]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.count("error: case ") == 2 and "film thinner than h_floor" in err
    t = pd.read_csv(out / "sweep.csv", keep_default_na=False, na_values=[""])
    assert list(t["status"]) == ["ok", "ok", "error", "error"], t["error"].tolist()
    assert t["error"].iloc[2:].str.contains("did not converge").all()
    # sweep.csv holds 10 significant digits: 1e-7 dB of levels near 100 dB
    assert t.loc[0, "spl_db"] - t.loc[1, "spl_db"] == pytest.approx(20 * math.log10(2.0), abs=1e-7)
    assert t.loc[0, "spl_ts_db"] - t.loc[1, "spl_ts_db"] == pytest.approx(20 * math.log10(2.0), abs=1e-7)
    direct = simulate(
        ENGINE,
        3500.0,
        mode="transient",
        cycles=1,
        overrides={"structure.microphone_distance": 2.0},
        settings={"grid": (10, 6), "max_steps": 300, "out_deg": 0.5, "skip_deg": 0.0},
    )
    ac = direct.summary["acoustics"]
    assert t.loc[1, "spl_db"] == pytest.approx(ac["combined_spl_energy_average_db"], abs=1e-7)
    assert t.loc[1, "spl_ats_db"] == pytest.approx(ac["ats"]["spl_energy_average_db"], abs=1e-7)
    assert t.loc[1, "slap_method"] == REVERSAL_TRANSIENT
    rev = direct.events[found_by(direct.events, REVERSAL_TRANSIENT)]
    assert t.loc[1, "slaps_ts_per_cycle"] == (rev["side"] == "TS").sum()
    assert t.loc[1, "slaps_ats_per_cycle"] == (rev["side"] == "ATS").sum()
