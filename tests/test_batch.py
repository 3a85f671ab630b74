"""`slapsig batch` on a real LocalCluster (processes, loopback only, 2
workers, 1 GiB each) against the same recordings run one by one in this
process, reruns that recompute only what changed, and bad input.

The recordings are short slices of the bundled SYNTHETIC demo written as
new TDMS files, read with the demo's channel map (its torque line left out
so that each file's own torque property is the load).  Stretching a
slice's sample interval by 1/k runs the engine k times faster (known
speed); scaling the pressure channel scales the IMEP (known load).  One
recording is too short to hold an engine cycle: the bad one.  The batch
validates each in quasi-static mode (the fastest model; the transient
mode's predicted SPL is checked once, through the command line).
"""

from __future__ import annotations

import json
import os
import pickle
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from slapsig import datasets
from slapsig.batch import BATCH_COLUMNS, run_batch
from slapsig.batch.record import RECORD, current_record, write_record
from slapsig.batch.runner import expand_inputs, folder_names
from slapsig.cli import main
from slapsig.errors import SlapsigError
from slapsig.validate import ValidateSettings, validate

DEMO = datasets.path("demo")
FS = 51200.0
N = 8192  # 0.16 s: four complete cycles at 3500 rpm
QS = ValidateSettings(mode="quasi-static")

#: name -> (first sample, samples, speed factor k, pressure scale, torque property N m)
RECORDINGS = {
    "run_a": (0, N, 1.0, 1.0, 40.0),
    "run_b": (12000, N, 0.9, 0.8, 30.0),
    "run_c": (24000, N, 1.1, 1.2, 50.0),
    "short": (0, 1000, 1.0, 1.0, 40.0),  # 20 ms: no complete cycle
}


def write_slice(path: Path, start: int, n: int, k: float, pscale: float, torque: float) -> Path:
    """A slice of the demo as a new TDMS file (see the module docstring)."""
    import tomllib

    from nptdms import ChannelObject, RootObject, TdmsFile, TdmsWriter

    cmap = tomllib.loads((DEMO / "demo_channels.toml").read_text(encoding="utf-8"))
    pressure = cmap["channels"]["pressure"]["source"]  # "group/channel"; stored as volts = sensitivity x bar
    assert "offset" not in cmap["channels"]["pressure"]  # (so scaling the volts scales the pressure)
    src = TdmsFile.read(DEMO / "demo.tdms")
    objs = [RootObject(properties={"description": "SYNTHETIC slice of the slapsig demo", "torque_nm": torque})]
    for g in src.groups():
        if g.name == "Truth":
            continue
        for c in g.channels():
            x = np.asarray(c[start : start + n], dtype=np.float64)
            if f"{g.name}/{c.name}" == pressure:
                x = x * pscale
            props = {key: v for key, v in c.properties.items() if key != "wf_samples"}
            props["wf_increment"] = 1.0 / (FS * k)
            objs.append(ChannelObject(g.name, c.name, x.astype(np.float32), properties=props))
    with TdmsWriter(str(path)) as w:
        w.write_segment(objs)
    return path


@pytest.fixture(scope="module")
def cluster():
    """One LocalCluster for the module: its scheduler address."""
    distributed = pytest.importorskip("distributed", reason="slapsig batch needs the batch extra (dask.distributed)")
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


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("recordings")
    for name, args in RECORDINGS.items():
        write_slice(d / f"{name}.tdms", *args)
    text = (DEMO / "demo_channels.toml").read_text(encoding="utf-8")
    (d / "map.toml").write_text("".join(ln for ln in text.splitlines(True) if not ln.startswith("torque_nm")))
    return d


