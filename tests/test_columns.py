"""The column dictionary (slapsig.columns) stays true: docs/columns.md is its
text, its names are the code's constants, and the CSVs the commands really
write hold exactly its columns."""

from __future__ import annotations

import contextlib
import csv
import io
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import model.lumped
import model.result
import model.slap_events
import model.transient
from slapsig.batch import task
from slapsig.batch.sweep import _HEAD as SWEEP_HEAD
from slapsig.batch.sweep import RESULT_COLUMNS as SWEEP_RESULT_COLUMNS
from slapsig.cli import main
from slapsig.columns import DICTIONARY, SCHEMA, TABLES, Column, Table, markdown, problems
from slapsig.crank.timing import CYCLE_COLUMNS
from slapsig.datasets import recording_or_demo
from slapsig.events.classes import CLUSTER_COLUMNS
from slapsig.events.detection import DETECTION_COLUMNS, EVENT_COLUMNS
from slapsig.events.schema import COLUMN_UNITS, SCHEMA_COLUMNS
from slapsig.mobility.hits import Hit
from slapsig.mobility.synthetic import simulate_hammer_test
from slapsig.validate.result import COLUMNS as VALIDATE_COLUMNS
from slapsig.validate.result import TRACE_COLUMNS as VALIDATE_TRACE_COLUMNS

ROOT = Path(__file__).resolve().parents[1]
REGENERATE = "run `python -m slapsig.columns > docs/columns.md`"


def _names(command: str, file: str) -> list[str]:
    return [c.name for c in DICTIONARY[command][file]]


# ---------------------------------------------------------------------------- the text and the names
def test_docs_columns_md_is_the_generated_text():
    text = (ROOT / "docs" / "columns.md").read_text(encoding="utf-8")
    assert text == markdown(), f"docs/columns.md differs from slapsig.columns: {REGENERATE}"


def test_python_m_slapsig_columns_prints_it():
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, "-m", "slapsig.columns"], capture_output=True, text=True, env=env, check=True, cwd=ROOT
    )
    assert out.stdout == markdown()
    assert out.stdout.startswith("# Column dictionary\n")


def test_the_dictionary_is_whole():
    assert problems() == [], "slapsig.columns lacks or keeps descriptions: " + "; ".join(problems())
    for command, files in TABLES.items():
        assert set(files) == set(DICTIONARY[command])
        for name, table in files.items():
            assert table.row and all(c.unit and c.meaning for c in table.columns), (command, name)
            dup = {c.name for c in table.columns if [d.name for d in table.columns].count(c.name) > 1}
            assert not dup, f"{command}/{name}: columns listed twice: {dup}"


CONSTANTS = {
    ("analyse", "events.csv"): EVENT_COLUMNS,
    ("analyse", "detections.csv"): DETECTION_COLUMNS,
    ("analyse", "clusters.csv"): CLUSTER_COLUMNS,
    # slapsig.analysis.Analysis.cycles_table: the crank angle's table and the events per side
    ("analyse", "cycles.csv"): (*CYCLE_COLUMNS, "events_ts", "events_ats", "events_no_side", "events_total"),
    # ValidationResult.events_table: the schema, then these three
    ("validate", "events.csv"): (*SCHEMA_COLUMNS, "methods", "event_class", "matched"),
    ("validate", "model_traces.csv"): VALIDATE_TRACE_COLUMNS,
    **{("validate", f): [c for c, _, _ in cols] for f, cols in VALIDATE_COLUMNS.items()},
    ("simulate", "traces.csv"): model.result.TRACE_COLUMNS,
    ("simulate", "predicted_events.csv"): model.slap_events.EVENT_COLUMNS,
    ("simulate", "impacts.csv"): (*model.lumped._IMPACT_COLUMNS, "primary"),
    ("simulate --sweep", "sweep.csv"): (*SWEEP_HEAD, "<key>", *SWEEP_RESULT_COLUMNS),
    ("simulate --sweep", "events.csv"): ("case", *model.slap_events.EVENT_COLUMNS),
    ("mobility", "hits.csv"): tuple(Hit(1, 0, 0, 1, 2, 1.0, True, "", 0, 8, 1.0).as_dict()),
    ("batch", "batch.csv"): task.COLUMNS,
    ("batch", "batch_events.csv"): ("recording", *task.CLUSTER_COLUMNS),
}


