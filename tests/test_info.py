"""`slapsig info` on the demo, on the real files and on bad input."""

import json

import numpy as np
import pandas as pd
import pytest
from synth_engine import Motion, encoder_signal, index_signal

from slapsig import datasets
from slapsig.cli import main
from slapsig.commands.info import CHANNEL_KEYS, CRANK_KEYS, JSON_KEYS, PRESSURE_KEYS, summarise
from slapsig.errors import SlapsigError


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
    # IMEP independently: pressure resampled on the TRUE angle, integrated by model.cylinder_pressure
    from model.cylinder_pressure import imep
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


#: What `slapsig info --json` must report for each readable real file (from ../shared/real/README.md
#: and the files' own properties): channels, their rates in Hz, duration in s, roles and units.
REAL_SUMMARIES = {
    # MDF rasters of 1, 10 and 100 ms; $ActiveCalibrationPage holds two samples 12.41 s apart
    "ASAP2_Demo_V171.mf4": dict(n=33, rates={10.0, 100.0, 1000.0, 0.080549}, duration=12.4),
    "Digital_Input.tdms": dict(n=3, rates={2000.0, 40.0, 0.8}, duration=10.0, roles={"other"}),
    "good_tdms_1.tdms": dict(n=8, rates={30.0}, duration=600.0, roles={"acceleration"}, units={"m/s^2"}),
    "good_tdms_2.tdms": dict(n=21, rates={250.0, 1.0, 1 / 15}, duration=60.0),
    "raw1.tdms": dict(n=7, rates={50000.0}, duration=0.04, roles={"other"}, units={"Volts"}),
    "Sample_UFF58_ascii.uff": dict(n=1, rates={65536.0}, duration=1.21, roles={"sound_pressure"}, units={"Pa"}),
    "Sample_UFF58b_bin.uff": dict(n=1, rates={65536.0}, duration=1.21, roles={"sound_pressure"}, units={"Pa"}),
}
#: ... and the one-line error of the others.
REAL_ERRORS = {
    "faulty_tdms_01.tdms": "not a readable TDMS file",
    ".txt": "values are complex numbers",
}


@pytest.mark.real
def test_info_on_every_real_file(real_dir, capsys):
    files = sorted(p for p in real_dir.rglob("*") if p.is_file() and p.name != "README.md")
    seen = set()
    for f in files:
        code = main(["info", str(f), "--json"])
        out, err = capsys.readouterr()
        if f.name in REAL_SUMMARIES:
            assert code == 0 and err == "", (f, err)
            want, s = REAL_SUMMARIES[f.name], json.loads(out)
            seen.add(f.name)
            chans = s["channels"]
            assert len(chans) == want["n"], f
            assert {round(c["fs_hz"], 6) for c in chans} == {round(r, 6) for r in want["rates"]}, f
            # the longest channel spans the file (n / fs: one sample interval more than the time stamps)
            assert max(c["n_samples"] / c["fs_hz"] for c in chans if c["fs_hz"] >= 1.0) == pytest.approx(
                want["duration"], rel=2e-3
            ), f
            if "roles" in want:
                assert {c["role"] for c in chans} == want["roles"], f
            if "units" in want:
                assert {c["unit"] for c in chans} == want["units"], f
            assert all(c["min"] is None or c["min"] <= c["max"] for c in chans)
            # no encoder, pressure or nominal speed in any of them: no crank angle, and it says why
            assert s["crank_angle"]["method"] is None and s["crank_angle"]["n_cycles"] == 0
            assert "no encoder, no cylinder pressure and no nominal speed" in s["crank_angle"]["reason"]
            assert s["pressure"] is None
        elif code == 0:  # a file added to the folder since: at least a summary
            assert f.name not in REAL_ERRORS and f.suffix not in REAL_ERRORS and json.loads(out)["channels"], f
        else:
            assert code == 2 and out == "", f
            lines = err.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("error: ") and f.name in lines[0], (f, err)
            need = REAL_ERRORS.get(f.name) or REAL_ERRORS.get(f.suffix, "")
            assert need in lines[0], (f, err)
    assert seen == set(REAL_SUMMARIES)
    # the text form of one of them, read critically: rates, durations, roles and units as above
    assert main(["info", str(real_dir / "tdms" / "good_tdms_2.tdms")]) == 0
    text = capsys.readouterr().out
    assert "displacement max             other         -     °" in text
    assert "skipped: it holds 1 sample" in text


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
        tmp_path / "short.csv", index=False
    )
    (tmp_path / "short.toml").write_text(
        '[recording]\ntime = "time"\nspeed_rpm = 3500\n'
        '[channels.encoder]\nsource = "enc"\nrole = "encoder"\npulses_per_rev = 60\n'
        '[channels.index]\nsource = "idx"\nrole = "encoder_index"\n'
    )
    return tmp_path / "short.csv", tmp_path / "short.toml"