@pytest.fixture(scope="module")
def batches(cluster, inputs, tmp_path_factory):
    """The batch on the cluster and the same recordings one by one in this process."""
    base = tmp_path_factory.mktemp("batches")
    own = base / "in"  # a copy: the last test changes one of them
    shutil.copytree(inputs, own)
    glob = str(own / "*.tdms")
    on_cluster = run_batch([glob], channels=own / "map.toml", scheduler=cluster, out=base / "cluster", settings=QS)
    in_process = run_batch([glob], channels=own / "map.toml", workers=0, out=base / "one_by_one", settings=QS)
    return on_cluster, in_process, own


def test_cluster_batch_equals_one_by_one(batches):
    on_cluster, in_process, _ = batches
    a = (on_cluster.out / "batch.csv").read_text()
    b = (in_process.out / "batch.csv").read_text()
    assert a == b
    t = pd.read_csv(on_cluster.out / "batch.csv", keep_default_na=False, na_values=[""])
    assert list(t.columns) == list(BATCH_COLUMNS)
    assert list(t["folder"]) == ["run_a", "run_b", "run_c", "short"]  # sorted by input path
    assert list(t["status"]) == ["ok", "ok", "ok", "error"]
    err = t.loc[3, "error"]
    assert "short.tdms" in err and "shorter than one engine cycle" in err and "\n" not in err
    assert t.loc[:2, "error"].isna().all()
    assert t.loc[3, ["speed_rpm", "events_per_cycle_ts", "spl_ts_db", "f1", "verdict"]].isna().all()
    ok = t.iloc[:3]
    assert ok[["f1", "explained", "spl_ts_db", "spl_ats_db"]].notna().all().all()
    assert ok["verdict"].isin(["agrees", "partly", "disagrees"]).all()
    assert ok[["spl_predicted_ts_db", "spl_predicted_ats_db"]].isna().all().all()  # the quasi-static model is silent


def test_rows_against_direct_validation_and_ground_truth(batches, inputs):
    on_cluster, _, _ = batches
    t = pd.read_csv(on_cluster.out / "batch.csv", keep_default_na=False, na_values=[""]).set_index("folder")
    for name in ("run_a", "run_b", "run_c"):
        _, _, k, pscale, torque = RECORDINGS[name]
        row = t.loc[name]
        res = validate(inputs / f"{name}.tdms", inputs / "map.toml", settings=QS)  # in-process, nothing written
        a = res.analysis
        cyc = a.cycles_table()
        assert row["speed_rpm"] == pytest.approx(a.crank.mean_rpm, rel=1e-9)
        assert row["speed_rpm"] == pytest.approx(3500.0 * k, rel=0.015)  # the demo's speed, stretched
        assert row["torque_nm"] == torque
        assert row["n_cycles"] == a.crank.n_cycles >= 3
        assert row["events_per_cycle_ts"] == pytest.approx(cyc["events_ts"].mean(), rel=1e-9)
        assert row["events_per_cycle_ats"] == pytest.approx(cyc["events_ats"].mean(), rel=1e-9)
        assert row["events_per_cycle"] == pytest.approx(cyc["events_total"].mean(), rel=1e-9)
        assert row["imep_net_pa"] == pytest.approx(cyc["imep_net_pa"].mean(), rel=1e-9)
        assert row["f1"] == pytest.approx(res.match.metrics["f1"], rel=1e-9)
        assert row["explained"] == pytest.approx(res.explained["explained"], rel=1e-9)
        assert row["verdict"] == res.verdict.status
        for side in ("TS", "ATS"):
            (mic,) = [m for m in res.sound.values() if m.side == side]
            assert row[f"spl_{side.lower()}_db"] == pytest.approx(mic.measured_db, abs=1e-8)
        # the written report agrees with its row
        s = json.loads((on_cluster.out / name / "summary.json").read_text())
        assert row["sha256"] == s["inputs"]["sha256"] == a.recording.meta.sha256
        assert row["f1"] == pytest.approx(s["match"]["f1"], rel=1e-9)
        assert (on_cluster.out / name / "index.html").is_file()
    # the demo's pressure was scaled: the IMEP follows (linear in the pressure)
    imep = t.loc[["run_a", "run_b", "run_c"], "imep_net_pa"].to_numpy()
    assert imep[1] / imep[0] == pytest.approx(0.8, rel=0.03) and imep[2] / imep[0] == pytest.approx(1.2, rel=0.03)
    # the demo's strongest slap (TS, 14.2 deg in its ground truth) recurs in every recording
    truth = pd.read_csv(DEMO / "demo_events.csv", comment="#")
    loud = truth[truth["label"] == "slap"].sort_values("amplitude").iloc[-1]
    assert loud["side"] == "TS"
    ev = pd.read_csv(on_cluster.out / "batch_events.csv", keep_default_na=False, na_values=[""])
    for rec in t.loc[["run_a", "run_b", "run_c"], "recording"]:
        e = ev[(ev["recording"] == rec) & (ev["fraction_of_cycles"] >= 0.75)]
        assert ((e["side"] == "TS") & ((e["mean_deg"] - loud["crank_deg"]).abs() < 3.0)).any()


