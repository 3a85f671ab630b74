"""`slapsig info` on the demo, on the real files and on bad input."""

import json

import numpy as np
import pandas as pd
import pytest
from synth_engine import Motion, encoder_signal, index_signal

from slapsig import datasets
from slapsig.cli import main
from slapsig.commands.info import CHANNEL_KEYS, CRANK_KEYS, JSON_KEYS, PRESSURE_KEYS


@pytest.fixture(scope="module")
def demo_truth():
    from nptdms import TdmsFile

    import slapsig

    d = datasets.path("demo")
    truth = TdmsFile.read(d / "demo.tdms")["Truth"]["crank_angle_deg"][:]
    rec = slapsig.read(d / "demo.tdms", d / "demo_channels.toml")
    return rec, truth


def _demo_json(capsys):
    assert main(["info", "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_info_demo_json_keys_and_values(capsys, demo_truth):
    s = _demo_json(capsys)
    assert tuple(s) == JSON_KEYS
    assert all(tuple(c) == CHANNEL_KEYS for c in s["channels"])
    assert tuple(s["crank_angle"]) == CRANK_KEYS and tuple(s["pressure"]) == PRESSURE_KEYS
    rec, truth = demo_truth
    assert [c["name"] for c in s["channels"]] == rec.names
    p = rec["pressure"].data
    pc = next(c for c in s["channels"] if c["name"] == "pressure")
    assert (pc["min"], pc["max"]) == (p.min(), p.max()) and pc["n_nan"] == 0
    ca = s["crank_angle"]
    assert ca["method"] == "encoder" and ca["tdc_source"] == "given" and ca["tdc_offset_deg"] == 36.0
    # complete cycles and speed from the demo's ground-truth angle
    assert ca["n_cycles"] == int(np.floor(truth[-1] / 720.0)) - int(np.ceil(truth[0] / 720.0))
    t = rec["pressure"].times()
    assert ca["speed_rpm"] == pytest.approx((truth[-1] - truth[0]) / (t[-1] - t[0]) / 6.0, rel=2e-3)
    # IMEP independently: pressure resampled on the TRUE angle, integrated by model.pressure
    from model.pressure import imep
    from model.spec import load_engine

    grid = np.arange(0.0, 720.0, 0.5)
    ks = np.arange(int(np.ceil(truth[0] / 720.0)), int(np.floor(truth[-1] / 720.0)))
    rows = np.array([np.interp(720.0 * k + grid, truth, p) for k in ks])
    net = imep(grid, rows, load_engine("honda-crf450r").geometry)
    assert s["pressure"]["imep_net_pa"] == pytest.approx(net.mean(), rel=3e-3)
    assert s["pressure"]["imep_net_cov"] == pytest.approx(np.std(net, ddof=1) / net.mean(), rel=0.05)
    assert s["pressure"]["peak_pressure_max_pa"] == pytest.approx(p.max())


def test_info_demo_text(capsys):
    s = _demo_json(capsys)
    assert main(["info"]) == 0
    out = capsys.readouterr().out
    for name in ("acc_ts", "acc_ats", "mic_ts", "mic_ats", "pressure", "encoder", "index"):
        assert f"  {name} " in out
    assert f"cycles:      {s['crank_angle']['n_cycles']} complete" in out
    assert "36.00 deg after firing TDC (given)" in out
    assert f"net {s['pressure']['imep_net_pa'] / 1e5:.3f} bar" in out
    assert "SYNTHETIC" in s["description"] and "description: SYNTHETIC" in out  # the demo says what it is


def test_info_given_file_and_map_equals_default(capsys):
    d = datasets.path("demo")
    assert main(["info", str(d / "demo.tdms"), "--channels", str(d / "demo_channels.toml"), "--json"]) == 0
    given = json.loads(capsys.readouterr().out)
    assert given == _demo_json(capsys)


@pytest.mark.real
def test_info_on_every_real_file(real_dir, capsys):
    files = sorted(p for p in real_dir.rglob("*") if p.is_file() and p.name != "README.md")
    assert files
    summaries = 0
    for f in files:
        code = main(["info", str(f)])
        out, err = capsys.readouterr()
        if code == 0:
            summaries += 1
            assert out.startswith("file:") and "channels (" in out
            if "crank angle: none" in out:  # no encoder, pressure or speed: says why
                assert "no encoder, no cylinder pressure and no nominal speed" in out
        else:
            assert code == 2, f
            lines = err.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("error: ") and f.name in lines[0], (f, err)
            assert f.suffix.lower() not in (".uff", ".mf4") and f.name != "good_tdms_1.tdms"
    # the readable recordings (tdms except the corrupt one, both UFF58, the MDF4) give summaries
    assert summaries >= 7


def test_info_real_uff_pair_agree(real_dir, capsys):
    from conftest import real_file

    out = []
    for name in ("Sample_UFF58_ascii.uff", "Sample_UFF58b_bin.uff"):
        assert main(["info", str(real_file("uff", name)), "--json"]) == 0
        out.append(json.loads(capsys.readouterr().out))
    a, b = out
    assert a["channels"][0]["n_samples"] == b["channels"][0]["n_samples"]
    assert a["channels"][0]["max"] == pytest.approx(b["channels"][0]["max"], rel=1e-5)
    assert a["crank_angle"]["method"] is None and "no encoder" in a["crank_angle"]["reason"]


def test_info_missing_file_is_one_error_line(tmp_path, capsys):
    missing = tmp_path / "nope.tdms"
    assert main(["info", str(missing)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and "nope.tdms" in err and err.startswith("error: ")
    assert not missing.exists()


def _short_csv(tmp_path, duration_s):
    fs = 51200.0
    t = np.arange(0.0, duration_s, 1.0 / fs)
    m = Motion(rpm=3500.0)
    pd.DataFrame({"time": t, "enc": encoder_signal(m, t, 60), "idx": index_signal(m, t, 100.0)}).to_csv(
        tmp_path / "short.csv", index=False)
    (tmp_path / "short.toml").write_text(
        '[recording]\ntime = "time"\nspeed_rpm = 3500\n'
        '[channels.encoder]\nsource = "enc"\nrole = "encoder"\npulses_per_rev = 60\n'
        '[channels.index]\nsource = "idx"\nrole = "encoder_index"\n')
    return tmp_path / "short.csv", tmp_path / "short.toml"


def test_info_recording_shorter_than_a_cycle(tmp_path, capsys):
    csv, toml = _short_csv(tmp_path, 0.02)  # a cycle is 34 ms at 3500 rpm
    before = csv.read_bytes()
    assert main(["info", str(csv), "--channels", str(toml), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["crank_angle"]["method"] is None and s["crank_angle"]["n_cycles"] == 0
    assert "shorter than one engine cycle" in s["crank_angle"]["reason"]
    assert [c["role"] for c in s["channels"]] == ["encoder", "encoder_index"]
    assert csv.read_bytes() == before  # inputs untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["short.csv", "short.toml"]  # nothing written


def test_info_bad_map_is_one_error_line(tmp_path, capsys):
    csv, toml = _short_csv(tmp_path, 0.05)
    toml.write_text('[channels.encoder]\nsource = "no_such_column"\nrole = "encoder"\npulses_per_rev = 60\n'
                    '[recording]\ntime = "time"\n')
    assert main(["info", str(csv), "--channels", str(toml)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "no_such_column" in err



def test_info_figure_written_atomically(tmp_path, capsys):
    png = tmp_path / "demo.png"
    assert main(["info", "--figure", str(png)]) == 0
    capsys.readouterr()
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20000
    assert [p.name for p in tmp_path.iterdir()] == ["demo.png"]  # no temporary file left
    csv, toml = _short_csv(tmp_path, 0.02)  # no crank angle: no figure, one error line, nothing written
    assert main(["info", str(csv), "--channels", str(toml), "--figure", str(tmp_path / "short.png")]) == 2
    assert "no crank angle" in capsys.readouterr().err
    assert not (tmp_path / "short.png").exists()
