"""The bundled SYNTHETIC demo: regenerates identically from its model events,
today's transient model still predicts those events, it is labelled
synthetic and small, and its files agree with the generator's ground truth."""

import importlib.util
import sys

import numpy as np
import pandas as pd
import pytest

import slapsig
from slapsig.datasets import path as dataset_path
from slapsig.io import quality


def _load_generator():
    spec = importlib.util.spec_from_file_location("make_demo", dataset_path("demo") / "make_demo.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["make_demo"] = mod  # dataclasses look their module up while it executes
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def gen():
    return _load_generator()


@pytest.fixture(scope="module")
def demo(gen):
    return gen.generate()


@pytest.fixture(scope="module")
def rec():
    d = dataset_path("demo")
    return slapsig.read(d / "demo.tdms", d / "demo_channels.toml")


def test_regenerated_equals_bundled(gen, demo, tmp_path):
    from nptdms import TdmsFile

    paths = gen.write(tmp_path, demo)
    bundled = dataset_path("demo")
    new, old = TdmsFile.read(paths["tdms"]), TdmsFile.read(bundled / "demo.tdms")
    names = sorted(c.path for g in old.groups() for c in g.channels())
    assert names == sorted(c.path for g in new.groups() for c in g.channels())
    for g in old.groups():
        for c in g.channels():
            a, b = c[:], new[g.name][c.name][:]
            assert a.dtype == b.dtype == np.float32
            # float32 storage: allow a last-bit difference from another platform's libm
            np.testing.assert_allclose(b, a, rtol=1e-6, atol=1e-6 * max(1.0, np.abs(a).max()))
            assert dict(c.properties) == dict(new[g.name][c.name].properties)
    assert dict(old.properties) == dict(new.properties)
    for key in ("map", "model_events"):
        assert paths[key].read_text() == (bundled / gen.FILES[key]).read_text(), key
    ev_old = pd.read_csv(bundled / "demo_events.csv", comment="#")
    ev_new = pd.read_csv(paths["events"], comment="#")
    pd.testing.assert_frame_equal(ev_new, ev_old, rtol=1e-7)


@pytest.mark.slow
def test_todays_model_predicts_the_demos_slaps(gen):
    # the bundled events came from the transient model at seed 004's resolution; the model (run here at the
    # validation's cheaper resolution) must still put its energy maxima there, with the same levels
    from model.simulation import simulate
    from slapsig.validate.prediction import TRANSIENT_SETTINGS

    bundled = gen.read_model_events()
    res = simulate(gen.ENGINE, gen.RPM, mode="transient", cycles=1, settings=TRANSIENT_SETTINGS)
    ev = res.events[(res.events["cycle"] == 0) & res.events["methods"].str.contains("energy maximum")]
    ev = ev.sort_values("crank_deg").reset_index(drop=True)
    assert list(ev["side"]) == list(bundled["side"]), "the model changed: regenerate with make_demo.py --from-model"
    np.testing.assert_allclose(ev["crank_deg"], bundled["crank_deg"], atol=1.0)
    np.testing.assert_allclose(ev["power_db"], bundled["power_db"], atol=1.0)


def test_model_events_set_the_amplitudes(gen):
    m = gen.read_model_events()
    assert (m["method"] == "energy maximum").all() and set(m["side"]) == {"TS", "ATS"}
    assert m["amplitude"].max() == pytest.approx(gen.PEAK_AMPLITUDE)
    # amplitude as the square root of the sound power: 20 log10 of the ratio is the Lw difference
    np.testing.assert_allclose(
        20 * np.log10(m["amplitude"] / gen.PEAK_AMPLITUDE), m["power_db"] - m["power_db"].max(), atol=1e-6
    )


def test_labelled_synthetic_and_small():
    d = dataset_path("demo")
    from nptdms import TdmsFile

    props = TdmsFile.read_metadata(d / "demo.tdms").properties
    assert "SYNTHETIC" in props["description"] and props["synthetic"] is True
    assert "SYNTHETIC" in (d / "demo_channels.toml").read_text()
    for name in ("demo_events.csv", "demo_model_events.csv"):
        assert (d / name).read_text().startswith("# SYNTHETIC"), name
    assert "SYNTHETIC" in (d / "README.md").read_text()
    assert sum(p.stat().st_size for p in d.iterdir() if p.is_file()) < 3e6


def test_calibrated_channels_equal_ground_truth(rec, demo, gen):
    assert rec.names == ["acc_ts", "acc_ats", "mic_ts", "mic_ats", "pressure", "encoder", "index"]
    assert rec.meta.engine == "honda-crf450r" and rec.meta.speed_rpm == 3500 and rec.meta.torque_nm == 40
    for c in rec:
        assert c.fs == 51200.0 and c.n == 51200 and c.t0 == 0.0
    # float32 volts: the tolerance is a few float32 steps of the stored value, in SI
    for name in ("acc_ts", "acc_ats", "mic_ts", "mic_ats", "pressure"):
        truth = demo.calibrated(name)
        atol = 4 * np.finfo(np.float32).eps * np.abs(truth).max()
        np.testing.assert_allclose(rec[name].data, truth, rtol=0, atol=atol)
    assert rec["acc_ts"].unit == "m/s^2" and rec["mic_ts"].unit == "Pa" and rec["pressure"].unit == "Pa"
    p = rec["pressure"].data
    assert 55e5 < p.max() < 75e5 and 0.5e5 < np.median(p) < 5e5  # absolute (pegged): the model can use it
    enc = rec["encoder"].info.encoder
    assert (enc.pulses_per_rev, enc.missing_teeth, enc.tdc_offset_deg) == (60, 0, 36.0)
    q = quality(rec["acc_ts"])
    assert q.n_clipped == 0 and q.n_nan == 0


def test_slaps_are_the_models_events(demo, gen):
    m = gen.read_model_events()
    truth = pd.read_csv(dataset_path("demo") / "demo_events.csv", comment="#")
    slaps = truth[truth["kind"] == "slap"]
    assert set(truth["source"]) == {"reference"}
    # every slap is one of the model's events of its side, within the jitter (0.5 deg rms)
    for r in slaps.itertuples():
        mine = m[m["side"] == r.side]
        d = np.abs((mine["crank_deg"].to_numpy() - r.crank_deg + 360.0) % 720.0 - 360.0)
        assert d.min() < 2.5
    # each model event recurs in every complete cycle of the record
    n_cycles = int(np.floor(demo.crank_deg[-1] / 720.0) - np.ceil(demo.crank_deg[0] / 720.0))
    per_class = slaps.groupby("klass").size()
    assert len(per_class) == len(m) and (per_class >= n_cycles).all()
    # the truth's angles are the true crank angle at the onsets
    np.testing.assert_allclose(np.interp(truth["time_s"], demo.t, demo.crank_deg), truth["crank_deg_unwrapped"])
    valves = truth[truth["kind"] == "valve"]
    assert set(valves["name"]) == {"IVO", "EVC", "IVC", "EVO"}