def test_batch_outputs_and_index(batches):
    on_cluster, _, _ = batches
    out = on_cluster.out
    assert set(on_cluster.files) == {
        "batch.csv",
        "batch_events.csv",
        "spl_trend.png",
        "event_angle_trend.png",
        "index.html",
        "batch.json",
    }
    page = (out / "index.html").read_text()
    for name in ("run_a", "run_b", "run_c"):
        assert f'<a href="{name}/index.html">' in page
    assert 'href="short/index.html"' not in page  # nothing was written for the bad one
    assert not (out / "short").exists()
    assert page.count("data:image/png;base64,") == 2  # self-contained
    assert not [p.name for p in out.iterdir() if p.name.startswith(".slapsig-tmp")]  # no temporary left
    manifest = json.loads((out / ".slapsig-manifest.json").read_text())  # slapsig.output's protocol
    assert set(manifest["files"]) == set(on_cluster.files)
    meta = json.loads((out / "batch.json").read_text())
    assert meta["counts"] == {"ok": 3, "skipped": 0, "error": 1}


def test_task_results_are_small(batches):
    """What a worker hands back is a row of scalars and a short list of event clusters, not samples."""
    on_cluster, _, _ = batches
    rec = json.loads((on_cluster.out / "run_a" / RECORD).read_text())
    assert all(isinstance(v, (str, int, float)) or v is None for v in rec["row"].values())
    assert len(pickle.dumps({"row": rec["row"], "clusters": rec["clusters"]})) < 10_000


def test_record_judges_inputs_settings_and_files(tmp_path):
    folder = tmp_path / "rec"
    folder.mkdir()
    inp = tmp_path / "x.tdms"
    inp.write_bytes(b"abc")
    (folder / "report.html").write_text("<html></html>")
    import hashlib

    sha = hashlib.sha256(b"abc").hexdigest()
    settings = {"task": "validate", "band_hz": [450.0, 3500.0]}
    write_record(folder, str(inp), settings, [{"file": str(inp), "sha256": sha}], {"status": "ok"}, [])
    assert current_record(folder, str(inp), settings) is not None
    assert current_record(folder, str(inp), {**settings, "band_hz": [500.0, 3000.0]}) is None
    assert current_record(folder, str(tmp_path / "other.tdms"), settings) is None
    (folder / "report.html").write_text("<html>changed size</html>")
    assert current_record(folder, str(inp), settings) is None
    (folder / "report.html").write_text("<html></html>")
    assert current_record(folder, str(inp), settings) is not None
    inp.write_bytes(b"abd")  # same size, other content
    assert current_record(folder, str(inp), settings) is None