@pytest.mark.parametrize(("command", "file"), sorted(CONSTANTS), ids="/".join)
def test_names_are_the_codes_constants(command, file):
    assert _names(command, file) == list(CONSTANTS[(command, file)]), (
        f"{command}/{file}: the code's columns changed; describe them in slapsig/columns.py and {REGENERATE}"
    )


def test_events_tables_start_with_the_schema_and_its_units():
    assert [c.name for c in SCHEMA] == list(SCHEMA_COLUMNS)
    tables = [
        ("analyse", "events.csv"),
        ("validate", "events.csv"),
        ("simulate", "predicted_events.csv"),
        ("simulate --sweep", "events.csv"),
    ]
    for command, file in tables:
        cols = [c for c in DICTIONARY[command][file] if c.name != "case"]
        assert [c.name for c in cols[: len(SCHEMA_COLUMNS)]] == list(SCHEMA_COLUMNS), (command, file)
        assert {c.name: c.unit for c in cols[: len(SCHEMA_COLUMNS)]} == COLUMN_UNITS, (command, file)
    # the transient model's own traces are all described (model.simulation adds the quasi-static ones)
    assert set(model.transient.TRACE_COLUMNS) <= set(_names("simulate", "traces.csv"))


def test_patterns_match_their_instances_only():
    levels = TABLES["analyse"]["levels.csv"]
    assert levels.lookup("mic_ts_raw_db").name == "<channel>_raw_db"
    assert levels.lookup("acc 2_filtered_db").name == "<channel>_filtered_db"
    assert levels.lookup("mic_ts_raw") is None and levels.lookup("_raw_db") is None
    frf = TABLES["mobility"]["frf.csv"]
    assert frf.lookup("accelerance_re").name == "<kind>_re"
    assert frf.lookup("mobility_re").name == "mobility_re"  # the exact name before the pattern
    assert frf.lookup("compliance_re") is None
    assert not Column("a", "-", "x").is_pattern and Column("<ch>_x", "-", "x").matches("acc_x")


# ---------------------------------------------------------------------------- real outputs
def _run(*argv: object) -> None:
    out, err = io.StringIO(), io.StringIO()
    with warnings.catch_warnings(), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        warnings.simplefilter("ignore")
        rc = main([str(a) for a in argv] + ["--no-progress"])
    assert rc == 0, f"slapsig {' '.join(map(str, argv))} exited {rc}: {err.getvalue()}{out.getvalue()}"


def _hammer_file(path: Path) -> Path:
    """A simulated impact test of a 2-DOF structure (two modes in 50-1500 Hz), .npy (time, force, response)."""
    fs, n = 8192.0, int(1.05 * 8192)
    params = dict(m1=1.0, k1=1e6, c1=60.0, m2=0.5, k2=2e6, c2=40.0)
    f, x = simulate_hammer_test("2dof", params, fs=fs, n=n, hit_times_s=0.02 + 0.2 * np.arange(5))
    rng = np.random.default_rng(1)
    f = f + 0.05 * rng.standard_normal(n)
    x = x + 1e-3 * np.max(np.abs(x)) * rng.standard_normal(n)
    np.save(path, np.array([np.arange(n) / fs, f, x]))
    return path


SWEEP = """\
[sweep]
engine = "honda-crf450r"
mode = "quasi-static"
cycles = 1
rpm = 3500
workers = 0
[grid]
"piston.clearance" = ["20 um", "30 um"]
"""

ENGINE = ["--engine", "honda-crf450r", "--rpm", "3500", "--cycles", "1"]
#: One transient cycle, coarse (about 5 s): the columns, not the physics, are checked here.
TRANSIENT = ["--set", "run_in=0", "--set", "dt=2e-5", "--set", "grid=10,6", "--set", "out_deg=1"]


