"""`slapsig mobility`: outputs on simulated and real tests, FRF files, and bad input."""

import csv
import json
import re
import warnings

import numpy as np
import pytest
from conftest import real_file
from nptdms import ChannelObject, TdmsWriter
from test_mobility_models import TRUTH

from slapsig.cli import main
from slapsig.errors import ImpactTestWarning
from slapsig.mobility import MODELS, Frequency, MobilityFitWarning
from slapsig.mobility.synthetic import simulate_hammer_test

FS = 25600.0
MAP = """
[channels.hammer]
source = "test/force"
role = "force"
unit = "N"
[channels.acc]
source = "test/acc"
role = "acceleration"
unit = "m/s^2"
[channels.acc_short]
source = "test/acc_short"
role = "acceleration"
unit = "m/s^2"
[channels.acc_fast]
source = "test/acc_fast"
role = "acceleration"
unit = "m/s^2"
[channels.mic]
source = "test/mic"
role = "sound_pressure"
unit = "Pa"
[channels.noise_force]
source = "test/noise_force"
role = "force"
unit = "N"
"""


@pytest.fixture(scope="module")
def hammer_file(tmp_path_factory):
    """A TDMS impact test of the grounded SDOF: 8 clean hits, one double hit
    (hit 4) and one that overloads the force channel (hit 7)."""
    d = tmp_path_factory.mktemp("hammer")
    rng = np.random.default_rng(0)
    times = 0.02 + 0.4 * np.arange(10)
    peaks = np.full(10, 100.0)
    peaks[6] = 160.0
    n = int(4.05 * FS)
    f, x = simulate_hammer_test(
        "sdof",
        TRUTH["sdof"],
        fs=FS,
        n=n,
        hit_times_s=np.append(times, times[3] + 0.003),
        peaks_n=np.append(peaks, 50.0),
        response="acceleration",
    )
    f = np.clip(f + 0.2 * rng.standard_normal(n), None, 130.0)  # the force channel's range is 130 N
    x = x + 0.005 * np.max(np.abs(x)) * rng.standard_normal(n)
    props = {"unit_string": "N", "wf_increment": 1 / FS}
    with TdmsWriter(d / "hammer.tdms") as w:
        w.write_segment(
            [
                ChannelObject("test", "force", f, properties=props),
                ChannelObject("test", "acc", x, properties={**props, "unit_string": "m/s^2"}),
                ChannelObject("test", "acc_short", x[:-1000], properties={**props, "unit_string": "m/s^2"}),
                ChannelObject(
                    "test", "acc_fast", np.repeat(x, 2), properties={"unit_string": "m/s^2", "wf_increment": 0.5 / FS}
                ),
                ChannelObject("test", "mic", x, properties={**props, "unit_string": "Pa"}),
                ChannelObject("test", "noise_force", 0.2 * rng.standard_normal(n), properties=props),
            ]
        )
    (d / "map.toml").write_text(MAP)
    return d


