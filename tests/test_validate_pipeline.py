"""`slapsig validate` and slapsig.validate(...) end to end on the bundled
SYNTHETIC demo: the files written, their column dictionary, byte-for-byte
determinism of two runs, the page's order and self-containment, the
summary's provenance; bad input per the CLI contract; and a recording not
made by this project's generator (../shared/cases)."""

from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path

import pandas as pd
import pytest

import slapsig
from slapsig.cli import main
from slapsig.datasets import path as dataset_path
from slapsig.output import MANIFEST
from slapsig.validate.result import COLUMNS, TABLES

pytestmark = pytest.mark.slow
DEMO = dataset_path("demo")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The demo validated twice: by the command line and by the Python API, same settings."""
    import contextlib
    import io

    root = tmp_path_factory.mktemp("validate")
    out_cli, out_api = root / "reports" / "demo", root / "api"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["validate", "--out", str(out_cli), "--no-progress", "-q"]) == 0
    result = slapsig.validate(out=out_api)
    return out_cli, out_api, buf.getvalue(), result


def test_files_written(runs):
    out, _, stdout, _ = runs
    s = json.loads((out / "summary.json").read_text())
    names = {p.name for p in out.iterdir()}
    assert names == {*TABLES, *s["figures"], "index.html", "summary.json", MANIFEST}
    assert set(s["tables"]) == set(TABLES) and s["report"] == "index.html"
    assert {"events.png", "scalograms.png", "levels.png", "model.png", "cycles.png"} <= set(s["figures"])
    assert set(json.loads((out / MANIFEST).read_text())["files"]) == names - {MANIFEST}
    # the command prints the verdict and where it wrote
    lines = stdout.strip().splitlines()
    assert lines[0].startswith(s["verdict"]["status"].upper() + ": " + s["verdict"]["headline"][:40])
    assert str(out.resolve()) in lines[-1]


def test_deterministic_byte_for_byte(runs):
    a, b, _, _ = runs
    for name in ("summary.json", *TABLES):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def _expand(table: str, header: list[str]) -> list[str]:
    """The dictionary's columns with ``<ch>``/``<mic>`` expanded for the channels the header has, channel by channel."""
    fixed = [c for c, _, _ in COLUMNS[table] if "<" not in c]
    per = [c.split(">", 1)[1] for c, _, _ in COLUMNS[table] if "<" in c]
    names = list(dict.fromkeys(h[: -len(per[0])] for h in header if per and h.endswith(per[0])))
    return fixed + [n + suffix for n in names for suffix in per]


@pytest.mark.parametrize("table", TABLES)
def test_columns_as_the_dictionary_says(runs, table):
    out = runs[0]
    header = pd.read_csv(out / table, nrows=0).columns.tolist()
    if table == "model_traces.csv":  # the columns the mode computes, in the dictionary's order
        known = [c for c, _, _ in COLUMNS[table]]
        assert header == [c for c in known if c in header] and {"crank_deg", "f_hyd_ts_n", "e_t_m"} <= set(header)
    else:
        assert header == _expand(table, header), table
    for col in COLUMNS[table]:
        assert col[1] and col[2], col  # a unit (or "-") and a meaning


def test_tables_agree_with_each_other(runs):
    out, _, _, res = runs
    ev = pd.read_csv(out / "events.csv")
    pairs = pd.read_csv(out / "matches.csv")
    det, pred = (
        ev[ev["source"] == "detected"].reset_index(drop=True),
        ev[ev["source"] == "predicted"].reset_index(drop=True),
    )
    # index_a / index_b are the positions among the detected / predicted rows of events.csv
    assert (pairs["crank_deg_a"] - det["crank_deg"].to_numpy()[pairs["index_a"]]).abs().max() < 1e-6
    assert (pairs["crank_deg_b"] - pred["crank_deg"].to_numpy()[pairs["index_b"]]).abs().max() < 1e-6
    assert det["matched"].sum() == pred["matched"].sum() == len(pairs)
    assert (pairs["error_deg"].abs() <= 3.0).all() and (pairs["side_a"] == pairs["side_b"]).all()
    # per class: the fraction of cycles in which a pair holds it
    cl = pd.read_csv(out / "classes.csv").set_index("event_class")
    per = pairs.groupby("event_class")["cycle"].nunique()
    for c, row in cl.iterrows():
        assert row["matched"] == per.get(c, 0) and row["fraction_detected"] == pytest.approx(
            row["matched"] / row["n_cycles"]
        )
    cyc = pd.read_csv(out / "cycles.csv")
    assert cyc["matched"].sum() == len(pairs) and cyc["predicted"].sum() == len(pred)
    assert (cyc["max_rpm"] > cyc["mean_rpm"]).all() and (cyc["mean_rpm"] > cyc["min_rpm"]).all()
    assert len(cyc) == res.cycles.size
    bp = pd.read_csv(out / "band_power.csv")
    assert list(bp.columns) == [
        "crank_deg",
        "acc_ts_measured_db",
        "acc_ts_predicted_db",
        "acc_ats_measured_db",
        "acc_ats_predicted_db",
    ]
    assert len(bp) == 360 and bp["acc_ts_measured_db"].between(60, 200).all()


