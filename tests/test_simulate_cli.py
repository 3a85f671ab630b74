"""`slapsig simulate`: outputs, overrides, bad input and exit codes."""

import json
import re

import numpy as np
import pandas as pd
import pytest

from slapsig.cli import main


def test_simulate_writes_summary_tables_and_figures(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(
        [
            "simulate",
            "--engine",
            "honda-crf450r",
            "--rpm",
            "3500",
            "--cycles",
            "2",
            "--mode",
            "lumped",
            "--out",
            str(out),
            "--set",
            "piston.clearance=40um",
            "--set",
            "step_deg=0.5",
            "--no-progress",
        ]
    )
    assert rc == 0
    names = {p.name for p in out.iterdir()}
    assert {
        "summary.json",
        "predicted_events.csv",
        "traces.csv",
        "impacts.csv",
        "side_force.png",
        "eccentricity.png",
        "block_acceleration.png",
    } <= names
    s = json.loads((out / "summary.json").read_text())
    assert s["overrides"] == {"piston.clearance": "40um"} and s["settings"] == {"step_deg": 0.5}
    tr = pd.read_csv(out / "traces.csv")
    assert len(tr) == 2 * 1440 and tr["e_t_m"].abs().max() < 40e-6 + 30e-6
    ev = pd.read_csv(out / "predicted_events.csv")
    assert {"lateral-force reversal (quasi-static)", "impact"} <= set(ev["method"])
    assert ((ev["crank_deg"] >= 0) & (ev["crank_deg"] < 720)).all() and set(ev["source"]) == {"predicted"}
    assert "reversals" in capsys.readouterr().out


@pytest.mark.parametrize(
    "args, match",
    [
        (["--engine", "no-such-engine", "--rpm", "3500"], "unknown engine"),
        (["--engine", "honda-crf450r", "--rpm", "3500", "--set", "piston.clearance=-3um"], "piston.clearance"),
        (["--engine", "honda-crf450r", "--rpm", "3500", "--set", "nokey"], "key=value"),
        (["--engine", "honda-crf450r", "--rpm", "3500", "--pressure", "absent.csv"], "not found"),
        (["--engine", "honda-crf450r", "--rpm", "0"], "speed"),
        (["--engine", "honda-crf450r", "--rpm", "3500", "--mode", "lumped", "--set", "rtol=abc"], "rtol"),
        (["--engine", "honda-crf450r", "--rpm", "3500", "--set", "skip_deg=x"], "skip_deg"),
        (["--engine", "honda-crf450r", "--rpm", "3500", "--mode", "transient", "--set", "dt=abc"], "dt"),
        (["--engine", "honda-crf450r", "--rpm", "3500", "--mode", "transient", "--set", "grid=40x20"], "grid"),
        (["--engine", "honda-crf450r", "--rpm", "3500", "--mode", "transient", "--set", "max_steps=1.5"], "max_steps"),
        (
            ["--engine", "honda-crf450r", "--rpm", "3500", "--mode", "transient", "--set", "piezoviscous=yes"],
            "piezoviscous",
        ),
        (
            ["--engine", "honda-crf450r", "--rpm", "3500", "--mode", "transient", "--set", "initial_state=0,0"],
            "initial_state",
        ),
        (
            ["--engine", "honda-crf450r", "--rpm", "3500", "--mode", "transient", "--set", "initial_state=nowhere"],
            "initial_state = 'nowhere': not found",
        ),
        (["--engine", "honda-crf450r", "--rpm", "3500", "--mode", "transient", "--set", "run_in=often"], "run_in"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, args, match):
    out = tmp_path / "run"
    rc = main(["simulate", *args, "--out", str(out)])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and match in err[0]
    assert not out.exists()


def test_set_values_parse_to_booleans_numbers_and_tuples():
    from slapsig.commands.simulate import parse_sets

    overrides, settings = parse_sets(
        [
            "piston.clearance=20um",
            "grid=40,20",
            "dt=2.5e-6",
            "max_steps=300",
            "piezoviscous=false",
            "cavitation=jfo",
            "signal_modes_hz=700, 1300.5",
        ]
    )
    assert overrides == {"piston.clearance": "20um"}
    assert settings == {
        "grid": (40, 20),
        "dt": 2.5e-6,
        "max_steps": 300,
        "piezoviscous": False,
        "cavitation": "jfo",
        "signal_modes_hz": (700, 1300.5),
    }
    assert isinstance(settings["max_steps"], int) and isinstance(settings["dt"], float)


def test_existing_output_is_replaced_only_on_success(tmp_path):
    out = tmp_path / "run"
    assert main(["simulate", "--engine", "honda-crf450r", "--rpm", "3500", "--cycles", "1", "--out", str(out)]) == 0
    before = (out / "summary.json").read_text()
    assert (
        main(
            [
                "simulate",
                "--engine",
                "honda-crf450r",
                "--rpm",
                "3500",
                "--cycles",
                "1",
                "--out",
                str(out),
                "--set",
                "geometry.bore=1km",
            ]
        )
        == 2
    )
    assert (out / "summary.json").read_text() == before


def test_transient_writes_its_figures_levels_and_a_progress_bar(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("SLAPSIG_PROGRESS", "1")
    out = tmp_path / "run"
    rc = main(
        [
            "simulate",
            "--engine",
            "honda-crf450r",
            "--rpm",
            "3500",
            "--torque",
            "40",
            "--mode",
            "transient",
            "--cycles",
            "1",
            "--out",
            str(out),
            "--set",
            "max_steps=600",
            "--set",
            "out_deg=0.2",
        ]
    )
    assert rc == 0
    captured = capsys.readouterr()
    assert "transient EHL" in captured.err and "/600 [" in captured.err  # tqdm bar of the time steps
    names = {p.name for p in out.iterdir()}
    assert {
        "summary.json",
        "predicted_events.csv",
        "traces.csv",
        "side_force.png",
        "eccentricity.png",
        "eccentricity_velocity.png",
        "film_thickness.png",
        "sound_power.png",
        "spl.png",
    } <= names
    s = json.loads((out / "summary.json").read_text())
    assert s["transient"]["steps"] == 600 and s["settings"]["max_steps"] == 600
    ac = s["acoustics"]
    assert ac["band_hz"] == [450.0, 3500.0]
    tr = pd.read_csv(out / "traces.csv")
    assert {"impedance_ts_n_s_m", "attenuation_ts", "spl_ats_db", "predicted_signal_ts"} <= set(tr.columns)
    # the filtered level recomputed from traces.csv: both sources at one microphone, band-passed at the
    # output rate, energy average after the start-up
    from slapsig.signal.filters import bandpass

    fs = 1.0 / np.median(np.diff(tr["time_s"]))
    assert fs == pytest.approx(s["transient"]["output_sample_rate_hz"], rel=1e-6)
    mic = bandpass((tr["predicted_signal_ts"] + tr["predicted_signal_ats"]).to_numpy(), fs, 450.0, 3500.0)
    keep = tr["crank_deg"] >= tr["crank_deg"].iloc[0] + ac["skip_deg"]
    level = 10 * np.log10(np.mean(mic[keep.to_numpy()] ** 2) / 20e-6**2)
    assert ac["filtered_spl_energy_average_db"] == pytest.approx(level, abs=1e-3)  # CSV rounding only
    assert abs(level - ac["combined_spl_energy_average_db"]) < 3.0
    assert "band-passed 450-3500 Hz" in captured.out


def test_model_failure_exits_3_with_one_line_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(
        [
            "simulate",
            "--engine",
            "honda-crf450r",
            "--rpm",
            "3500",
            "--mode",
            "transient",
            "--cycles",
            "1",
            "--out",
            str(out),
            "--set",
            "max_newton=1",
            "--set",
            "tol=1e-12",
            "--no-progress",
        ]
    )
    assert rc == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: transient EHL did not converge at crank angle")
    assert "step 1 of" in err[0]
    assert not out.exists()


COARSE = ["--set", "grid=10,6", "--set", "dt=2e-5", "--no-progress"]  # the run-in behaves as on the fine grid


def test_transient_summary_records_the_run_in(tmp_path, capsys):
    """--cycles 1 from the centred start: the start-up cycle and the one it is
    compared with are run in, the third is reported (summary, traces.csv
    and the printed line)."""
    out = tmp_path / "run"
    rc = main(
        [
            "simulate",
            "--engine",
            "honda-crf450r",
            "--rpm",
            "3500",
            "--mode",
            "transient",
            "--cycles",
            "1",
            "--out",
            str(out),
            "--set",
            "initial_state=0,0,0,0",
            *COARSE,
        ]
    )
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    per = s["transient"]["periodicity"]
    assert s["cycles"] == 1 and s["settings"]["initial_state"] == [0, 0, 0, 0]
    assert per["reached"] is True and per["cycles_run"] == 3 and per["run_in_cycles"] == 2
    assert per["cycles_reported"] == 1 and per["tolerance"] == 0.05 and per["initial_state"] == "given"
    assert [c["cycle"] for c in per["per_cycle"]] == [-2, -1, 0]
    ms = [c["mismatch"] for c in per["per_cycle"]]
    assert ms[0] is None and ms[1] > 1.0 and ms[2] <= 0.05 and per["last"] == ms[2]
    assert all(c["mismatch"] is None or c["mismatch"] == max(c["position"], c["velocity"]) for c in per["per_cycle"])
    tr = pd.read_csv(out / "traces.csv")
    assert tr["crank_deg"].iloc[0] == 0.0 and tr["crank_deg"].iloc[-1] == pytest.approx(720.0)
    assert tr["time_s"].iloc[0] == 0.0 and set(tr["cycle"]) == {0, 1}  # the closing sample starts cycle 1
    # the reported cycle closes on itself within the tolerance
    c = 50e-6  # the CRF450R's clearance
    assert abs(tr["e_t_m"].iloc[-1] - tr["e_t_m"].iloc[0]) < 0.05 * c
    assert s["acoustics"]["skip_deg"] == 0.0  # after a run-in there is no start-up to discount
    printed = capsys.readouterr().out
    assert re.search(
        r"transient: periodic \(tolerance 0\.05 of the clearance\) after 3 cycles run, 2 of them "
        r"run-in; mismatch per cycle: -, \d\.\d+, 0\.0\d+",
        printed,
    )
    # a sweep step from the end of that run (its folder): no run-in, the folder is only read
    before = (out / "traces.csv").read_bytes()
    nxt = tmp_path / "next"
    rc = main(
        [
            "simulate",
            "--engine",
            "honda-crf450r",
            "--rpm",
            "3500",
            "--mode",
            "transient",
            "--cycles",
            "1",
            "--out",
            str(nxt),
            "--set",
            f"initial_state={out}",
            *COARSE,
        ]
    )
    assert rc == 0 and (out / "traces.csv").read_bytes() == before
    s2 = json.loads((nxt / "summary.json").read_text())
    per2 = s2["transient"]["periodicity"]
    assert per2["compared_with_previous_run"] and per2["cycles_run"] == 1 and per2["reached"]
    assert s2["settings"]["initial_state"] == f"previous run: {out / 'traces.csv'}"
    # writing over the run it starts from is refused (inputs stay untouched)
    assert (
        main(
            [
                "simulate",
                "--engine",
                "honda-crf450r",
                "--rpm",
                "3500",
                "--mode",
                "transient",
                "--out",
                str(out),
                "--set",
                f"initial_state={out}",
                *COARSE,
            ]
        )
        == 2
    )
    assert (out / "traces.csv").read_bytes() == before


def test_not_periodic_within_max_cycles_exits_3(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(
        [
            "simulate",
            "--engine",
            "honda-crf450r",
            "--rpm",
            "3500",
            "--mode",
            "transient",
            "--cycles",
            "1",
            "--out",
            str(out),
            "--set",
            "initial_state=0,0,0,0",
            "--set",
            "max_cycles=2",
            *COARSE,
        ]
    )
    assert rc == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: transient EHL: the motion is not periodic after 2 cycles")
    assert "periodicity_tol = 0.05" in err[0] and "raise max_cycles" in err[0]
    assert not out.exists()