def _run(args, capsys):
    rc = main(["mobility", *map(str, args)])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_cli_fits_a_hammer_recording(hammer_file, tmp_path, capsys):
    out = tmp_path / "out"
    rc, stdout, err = _run(
        [
            hammer_file / "hammer.tdms",
            "--channels",
            hammer_file / "map.toml",
            "--force",
            "hammer",
            "--response",
            "acc",
            "--model",
            "sdof",
            "--band",
            20,
            2000,
            "--bootstrap",
            20,
            "--out",
            out,
            "-q",
        ],
        capsys,
    )
    assert rc == 0, err
    assert "rejected hit 4" in stdout and "rejected hit 7" in stdout
    js = json.loads((out / "mobility.json").read_text())
    assert js["model"] == "sdof"
    for k, v in TRUTH["sdof"].items():
        p = js["fit"]["parameters"][k]
        assert abs(p["value"] / v - 1) < 0.02, (k, p["value"], v)
        assert p["ci95"][0] < p["value"] < p["ci95"][1] and p["std"] > 0 and p["bootstrap_std"] > 0
    hits = js["hits"]
    assert len(hits["used"]) == 8
    reasons = {h["hit"]: h["reason"] for h in hits["rejected"]}
    assert reasons[4].startswith("double hit") and reasons[7].startswith("force overload")
    assert js["fit"]["fit_quality"]["n_points"] > 100 and js["fit"]["weighting"] == "coherence"
    assert "asymptote_method" in js
    # ready for `slapsig simulate --mode lumped --set lumped.block_mass=...`
    assert js["lumped_overrides"]["block"] == {
        f"lumped.block_{q}": js["fit"]["parameters"][k]["value"]
        for q, k in (("mass", "m"), ("stiffness", "k"), ("damping", "c"))
    }
    with open(out / "frf.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert {"freq_hz", "accelerance_re", "mobility_abs", "coherence", "random_error", "fit_mobility_re"} <= set(rows[0])
    fr = np.array([float(r["freq_hz"]) for r in rows])
    mob = np.array([float(r["mobility_abs"]) for r in rows])
    err = np.array([float(r["random_error"]) for r in rows])
    sel = (fr > 50) & (fr < 1000)
    true = np.abs(MODELS["sdof"].mobility(Frequency.from_hz(fr[sel]), TRUTH["sdof"]))
    # the measured |Y| scatters about the truth by the random error listed beside it
    ratio = np.abs(mob[sel] / true - 1) / err[sel]
    assert 0.4 < np.median(ratio) < 1.5, np.median(ratio)
    with open(out / "hits.csv", newline="") as fh:
        assert len(list(csv.DictReader(fh))) == 10
    for fig in ("frf.png", "coherence.png", "residuals.png", "time_records.png"):
        assert (out / fig).stat().st_size > 10000


def test_cli_chooses_the_model(hammer_file, tmp_path, capsys):
    out = tmp_path / "auto"
    rc, _, err = _run(
        [
            hammer_file / "hammer.tdms",
            "--channels",
            hammer_file / "map.toml",
            "--force",
            "hammer",
            "--response",
            "acc",
            "--band",
            20,
            2000,
            "--bootstrap",
            0,
            "--out",
            out,
            "-q",
        ],
        capsys,
    )
    assert rc == 0, err
    js = json.loads((out / "mobility.json").read_text())
    assert js["model_selection"]["chosen"] == "sdof" == js["model"]
    names = {r["model"] for r in js["model_selection"]["models"]}
    assert names == set(MODELS)


@pytest.mark.parametrize(
    "args,match",
    [
        (["--force", "hammer", "--response", "acc_short"], "differ in length"),
        (["--force", "hammer", "--response", "acc_fast"], "differ in sample rate"),
        (["--force", "hammer", "--response", "mic"], "not a motion"),
        (["--force", "acc", "--response", "acc"], "must have role 'force'"),
        (["--force", "hammer", "--response", "noise_force"], "response channel 'noise_force' has role 'force'"),
        (["--force", "noise_force", "--response", "acc"], "no hits found"),
        (["--force", "hammer", "--response", "acc", "--band", "20", "20000"], "beyond the data"),
        (["--force", "hammer", "--response", "acc", "--band", "20000", "30000"], "outside the data"),
        (["--force", "hammer", "--response", "nope"], "no channel 'nope'"),
        (["--response", "acc"], "need --force"),
        (["--force", "hammer", "--response", "acc", "--exp-decay", "fast"], "--exp-decay"),
    ],
)
def test_cli_bad_input_one_line_error_and_nothing_written(hammer_file, tmp_path, capsys, args, match):
    out = tmp_path / "bad"
    rc, _, err = _run(
        [hammer_file / "hammer.tdms", "--channels", hammer_file / "map.toml", *args, "--out", out, "-q"], capsys
    )
    assert rc == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and match in lines[0], err
    assert not out.exists()


def test_cli_keeps_old_output_when_a_run_fails(hammer_file, tmp_path, capsys):
    out = tmp_path / "kept"
    out.mkdir()
    (out / "old.txt").write_text("previous result")
    rc, _, _ = _run(
        [
            hammer_file / "hammer.tdms",
            "--channels",
            hammer_file / "map.toml",
            "--force",
            "hammer",
            "--response",
            "mic",
            "--out",
            out,
            "-q",
        ],
        capsys,
    )
    assert rc == 2 and (out / "old.txt").read_text() == "previous result"


def test_cli_text_frf_file(tmp_path, capsys):
    freq = np.arange(5.0, 2000.0, 1.0)
    y = MODELS["series"].mobility(Frequency.from_hz(freq), TRUTH["series"])
    path = tmp_path / "series_frf.csv"
    np.savetxt(path, np.column_stack([freq, y.real, y.imag]), delimiter=",", header="freq_hz,re,im")
    out = tmp_path / "o"
    rc, _, err = _run([path, "--kind", "mobility", "--model", "series", "--out", out, "-q"], capsys)
    assert rc == 0, err
    js = json.loads((out / "mobility.json").read_text())
    for k, v in TRUTH["series"].items():
        assert js["fit"]["parameters"][k]["value"] == pytest.approx(v, rel=1e-4)
    # the seeds' asymptote method beside it, labelled, with its bias: ~1/(2 zeta) = 10x at zeta = 0.05
    am = js["asymptote_method"]
    assert "biased" in am["method"]
    assert am["comparison"]["ratio_to_fit"]["M"] == pytest.approx(
        am["comparison"]["expected_bias_ratio"]["M"], rel=0.02
    )
    # a text FRF must say what it is
    rc, _, err = _run([path, "--model", "series", "--out", tmp_path / "o2"], capsys)
    assert rc == 2 and "--kind" in err


def test_cli_uff_frf_file(tmp_path, capsys):
    pyuff = pytest.importorskip("pyuff", reason="pyuff (extra 'uff') is not installed")
    freq = np.arange(0.0, 2001.0, 1.0)
    y = MODELS["sdof"].mobility(Frequency.from_hz(freq), TRUTH["sdof"])
    path = tmp_path / "frf.uff"
    pyuff.UFF(str(path))._write_set(
        {
            "type": 58,
            "binary": 0,
            "func_type": 4,
            "rsp_node": 1,
            "rsp_dir": 1,
            "ref_node": 1,
            "ref_dir": 1,
            "data": y,
            "x": freq,
            "id1": "sdof mobility",
            "rsp_ent_name": "sim",
            "ref_ent_name": "sim",
            "abscissa_spacing": 1,
            "abscissa_spec_data_type": 18,
            "ordinate_spec_data_type": 11,
            "orddenom_spec_data_type": 13,
        },
        "add",
    )
    out = tmp_path / "u"
    rc, _, err = _run([path, "--model", "sdof", "--band", 10, 2000, "--out", out, "-q"], capsys)
    assert rc == 0, err
    js = json.loads((out / "mobility.json").read_text())
    assert js["frf"]["kind"] == "mobility"
    for k, v in TRUTH["sdof"].items():
        assert js["fit"]["parameters"][k]["value"] == pytest.approx(v, rel=1e-5)


def test_cli_real_pyfrf_hits(tmp_path, capsys):
    files = [real_file("pyfrf", f"measurements_{i}.npy") for i in range(1, 6)]
    out = tmp_path / "pyfrf"
    rc, stdout, err = _run(
        [
            *files,
            "--force",
            "force",
            "--response",
            "acceleration",
            "--model",
            "modes",
            "--band",
            700,
            3800,
            "--out",
            out,
            "-q",
        ],
        capsys,
    )
    assert rc == 0, err
    js = json.loads((out / "mobility.json").read_text())
    assert len(js["hits"]["used"]) == 5 and not js["hits"]["rejected"]
    fn = [m["freq_hz"] for m in js["modes"] if m["fit"] is not None]
    for f0 in (900, 2640, 3670):
        assert min(abs(np.array(fn) / f0 - 1)) < 0.005
    assert (out / "modes.csv").exists() and (out / "modes.png").exists()


def test_cli_real_uff_text_needs_frequency_step(tmp_path, capsys):
    path = real_file("uff", "meas_point_1.txt")
    rc, _, err = _run([path, "--kind", "accelerance", "--model", "modes", "--out", tmp_path / "m"], capsys)
    assert rc == 2 and "--df-hz" in err
    rc, _, err = _run(
        [
            path,
            "--kind",
            "accelerance",
            "--df-hz",
            1,
            "--model",
            "modes",
            "--band",
            10,
            1000,
            "--out",
            tmp_path / "m",
            "-q",
        ],
        capsys,
    )
    assert rc == 0, err
    with open(tmp_path / "m" / "modes.csv", newline="") as fh:
        peaks = [float(r["peak_hz"]) for r in csv.DictReader(fh)]
    for q in (52, 142, 279, 460, 687, 959):
        assert min(abs(np.array(peaks) - q)) <= 1


def test_cli_shaker_segments(tmp_path, capsys):
    from slapsig.mobility.synthetic import simulate_response

    rng = np.random.default_rng(4)
    n = 2**19
    f = 20.0 * rng.standard_normal(n)
    x = simulate_response("sdof", TRUTH["sdof"], f, FS, response="acceleration")
    x = x + 0.01 * np.std(x) * rng.standard_normal(n)
    props = {"unit_string": "N", "wf_increment": 1 / FS}
    with TdmsWriter(tmp_path / "shaker.tdms") as w:
        w.write_segment(
            [
                ChannelObject("test", "force", f, properties=props),
                ChannelObject("test", "acc", x, properties={**props, "unit_string": "m/s^2"}),
            ]
        )
    (tmp_path / "map.toml").write_text(MAP.split("[channels.acc_short]")[0])
    out = tmp_path / "s"
    rc, _, err = _run(
        [
            tmp_path / "shaker.tdms",
            "--channels",
            tmp_path / "map.toml",
            "--force",
            "hammer",
            "--response",
            "acc",
            "--method",
            "segments",
            "--nperseg",
            32768,
            "--model",
            "sdof",
            "--band",
            40,
            1000,
            "--out",
            out,
            "-q",
        ],
        capsys,
    )
    assert rc == 0, err
    js = json.loads((out / "mobility.json").read_text())
    assert js["hits"] is None and js["frf"]["n_averages"] == 31
    for k, v in TRUTH["sdof"].items():
        assert js["fit"]["parameters"][k]["value"] == pytest.approx(v, rel=0.02)
    assert not (out / "time_records.png").exists() and (out / "frf.png").exists()


def test_cli_csv_free_mass_in_one_record(tmp_path, capsys):
    """Hits on the seeds' free mass in one CSV record: by default the later
    records do not start at rest, which is reported (stderr, mobility.json);
    --response-offset pretrigger corrects it and recovers M, K, C."""
    rng = np.random.default_rng(7)
    times = 0.02 + 0.5 * np.arange(6) + rng.uniform(0, 0.02, 6)
    f, v = simulate_hammer_test(
        "series",
        TRUTH["series"],
        fs=FS,
        n=int(3.1 * FS),
        hit_times_s=times,
        peaks_n=100 * (1 + 0.2 * rng.standard_normal(6)),
        response="velocity",
    )
    f = f + 0.2 * rng.standard_normal(f.size)
    v = v + 0.01 * np.max(np.abs(v)) * rng.standard_normal(v.size)
    path = tmp_path / "free.csv"
    np.savetxt(
        path,
        np.column_stack([np.arange(f.size) / FS, f, v]),
        delimiter=",",
        header="time_s,force_N,vel_m_s",
        comments="",
    )
    (tmp_path / "map.toml").write_text(
        '[recording]\ntime = "time_s"\n[channels.hammer]\nsource = "force_N"\n'
        'role = "force"\nunit = "N"\n[channels.vel]\nsource = "vel_m_s"\n'
        'role = "velocity"\nunit = "m/s"\n'
    )
    common = [
        path,
        "--channels",
        tmp_path / "map.toml",
        "--force",
        "hammer",
        "--response",
        "vel",
        "--model",
        "series",
        "--band",
        30,
        2000,
        "--bootstrap",
        0,
    ]
    with (
        pytest.warns(MobilityFitWarning, match="lack of fit"),
        pytest.warns(ImpactTestWarning, match=r"not at rest before hit\(s\) 2, 3, 4, 5, 6 "),
    ):
        rc, _, err = _run([*common, "--out", tmp_path / "raw"], capsys)
    assert rc == 0, err
    js = json.loads((tmp_path / "raw" / "mobility.json").read_text())
    assert js["hits"]["notes"] and any("lack of fit" in w for w in js["fit"]["warnings"])
    with warnings.catch_warnings():
        warnings.simplefilter("error", ImpactTestWarning)
        rc, _, err = _run([*common, "--response-offset", "pretrigger", "--out", tmp_path / "pre"], capsys)
    assert rc == 0, err
    js = json.loads((tmp_path / "pre" / "mobility.json").read_text())
    assert js["frf"]["kind"] == "mobility" and not js["hits"]["notes"] and not js["fit"]["warnings"]
    for k, v in TRUTH["series"].items():
        assert js["fit"]["parameters"][k]["value"] == pytest.approx(v, rel=0.02), k


def test_time_record_figure_keeps_every_peak():
    """Long records are drawn as a min/max envelope: the spike of a 0.3 ms hit in
    a 2-million-sample record survives, which every-n-th-sample decimation loses."""
    from slapsig.report.figures import MAX_POINTS as _MAX_POINTS
    from slapsig.report.figures import envelope as _envelope

    rng = np.random.default_rng(0)
    x = rng.standard_normal(2_000_003)
    x[1_234_567] = 80.0
    x[777] = -60.0
    x[-1] = 70.0  # in the last, incomplete block
    t = np.arange(x.size) / FS
    te, xe = _envelope(t, x)
    assert xe.size <= _MAX_POINTS + 400 and np.all(np.diff(te) > 0)
    assert xe.max() == 80.0 and xe.min() == -60.0 and xe[-1] == 70.0
    assert te[np.argmax(xe)] == t[1_234_567]
    assert x[:: x.size // _MAX_POINTS].max() < 80.0  # what plain decimation would have drawn


def _three_modes_text(path):
    """A text FRF (freq_hz, re, im) of three well separated modes: none of the lumped models describes it."""
    from slapsig.mobility.models import ModalSDOF

    f = np.arange(20.0, 2000.0, 2.0)
    s = 2j * np.pi * f
    y = sum(
        ModalSDOF().evaluate(s, np.array([m, m * (2 * np.pi * fn) ** 2, 2 * 0.02 * m * 2 * np.pi * fn, 0.0, 0.0]))
        for m, fn in ((1.0, 150.0), (0.5, 600.0), (0.3, 1400.0))
    )
    with open(path, "w") as fh:
        fh.write("freq_hz,re,im\n")
        for a, b in zip(f, y, strict=True):
            fh.write(f"{a:.6g},{b.real:.10g},{b.imag:.10g}\n")
    return path


def test_cli_auto_picks_no_model_when_none_fits(tmp_path, capsys):
    path = _three_modes_text(tmp_path / "three.csv")
    out = tmp_path / "auto"
    rc, stdout, err = _run([path, "--kind", "mobility", "--model", "auto", "--out", out, "-q"], capsys)
    assert rc == 2 and not out.exists()
    (line,) = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert "no model describes this FRF in 20-1998 Hz" in line and "--model modes" in line
    misfits = re.findall(r"([\w-]+) (\d+) % rms", line)
    assert len(misfits) >= 3 and all(int(pct) > 100 for _, pct in misfits)
    unfitted = re.search(r"not fitted: ([\w, -]+)\)", line)
    named = {m for m, _ in misfits} | set(unfitted.group(1).split(", ") if unfitted else ())
    assert named == set(MODELS)  # every model: its misfit, or that it could not be fitted
    # named explicitly, the model is fitted and reported, its misfit first
    rc, stdout, err = _run([path, "--kind", "mobility", "--model", "sdof", "--out", out, "-q"], capsys)
    assert rc == 0, err
    first = stdout.splitlines()[0]
    assert first.startswith("model sdof in 20-1998 Hz: DOES NOT FIT, misses the FRF by ") and "% rms" in first
    assert json.loads((out / "mobility.json").read_text())["lack_of_fit"] is True
    # the modes one by one do describe it
    rc, stdout, err = _run([path, "--kind", "mobility", "--model", "modes", "--out", tmp_path / "m", "-q"], capsys)
    assert rc == 0, err
    fn = [m["freq_hz"] for m in json.loads((tmp_path / "m" / "mobility.json").read_text())["modes"]]
    np.testing.assert_allclose(fn, [150.0, 600.0, 1400.0], rtol=1e-3)


def test_cli_modes_bootstrap_over_hits(hammer_file, tmp_path, capsys):
    out = tmp_path / "modes"
    args = [hammer_file / "hammer.tdms", "--channels", hammer_file / "map.toml", "--force", "hammer"]
    args += ["--response", "acc", "--model", "modes", "--band", 20, 2000, "--bootstrap", 30, "--out", out, "-q"]
    rc, stdout, err = _run(args, capsys)
    assert rc == 0, err
    js = json.loads((out / "mobility.json").read_text())
    assert js["bootstrap_resamples"] == 30
    fitted = [m for m in js["modes"] if m["fit"] is not None]
    assert fitted
    for m in fitted:
        assert m["fit"]["bootstrap"]["n_resamples"] + m["fit"]["bootstrap"]["n_failed"] == 30
        assert m["fit"]["bootstrap"]["n_hits"] == 8  # the clean hits
        assert np.isfinite(m["fit"]["parameters"]["k"]["bootstrap_std"])
        assert 0 < m["damping_ratio_bootstrap_std"] < m["damping_ratio"]
    assert "bootstrap +-" in stdout


def test_cli_prints_simulate_commands_that_run(hammer_file, tmp_path, capsys):
    import shlex

    out = tmp_path / "sdof"
    args = [hammer_file / "hammer.tdms", "--channels", hammer_file / "map.toml", "--force", "hammer"]
    args += ["--response", "acc", "--model", "sdof", "--band", 20, 2000, "--bootstrap", 0, "--out", out, "-q"]
    rc, stdout, err = _run(args, capsys)
    assert rc == 0, err
    lines = stdout.splitlines()
    cmd = lines[lines.index("the lumped model with this structure as the engine's block:") + 1].strip()
    assert "PART" not in stdout and cmd.startswith("slapsig simulate --engine honda-crf450r --rpm 3500 --mode lumped")
    fit = json.loads((out / "mobility.json").read_text())["fit"]["parameters"]
    words = shlex.split(cmd)
    sets = dict(words[i + 1].split("=") for i, w in enumerate(words) if w == "--set")
    assert set(sets) == {"lumped.block_mass", "lumped.block_stiffness", "lumped.block_damping"}
    assert float(sets["lumped.block_mass"]) == pytest.approx(fit["m"]["value"], rel=1e-5)
    assert float(sets["lumped.block_stiffness"]) == pytest.approx(fit["k"]["value"], rel=1e-5)
    # pasted as printed (plus a short run and an output folder), it runs
    sim = tmp_path / "sim"
    assert main([*words[1:], "--cycles", "1", "--set", "step_deg=1", "--out", str(sim), "--no-progress"]) == 0
    summary = json.loads((sim / "summary.json").read_text())
    assert summary["overrides"] == {k: v for k, v in sets.items()}
    capsys.readouterr()


def test_cli_refuses_complex_hit_arrays(tmp_path, capsys):
    t = np.arange(2048) / FS
    f = np.zeros(t.size)
    f[100:106] = 50.0
    x = np.sin(2 * np.pi * 900 * t) * (t > 100 / FS)
    bad = tmp_path / "complex.npy"
    np.save(bad, np.array([t, f, x + 0.3j * x]))
    rc, _, err = _run([bad, "--force", "force", "--response", "acceleration", "--out", tmp_path / "o"], capsys)
    assert rc == 2 and not (tmp_path / "o").exists()
    (line,) = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert "complex values" in line and "row 2" in line and "imaginary" in line and "freq_hz, re, im" in line
    from slapsig.mobility.io import load_hit_array

    real_stored = tmp_path / "real_in_complex.npy"
    np.save(real_stored, np.array([t, f, x], dtype=np.complex128))
    rec = load_hit_array(real_stored)  # complex storage of real samples: nothing to lose
    np.testing.assert_array_equal(rec["acceleration"].data, x)