def test_summary_provenance(runs):
    out, _, _, res = runs
    s = json.loads((out / "summary.json").read_text())
    assert s["synthetic"] is True
    assert s["inputs"]["sha256"] == hashlib.sha256((DEMO / "demo.tdms").read_bytes()).hexdigest()
    assert s["inputs"]["channel_map_sha256"] == hashlib.sha256((DEMO / "demo_channels.toml").read_bytes()).hexdigest()
    assert s["inputs"]["engine"] == "honda-crf450r" and len(s["inputs"]["engine_sha256"]) == 64
    assert s["verdict"]["status"] in ("agrees", "partly", "disagrees") and len(s["verdict"]["numbers"]) == 4
    assert s["settings"]["mode"] == "transient" and s["settings"]["tolerance_deg"] == 3.0
    assert s["settings"]["model_settings"] == {"grid": [30, 15], "dt": 2e-05}
    mi = s["model_input"]
    assert mi["pegging"]["method"] == "as recorded" and 0.01 < mi["speed_fluctuation_in_cycle"] < 0.1
    assert len(mi["per_cycle"]["imep_net_pa"]) == len(mi["cycles"]) == res.cycles.size
    per = s["model"]["summary"]["transient"]["periodicity"]
    assert per["reached"] is True
    assert "wall" not in json.dumps(s)  # nothing that changes from run to run
    assert s["level_gap"]["factor_pa_s_m"] == pytest.approx(137.9, abs=0.1)
    for v in s["sound"].values():
        assert v["calibration"] == "none" and v["calibrated_predicted_spl_db"] is None
    assert set(s["versions"]) >= {"slapsig", "numpy", "scipy", "jinja2", "python"}
    assert s["data_quality"]["crank_angle"]["tdc_source"] == "given"


def test_page_order_and_self_contained(runs):
    out, _, _, res = runs
    page = (out / "index.html").read_text(encoding="utf-8")
    heads = re.findall(r"<h2 id=\"[^\"]+\">([^<]+)</h2>", page)
    assert heads == ["Verdict", "Figures", "Match", "Signals and sound", "Data quality", "Provenance"]
    assert page.index("SYNTHETIC") < page.index('class="verdict') < page.index("<figure>") < page.index("<table>")
    assert res.verdict.headline.replace("'", "&#39;") in page
    s = json.loads((out / "summary.json").read_text())
    for name in s["figures"]:
        assert re.search(
            r'<img src="data:image/png;base64,[A-Za-z0-9+/=]+" alt="[^"]*" data-file="' + re.escape(name), page
        )
    # nothing fetched: no link or source outside the page, no script
    assert not re.search(r'(src|href)="(?!data:|#)', page) and "<script" not in page
    # long tables folded away
    assert "<details><summary>all matched pairs (matches.csv)" in page
    assert "Sound levels: the model against seed 004" in page and "137.9 Pa s/m" in page


def _err(capsys) -> list[str]:
    return [line for line in capsys.readouterr().err.splitlines() if line.strip()]


def test_bad_input_one_line_exit_2_nothing_written(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["validate", str(tmp_path / "missing.tdms"), "--out", str(out)]) == 2
    err = _err(capsys)
    assert len(err) == 1 and err[0].startswith("error: ") and "missing.tdms" in err[0]
    assert not out.exists()
    with pytest.raises(SystemExit) as e:
        main(["validate", "--tolerance", "0", "--out", str(out)])
    assert e.value.code == 2 and "tolerance" in capsys.readouterr().err and not out.exists()
    # a structure FRF that misses the band, refused before any work
    short = tmp_path / "short.txt"
    short.write_text("freq_hz re im\n10 0.1 0.0\n500 0.2 0.1\n1000 0.3 0.2\n")
    assert main(["validate", "--structure", str(short), "--structure-kind", "accelerance", "--out", str(out)]) == 2
    err = _err(capsys)
    assert len(err) == 1 and "does not span the analysis band 450-3500 Hz" in err[0] and not out.exists()
    # a folder that slapsig did not write is refused, and kept as it was
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    assert main(["validate", "--out", str(mine)]) == 2
    assert "--overwrite" in _err(capsys)[0] and [p.name for p in mine.iterdir()] == ["notes.txt"]


def test_unpegged_pressure_refused(tmp_path, capsys):
    text = (DEMO / "demo_channels.toml").read_text()
    head, sep, rest = text.partition("[channels.pressure]\n")
    cmap = tmp_path / "offset.toml"
    cmap.write_text(head + sep + "offset = 0.12\n" + rest)  # 100 mV/bar: 1.2 bar low
    out = tmp_path / "out"
    assert main(["validate", str(DEMO / "demo.tdms"), "--channels", str(cmap), "--out", str(out), "-q"]) == 2
    err = _err(capsys)
    assert len(err) == 1 and "not absolute (pegged)" in err[0] and "--peg intake" in err[0]
    assert not out.exists()


def _shared_cases() -> Path:
    real = os.environ.get("SLAPSIG_REAL_DATA")
    return Path(real).parent / "cases" if real else Path(__file__).resolve().parents[2] / "shared" / "cases"


def test_on_a_recording_made_elsewhere(tmp_path):
    case = _shared_cases() / "dense3000"
    if not case.is_dir():
        pytest.skip(f"shared detection cases not found at {case.parent} (set SLAPSIG_REAL_DATA to shared/real)")
    res = slapsig.validate(case / "recording.tdms", case / "channels.toml", out=tmp_path / "dense")
    # its slaps are at angles of another generator, not the model's: the validation must not claim agreement,
    # and what the model seems to explain stays near what chance gives
    assert res.verdict.status != "agrees"
    assert res.explained["explained"] is None or res.explained["explained"] < res.chance["pooled"] + 0.4
    assert res.model_input.speed_rpm == pytest.approx(3000.0, rel=0.02)
    assert (tmp_path / "dense" / "index.html").is_file()
