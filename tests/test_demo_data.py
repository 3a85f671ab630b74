"""The bundled SYNTHETIC demo: regenerates identically, and calibrates to its ground truth."""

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
    assert paths["map"].read_text() == (bundled / "demo_channels.toml").read_text()
    ev_old = pd.read_csv(bundled / "demo_events.csv", comment="#")
    ev_new = pd.read_csv(paths["events"], comment="#")
    pd.testing.assert_frame_equal(ev_new, ev_old, rtol=1e-7)


def test_labelled_synthetic_and_small():
    d = dataset_path("demo")
    from nptdms import TdmsFile

    props = TdmsFile.read_metadata(d / "demo.tdms").properties
    assert "SYNTHETIC" in props["description"] and props["synthetic"] is True
    assert "SYNTHETIC" in (d / "demo_channels.toml").read_text()
    assert (d / "demo_events.csv").read_text().startswith("# SYNTHETIC")
    assert "SYNTHETIC" in (d / "README.md").read_text()
    assert sum(p.stat().st_size for p in d.iterdir() if p.is_file()) < 3e6


def test_calibrated_channels_equal_ground_truth(rec, demo, gen):
    assert rec.names == ["acc_ts", "acc_ats", "mic_ts", "mic_ats", "pressure", "encoder", "index"]
    assert rec.meta.engine == "honda-crf450r" and rec.meta.speed_rpm == 3500 and rec.meta.torque_nm == 40
    assert "SYNTHETIC" in rec.meta.extra["file_properties"]["description"]
    for c in rec:
        assert c.fs == 51200.0 and c.n == 51200 and c.t0 == 0.0
    # float32 volts: the tolerance is a few float32 steps of the stored value, in SI
    for name, _sens in (("acc_ts", 10.2e-3), ("acc_ats", 9.95e-3), ("mic_ts", 50e-3), ("mic_ats", 48.6e-3)):
        truth = demo.si[name]
        atol = 4 * np.finfo(np.float32).eps * np.abs(truth).max()
        np.testing.assert_allclose(rec[name].data, truth, rtol=0, atol=atol)
        assert rec[name].unit == ("m/s^2" if name.startswith("acc") else "Pa")
    p = rec["pressure"]
    assert p.unit == "Pa" and p.role == "cylinder_pressure"
    stored_max = gen.P_OFFSET_V + 3.2e-7 * demo.si["pressure"].max()
    np.testing.assert_allclose(
        p.data, demo.si["pressure"], rtol=0, atol=4 * np.finfo(np.float32).eps * stored_max / 3.2e-7
    )
    assert 55e5 < p.data.max() < 75e5 and 0.85e5 < p.data.min() < 1.0e5
    enc = rec["encoder"].info.encoder
    assert (enc.pulses_per_rev, enc.missing_teeth, enc.tdc_offset_deg) == (60, 0, 36.0)
    q = quality(rec["acc_ts"])
    assert q.n_clipped == 0 and q.n_nan == 0 and q.daq_range == pytest.approx((-10 / 10.2e-3, 10 / 10.2e-3))


def test_encoder_and_index_match_true_angle(rec, demo):
    theta = demo.theta
    for name, period, phase in (("encoder", 6.0, 0.0), ("index", 360.0, 36.0)):
        x = rec[name].data
        rise = np.flatnonzero((x[1:] > 2.5) & (x[:-1] <= 2.5)) + 1
        # the edge lies between samples rise-1 and rise: the true angle there is a multiple of the period
        lo = np.mod(theta[rise - 1] - phase, period)
        hi = np.mod(theta[rise] - phase, period)
        assert np.all((lo > period - 0.5) | (lo < 1e-9)) and np.all(hi < 0.5), name
        expected = np.floor((theta[-1] - phase) / period) - np.floor((theta[0] - phase) / period)
        assert abs(rise.size - expected) <= 1
    truth = slapsig.read(
        dataset_path("demo") / "demo.tdms",
        {"channels": {"theta": {"source": "Truth/crank_angle_deg", "role": "other"}}},
    )
    np.testing.assert_allclose(truth["theta"].data, theta, rtol=1e-6)
    rpm = np.gradient(theta, 1 / 51200.0) / 6.0
    assert rpm.mean() == pytest.approx(3500, rel=0.01) and 0.005 < (rpm.max() - rpm.min()) / 3500 < 0.05


def test_events_table_matches_signal(demo):
    ev = demo.events
    design = [
        "cycle",
        "time_s",
        "crank_deg",
        "channel",
        "side",
        "peak_freq_hz",
        "power_db",
        "snr_db",
        "duration_ms",
        "label",
    ]
    assert list(ev.columns[:10]) == design
    slaps = ev[ev.label == "slap"]
    assert len(slaps) >= 5 * 27 and set(slaps.side) == {"TS", "ATS"}
    assert set(ev[ev.label == "valve-coincident"].source) == {"EVC", "IVC"}
    # crank angle of each event is the true angle at its onset time
    np.testing.assert_allclose(np.interp(ev.time_s, demo.t, demo.theta), ev.crank_deg, atol=1e-6)
    assert np.all(ev.cycle == np.floor(ev.crank_deg / 720.0))
    # each burst A exp(-t/tau) sin(w t) in the originating side's signal peaks at t* = atan(w tau) / w

    def peak(amp, f):
        w = 2 * np.pi * f
        ts = np.arctan(w * tau) / w
        return amp * np.exp(-ts / tau) * np.sin(w * ts)

    tau = 0.4e-3
    gap = np.diff(np.concatenate(([-1.0], ev.time_s.to_numpy())))
    isolated = ev[gap > 5 * tau]  # the tail of the event before has decayed below 1 %
    assert len(isolated) > 100
    for r in isolated.itertuples():
        side = r.side or "TS"
        i = int(np.ceil(r.time_s * 51200.0))
        seg = demo.bursts[side][i : i + int(51200 / r.peak_freq_hz / 2) + 1]
        assert seg.max() == pytest.approx(peak(r.amplitude_m_s2, r.peak_freq_hz), rel=0.02)
        assert r.power_db == pytest.approx(20 * np.log10(r.amplitude_m_s2 / 1e-6))
    # the other side hears a slap 0.15 ms later at 0.4 of the amplitude
    r = slaps[slaps.side == "TS"].iloc[3]
    i = int(np.ceil((r.time_s + 0.15e-3) * 51200.0))
    seg = demo.bursts["ATS"][i : i + 12]
    assert seg.max() == pytest.approx(0.4 * peak(r.amplitude_m_s2, r.peak_freq_hz), rel=0.03)
