"""`slapsig simulate`: outputs, overrides, bad input and exit codes."""

import json

import pandas as pd
import pytest

from slapsig.cli import main


def test_simulate_writes_summary_tables_and_figures(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["simulate", "--engine", "honda-crf450r", "--rpm", "3500", "--cycles", "2", "--mode", "lumped",
               "--out", str(out), "--set", "piston.clearance=40um", "--set", "step_deg=0.5", "--no-progress"])
    assert rc == 0
    names = {p.name for p in out.iterdir()}
    assert {"summary.json", "predicted_events.csv", "traces.csv", "impacts.csv", "side_force.png",
            "eccentricity.png", "block_acceleration.png"} <= names
    s = json.loads((out / "summary.json").read_text())
    assert s["overrides"] == {"piston.clearance": "40um"} and s["settings"] == {"step_deg": 0.5}
    tr = pd.read_csv(out / "traces.csv")
    assert len(tr) == 2 * 1440 and tr["e_t_m"].abs().max() < 40e-6 + 30e-6
    ev = pd.read_csv(out / "predicted_events.csv")
    assert {"lateral-force reversal", "impact"} <= set(ev["method"])
    assert "reversals" in capsys.readouterr().out


@pytest.mark.parametrize(
    "args, match",
    [
        (["--engine", "no-such-engine", "--rpm", "3500"], "unknown engine"),
        (["--engine", "honda-crf450r", "--rpm", "3500", "--set", "piston.clearance=-3um"], "piston.clearance"),
        (["--engine", "honda-crf450r", "--rpm", "3500", "--set", "nokey"], "key=value"),
        (["--engine", "honda-crf450r", "--rpm", "3500", "--pressure", "absent.csv"], "not found"),
        (["--engine", "honda-crf450r", "--rpm", "0"], "speed"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, args, match):
    out = tmp_path / "run"
    rc = main(["simulate", *args, "--out", str(out)])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and match in err[0]
    assert not out.exists()


def test_existing_output_is_replaced_only_on_success(tmp_path):
    out = tmp_path / "run"
    assert main(["simulate", "--engine", "honda-crf450r", "--rpm", "3500", "--cycles", "1", "--out", str(out)]) == 0
    before = (out / "summary.json").read_text()
    assert main(["simulate", "--engine", "honda-crf450r", "--rpm", "3500", "--cycles", "1", "--out", str(out),
                 "--set", "geometry.bore=1km"]) == 2
    assert (out / "summary.json").read_text() == before