def test_expand_inputs_and_folder_names(tmp_path):
    for rel in ("a/run1.tdms", "a/run1.csv", "b/run1.tdms", "a/run1.tdms_index", "a/notes.toml"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("x")
    found = expand_inputs([str(tmp_path / "**" / "run1*"), str(tmp_path / "a" / "run1.tdms")])
    assert [label for label, _ in found] == [
        str(tmp_path / "a" / "run1.csv"),
        str(tmp_path / "a" / "run1.tdms"),
        str(tmp_path / "b" / "run1.tdms"),
    ]  # readable extensions only, each once, sorted
    assert folder_names([p for _, p in found]) == ["a__run1_csv", "a__run1_tdms", "b__run1"]
    with pytest.raises(SlapsigError, match="matches no recording"):
        expand_inputs([str(tmp_path / "*.wav")])
    with pytest.raises(SlapsigError, match="no such file"):
        expand_inputs([str(tmp_path / "missing.tdms")])


def test_cli(cluster, inputs, tmp_path, capsys):
    out = tmp_path / "cli"
    # a quoted glob, expanded by slapsig; the one recording it matches fails: exit 1, its error on stderr
    code = main(
        ["batch", str(inputs / "sh*.tdms"), "--channels", str(inputs / "map.toml"), "--scheduler", cluster]
        + ["--out", str(out)]
    )
    cap = capsys.readouterr()
    assert code == 1
    assert "1 recordings: 0 validated, 0 up to date, 1 failed" in cap.out
    assert cap.err.count("error: ") == 1 and "short.tdms" in cap.err
    assert (out / "batch.csv").is_file() and (out / "index.html").is_file()

    assert main(["batch", str(inputs / "*.nothing"), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and "matches no recording" in err
    assert main(["batch", str(inputs / "*.tdms"), "--scheduler", cluster, "--workers", "2"]) == 2
    assert "applies to the local cluster only" in capsys.readouterr().err
    assert main(["batch", str(inputs / "*.tdms"), "--channels", str(inputs / "missing.toml")]) == 2
    assert "missing.toml" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:  # argparse's own refusal
        main(["batch", str(inputs / "*.tdms"), "--mode", "fast"])
    assert info.value.code == 2 and "invalid choice: 'fast'" in capsys.readouterr().err
    assert not (Path.cwd() / "batch").exists() or (Path.cwd() / "batch" / "batch.json").exists()


def test_cli_transient_predicts_sound(inputs, tmp_path, capsys):
    """The default mode (transient) predicts the SPL at the microphones: the row holds the validation's."""
    out = tmp_path / "tr"
    code = main(
        ["batch", str(inputs / "run_a.tdms"), "--channels", str(inputs / "map.toml"), "--workers", "0"]
        + ["--out", str(out)]
    )
    assert code == 0, capsys.readouterr().err
    t = pd.read_csv(out / "batch.csv", keep_default_na=False, na_values=[""])
    s = json.loads((out / "run_a" / "summary.json").read_text())
    assert s["settings"]["mode"] == "transient"
    for side in ("TS", "ATS"):
        (mic,) = [m for m in s["sound"].values() if m["side"] == side]
        assert t.loc[0, f"spl_predicted_{side.lower()}_db"] == pytest.approx(mic["predicted_spl_db"], abs=1e-7)
        assert t.loc[0, f"spl_{side.lower()}_db"] == pytest.approx(mic["measured_spl_db"], abs=1e-7)


def test_users_files_are_never_replaced(cluster, inputs, tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("mine")
    with pytest.raises(SlapsigError, match="was not written by slapsig"):
        run_batch([str(inputs / "run_a.tdms")], channels=inputs / "map.toml", workers=0, out=mine)
    assert os.listdir(mine) == ["notes.txt"]
    with pytest.raises(SlapsigError, match="inside --out"):
        run_batch([str(inputs / "run_a.tdms")], channels=inputs / "map.toml", workers=0, out=inputs)
    # a recording's folder holding a file of the user's: that recording fails, the file stays
    out = tmp_path / "out"
    run_batch([str(inputs / "short.tdms")], workers=0, out=out)  # makes out a batch folder
    (out / "run_a").mkdir()
    (out / "run_a" / "mine.txt").write_text("mine")
    kw = dict(channels=inputs / "map.toml", scheduler=cluster, out=out, settings=QS)
    res = run_batch([str(inputs / "run_a.tdms")], **kw)
    assert list(res.table["status"]) == ["error"]
    assert "was not written by slapsig" in res.table.loc[0, "error"] and "mine.txt" in res.table.loc[0, "error"]
    assert os.listdir(out / "run_a") == ["mine.txt"]
    # with overwrite slapsig adds its files and leaves the user's
    res = run_batch([str(inputs / "run_a.tdms")], overwrite=True, **kw)
    assert list(res.table["status"]) == ["ok"]
    assert (out / "run_a" / "mine.txt").read_text() == "mine"
    assert (out / "run_a" / "index.html").is_file()


def test_progress_across_the_batch(inputs, tmp_path, capsys):
    """One bar over the recordings (slapsig.progress), shown when progress bars are on, none when off."""
    from slapsig import progress

    progress.set_enabled(True)
    try:
        run_batch([str(inputs / "short.tdms")], workers=0, out=tmp_path / "on")
    finally:
        progress.set_enabled(None)
    err = capsys.readouterr().err
    assert "batch:" in err and "/1 " in err  # tqdm, erased when done (leave=False)
    run_batch([str(inputs / "short.tdms")], workers=0, out=tmp_path / "off")  # SLAPSIG_PROGRESS=0 (conftest)
    assert "batch" not in capsys.readouterr().err


def test_rerun_recomputes_only_the_changed_input(batches, cluster):
    """Last in the module: it changes the batch's inputs and outputs."""
    first = batches[0]
    out, d = first.out, Path(batches[2])
    cmap = d / "map.toml"
    stamp = {n: (out / n / "index.html").stat().st_mtime_ns for n in ("run_a", "run_b", "run_c")}

    write_slice(d / "run_b.tdms", *RECORDINGS["run_b"][:3], 0.9, 30.0)  # new content: pressure x0.9, not x0.8
    second = run_batch([str(d / "*.tdms")], channels=cmap, scheduler=cluster, out=out, settings=QS)
    assert list(second.table["status"]) == ["skipped", "ok", "skipped", "error"]  # a failed one is tried again
    for n in ("run_a", "run_c"):
        assert (out / n / "index.html").stat().st_mtime_ns == stamp[n]
    assert (out / "run_b" / "index.html").stat().st_mtime_ns != stamp["run_b"]
    s = json.loads((out / "run_b" / "summary.json").read_text())
    assert s["inputs"]["sha256"] == second.table.loc[1, "sha256"] != first.table.loc[1, "sha256"]
    ratio = second.table.loc[1, "imep_net_pa"] / first.table.loc[1, "imep_net_pa"]
    assert ratio == pytest.approx(0.9 / 0.8, rel=0.03)
    # a skipped recording keeps its row, apart from the status
    cols = [c for c in BATCH_COLUMNS if c != "status"]
    pd.testing.assert_series_equal(second.table.loc[0, cols], first.table.loc[0, cols])
    pd.testing.assert_series_equal(second.table.loc[2, cols], first.table.loc[2, cols])

    third = run_batch([str(d / "run_a.tdms")], channels=cmap, scheduler=cluster, out=out, force=True, settings=QS)
    assert list(third.table["status"]) == ["ok"]
    assert (out / "run_a" / "index.html").stat().st_mtime_ns != stamp["run_a"]
    # another setting is another result: every recording is recomputed
    fourth = run_batch([str(d / "run_c.tdms")], channels=cmap, scheduler=cluster, out=out, settings=QS)
    assert list(fourth.table["status"]) == ["skipped"]
    tight = ValidateSettings(mode="quasi-static", tolerance_deg=1.0)
    fifth = run_batch([str(d / "run_c.tdms")], channels=cmap, scheduler=cluster, out=out, settings=tight)
    assert list(fifth.table["status"]) == ["ok"]
    assert json.loads((out / "run_c" / "summary.json").read_text())["settings"]["tolerance_deg"] == 1.0