def test_info_recording_shorter_than_a_cycle(tmp_path, capsys):
    csv, toml = _short_csv(tmp_path, 0.02)  # a cycle is 34 ms at 3500 rpm
    before = csv.read_bytes()
    assert main(["info", str(csv), "--channels", str(toml), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["crank_angle"]["method"] is None and s["crank_angle"]["n_cycles"] == 0
    assert "shorter than one engine cycle" in s["crank_angle"]["reason"]
    assert main(["info", str(csv), "--channels", str(toml)]) == 0
    text = capsys.readouterr().out
    assert (
        "crank angle: none (encoder 'encoder' of " in text
        and "short.csv is 0.01971 s long, shorter than one engine cycle (0.03428 s at 3500 rpm)" in text
    )
    assert [c["role"] for c in s["channels"]] == ["encoder", "encoder_index"]
    assert csv.read_bytes() == before  # inputs untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["short.csv", "short.toml"]  # nothing written


def test_info_bad_map_is_one_error_line(tmp_path, capsys):
    csv, toml = _short_csv(tmp_path, 0.05)
    toml.write_text(
        '[channels.encoder]\nsource = "no_such_column"\nrole = "encoder"\npulses_per_rev = 60\n'
        '[recording]\ntime = "time"\n'
    )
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


# -- every bad input of the foundation issue through the command line ---------


def _small_tdms(path):
    from io_helpers import write_tdms

    v = np.sin(np.arange(4000) / 10.0) * 0.05
    return write_tdms(path, {"Block": {"Accel TS": (v, {"wf_increment": 1 / 51200, "unit_string": "V"})}}, segments=2)


def _map(path, body):
    path.write_text('[channels.acc]\nsource = "Block/Accel TS"\nrole = "acceleration"\n' + body)
    return path


def _bad_input(case, d):
    """(argv after 'info', the texts the one error line must hold) for each bad input."""
    ok = _small_tdms(d / "ok.tdms")
    honda = datasets.path("engines/honda-crf450r.toml").read_text()
    if case == "missing file":
        return [str(d / "nope.tdms")], ["nope.tdms does not exist", "check the path"]
    if case == "unknown type":
        (d / "x.xyz").write_text("1,2\n")
        return [str(d / "x.xyz")], ["x.xyz: unknown file type '.xyz'", "slapsig reads .csv", ".tdms"]
    if case == "empty file":
        (d / "empty.tdms").write_bytes(b"")
        return [str(d / "empty.tdms")], ["empty.tdms is empty (0 bytes)"]
    if case == "garbage tdms":
        (d / "garbage.tdms").write_bytes(b"garbage, not TDMS " * 40)
        return [str(d / "garbage.tdms")], ["garbage.tdms: not a readable TDMS file", "TDSm", "corrupt, truncated"]
    if case == "truncated tdms":
        (d / "cut.tdms").write_bytes(ok.read_bytes()[:-100])
        return [str(d / "cut.tdms")], ["cut.tdms: truncated TDMS file", "allow_truncated=True"]
    if case == "csv without numeric rows":
        (d / "n.csv").write_text("time,acc_ts\nx,y\nz,w\n")
        return [str(d / "n.csv")], ["n.csv: no numeric rows in column 'time'"]
    if case == "csv time not increasing":
        (d / "t.csv").write_text("time,acc_ts\n0,1\n0.002,2\n0.001,3\n0.003,4\n")
        return [str(d / "t.csv")], [
            "t.csv: time column 'time': time is not increasing at sample 3",
            "(0.002 s then 0.001 s)",
            "give the sample rate",
        ]
    if case == "map toml syntax":
        (d / "m.toml").write_text("[channels.acc\nsource = 1\n")
        return [str(ok), "--channels", str(d / "m.toml")], ["m.toml: TOML syntax error", "line 1"]
    if case == "map unknown source":
        m = d / "m.toml"
        m.write_text('[channels.acc]\nsource = "Block/No such"\nrole = "acceleration"\n')
        return [str(ok), "--channels", str(m)], [
            "m.toml: [channels.acc] source = 'Block/No such' is not a channel of",
            "ok.tdms",
            "available: 'Block/Accel TS'",
        ]
    if case == "map unknown unit":
        m = _map(d / "m.toml", 'sensitivity = 10\nsensitivity_unit = "mV/gee"\n')
        return [str(ok), "--channels", str(m)], ["m.toml: [channels.acc]", "unknown unit 'gee'", "accepted units"]
    if case == "map zero sensitivity":
        m = _map(d / "m.toml", 'sensitivity = 0\nsensitivity_unit = "mV/g"\n')
        return [str(ok), "--channels", str(m)], ["m.toml: [channels.acc] sensitivity = 0: must be positive"]
    if case == "map negative sensitivity":
        m = _map(d / "m.toml", 'sensitivity = -10.2\nsensitivity_unit = "mV/(m/s^2)"\n')
        return [str(ok), "--channels", str(m)], ["m.toml: [channels.acc] sensitivity = -10.2: must be positive"]
    if case == "map unknown key":
        m = _map(d / "m.toml", "sensitivty = 10\n")
        return [str(ok), "--channels", str(m)], [
            "m.toml: [channels.acc]: unknown key 'sensitivty'",
            "accepted: source, role, side, sensitivity",
        ]
    if case == "engine spec bad value":
        (d / "e.toml").write_text(honda.replace("clearance = { value = 50,", "clearance = { value = 0,", 1))
        return ["--engine", str(d / "e.toml")], ["e.toml: piston.clearance = 0.0 (SI) is invalid; expected > 0"]
    if case == "engine spec valve timing":
        (d / "e.toml").write_text(honda.replace("ivc = { value = 590,", "ivc = { value = 725,", 1))
        return ["--engine", str(d / "e.toml")], ["e.toml: valves.ivc = 725.0 (SI) is invalid; expected in [0, 720)"]
    if case == "engine spec syntax":
        (d / "e.toml").write_text(honda + "\n[broken\n")
        return ["--engine", str(d / "e.toml")], ["e.toml: TOML syntax error"]
    if case == "unknown engine in the map":
        m = _map(d / "m.toml", 'sensitivity = 10\nsensitivity_unit = "mV/(m/s^2)"\n')
        m.write_text('[recording]\nengine = "honda-crf451r"\n' + m.read_text())
        return [str(ok), "--channels", str(m), "--rpm", "3500"], [
            "m.toml: [recording] engine = 'honda-crf451r': unknown engine",
            "bundled: gupta-table-4-2",
        ]
    if case == "unknown engine":
        return ["--engine", "no-such-engine"], [
            "unknown engine 'no-such-engine'",
            "bundled: gupta-table-4-2",
            "honda-crf450r",
        ]
    raise AssertionError(case)


BAD_INPUTS = (
    "missing file",
    "unknown type",
    "empty file",
    "garbage tdms",
    "truncated tdms",
    "csv without numeric rows",
    "csv time not increasing",
    "map toml syntax",
    "map unknown source",
    "map unknown unit",
    "map zero sensitivity",
    "map negative sensitivity",
    "map unknown key",
    "engine spec bad value",
    "engine spec valve timing",
    "engine spec syntax",
    "unknown engine",
    "unknown engine in the map",
)


@pytest.mark.parametrize("case", BAD_INPUTS)
def test_info_bad_input_is_one_error_line_exit_2_nothing_written(tmp_path, capsys, case):
    argv, needles = _bad_input(case, tmp_path)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert main(["info", *argv]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.endswith("\n") and err.count("\n") == 1 and err.startswith("error: "), err
    assert "Traceback" not in err and "np." not in err
    for needle in needles:
        assert needle in err, (needle, err)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before  # nothing written, inputs unchanged
    with pytest.raises(SlapsigError):  # --debug shows the traceback instead: the exception propagates
        main(["info", *argv, "--debug"])


def test_info_flags_nan_and_clipped_samples(tmp_path, capsys):
    fs = 1000.0
    t = np.arange(2000) / fs
    acc = np.clip(3.0 * np.sin(2 * np.pi * 5 * t), -2.0, 2.0)  # clipped at +-2 m/s^2
    mic = 0.1 * np.sin(2 * np.pi * 7 * t)
    mic[[100, 101, 900]] = [np.nan, np.inf, np.nan]
    pd.DataFrame({"time [s]": t, "acc_ts [m/s^2]": acc, "mic_ts [Pa]": mic}).to_csv(tmp_path / "q.csv", index=False)
    assert main(["info", str(tmp_path / "q.csv"), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    a, m = s["channels"]
    assert (a["name"], a["role"], a["side"], a["unit"], a["fs_hz"]) == ("acc_ts", "acceleration", "TS", "m/s^2", fs)
    assert a["n_clipped"] == int(np.sum(np.abs(acc) == 2.0)) > 100 and a["n_nan"] == 0
    assert a["max"] == 2.0 and a["min"] == -2.0
    assert m["n_nan"] == 3 and m["n_clipped"] == 0 and m["max"] == pytest.approx(0.1, rel=1e-3)
    assert main(["info", str(tmp_path / "q.csv")]) == 0
    row = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("  mic_ts"))
    assert row.split()[8:10] == ["0", "3"]  # the clipped and NaN columns


def test_info_pressure_without_crank_angle_says_why(tmp_path, capsys):
    t = np.arange(0.0, 0.02, 1 / 51200.0)  # shorter than one cycle at 3500 rpm
    pd.DataFrame({"time": t, "p_cyl [bar]": 1.0 + 40.0 * np.exp(-(((t - 0.01) / 0.001) ** 2))}).to_csv(
        tmp_path / "p.csv", index=False
    )
    assert main(["info", str(tmp_path / "p.csv"), "--rpm", "3500"]) == 0
    out = capsys.readouterr().out
    assert "  p_cyl  cylinder_pressure" in out and "shorter than one engine cycle" in out
    assert "pressure:    not evaluated without a crank angle (see above)" in out


def test_info_reads_the_npy_impact_arrays_that_mobility_reads(tmp_path, capsys):
    fs = 25600.0
    t = np.arange(4096) / fs
    force = 80.0 * np.exp(-0.5 * ((t - 0.01) / 1e-4) ** 2)
    acc = np.sin(2 * np.pi * 900.0 * t) * np.exp(-30 * t)
    np.save(tmp_path / "hit.npy", np.vstack([t, force, acc]))
    assert main(["info", str(tmp_path / "hit.npy"), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["format"] == "npy"
    got = [(c["name"], c["role"], c["unit"], c["fs_hz"], c["n_samples"]) for c in s["channels"]]
    assert got == [("force", "force", "N", fs, 4096), ("acceleration", "acceleration", "m/s^2", fs, 4096)]
    assert s["channels"][0]["max"] == pytest.approx(80.0, rel=1e-6)
    assert s["channels"][0]["n_clipped"] == 0  # exactly zero between hits is not clipping
    assert s["crank_angle"]["method"] is None and "no cylinder pressure" in s["crank_angle"]["reason"]


def test_info_reads_the_real_pyfrf_measurements():
    from conftest import real_file

    s = summarise(str(real_file("pyfrf", "measurements_1.npy")))
    c = {ch["name"]: ch for ch in s["channels"]}
    assert c["force"]["fs_hz"] == pytest.approx(25600.0) and c["force"]["n_samples"] == 25600
    assert 65.0 <= c["force"]["max"] <= 90.0  # the README says 69-89 N peaks (68.6 N here)


def test_truncated_file_hint_names_the_cli_option(tmp_path, capsys):
    from io_helpers import write_tdms

    path = write_tdms(tmp_path / "r.tdms", {"G": {"a": (np.arange(1000.0), {"wf_increment": 1e-3})}})
    cut = tmp_path / "cut.tdms"
    cut.write_bytes(path.read_bytes()[:-7])
    assert main(["info", str(cut)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "truncated TDMS file" in err[0] and "--allow-truncated" in err[0]
    assert main(["info", str(cut), "--allow-truncated", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["channels"][0]["n_samples"] < 1000
    assert any("truncated TDMS file, reading what is there" in w for w in s["warnings"])