@pytest.fixture(scope="module")
def outputs(tmp_path_factory) -> dict[str, list[Path]]:
    """Each command run on small inputs: command -> its output folders."""
    d = tmp_path_factory.mktemp("columns")
    demo, channels = recording_or_demo(None)
    (d / "a.csv").write_text("cycle,crank_deg,side,time_s\n0,10.0,TS,0.001\n0,200.0,ATS,0.01\n1,15.0,TS,0.04\n")
    (d / "b.csv").write_text("cycle,crank_deg,side,time_s,snr_db\n0,11.0,TS,0.0011,15\n1,14.0,ATS,0.0399,20\n")
    (d / "sweep.toml").write_text(SWEEP)
    runs = {
        "analyse": [("analyse", "--out", d / "analyse")],
        "validate": [("validate", "--mode", "quasi-static", "--out", d / "validate")],
        "score": [("score", d / "a.csv", d / "b.csv", "--out", d / "score")],
        "simulate": [
            ("simulate", *ENGINE, "--mode", mode, *(TRANSIENT if mode == "transient" else ()), "--out", d / mode)
            for mode in ("quasi-static", "lumped", "transient")
        ],
        "simulate --sweep": [("simulate", *ENGINE, "--sweep", d / "sweep.toml", "--out", d / "sweep")],
        "mobility": [
            (
                "mobility",
                _hammer_file(d / "hammer.npy"),
                *("--force", "force", "--response", "acceleration", "--model", "modes", "--band", "50", "1500"),
                *("--out", d / "mobility"),
            )
        ],
        "batch": [
            ("batch", demo, "--channels", channels, "--workers", "0", "--mode", "quasi-static", "--out", d / "batch")
        ],
    }
    for argv_list in runs.values():
        for argv in argv_list:
            _run(*argv)
    return {cmd: [Path(argv[-1]) for argv in argv_list] for cmd, argv_list in runs.items()}


def _header(path: Path) -> list[str]:
    with open(path, newline="", encoding="utf-8") as fh:
        return next(csv.reader(fh))


def _check(table: Table, header: list[str], where: str) -> list[str]:
    """Columns written but not in the dictionary, and the dictionary's that were not written."""
    unknown = [h for h in header if table.lookup(h) is None]
    missing = [c.name for c in table.columns if not c.optional and not c.is_pattern and c.name not in header]
    unused = [c.name for c in table.columns if c.is_pattern and not c.optional and not any(map(c.matches, header))]
    out = []
    if unknown:
        out.append(f"{where}: written but not in the dictionary: {unknown}")
    if missing or unused:
        out.append(f"{where}: in the dictionary but not written: {missing + unused}")
    return out


@pytest.mark.parametrize("command", list(TABLES))
def test_real_outputs_hold_the_dictionary_columns(outputs, command):
    """Every column of every CSV the command wrote is in the dictionary, every
    column the dictionary does not call optional is in it, and every file the
    dictionary lists was written by one of the runs."""
    tables = TABLES[command]
    seen, errors = set(), []
    for folder in outputs[command]:
        for path in sorted(folder.glob("*.csv")):
            assert path.name in tables, f"{command} wrote {path.name}, which the dictionary does not list"
            seen.add(path.name)
            errors += _check(tables[path.name], _header(path), f"{command}/{path.name} ({folder.name})")
        if command == "batch":  # each recording's report folder: validate's files
            for path in sorted(folder.glob("*/*.csv")):
                assert path.name in TABLES["validate"], f"batch wrote {path.parent.name}/{path.name}"
                errors += _check(TABLES["validate"][path.name], _header(path), f"batch/{path.parent.name}/{path.name}")
    assert not errors, "; ".join(errors) + f" (update slapsig/columns.py and {REGENERATE})"
    assert seen == set(tables), f"{command}: the dictionary lists files no run wrote: {set(tables) - seen}"


def test_sweep_key_columns_are_the_swept_keys(outputs):
    header = _header(outputs["simulate --sweep"][0] / "sweep.csv")
    table = TABLES["simulate --sweep"]["sweep.csv"]
    assert [h for h in header if table.lookup(h).name == "<key>"] == ["piston.clearance"]


def test_optional_traces_columns_are_those_of_some_mode(outputs):
    """Each optional traces.csv column is written by at least one mode, and
    every mode writes the columns its meaning does not restrict."""
    headers = {p.name: _header(p / "traces.csv") for p in outputs["simulate"]}
    written = set().union(*headers.values())
    cols = TABLES["simulate"]["traces.csv"].columns
    assert {c.name for c in cols if c.optional} <= written
    for mode, header in headers.items():
        named = {c.name for c in cols if c.optional and c.meaning.split(":")[0].replace(" ", "").split(",").count(mode)}
        assert named <= set(header), f"{mode} does not write {named - set(header)}"
        others = {c.name for c in cols if c.optional} - named
        assert not (others & set(header)), f"{mode} writes {others & set(header)}, said to be another mode's"
