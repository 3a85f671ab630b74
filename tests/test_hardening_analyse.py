"""`slapsig analyse` on recordings that real test cells produce: pressure and
encoder only, or no firing TDC."""

from __future__ import annotations

import json
import re

import pandas as pd
import pytest

from slapsig import datasets
from slapsig.cli import main

DEMO = datasets.path("demo")


def _demo_map(tmp_path, keep: tuple[str, ...], drop_keys: tuple[str, ...] = ()):
    """The demo's channel map with only the channels ``keep`` and without the keys ``drop_keys``."""
    text = (DEMO / "demo_channels.toml").read_text()
    head, *tables = re.split(r"(?m)^(?=\[channels\.)", text)
    kept = [t for t in tables if re.match(r"\[channels\.(\w+)\]", t).group(1) in keep]
    out = "\n".join([head, *kept])
    for k in drop_keys:
        out = re.sub(rf"(?m)^{k} *=.*$", "", out)
    p = tmp_path / "map.toml"
    p.write_text(out)
    return p


@pytest.fixture(scope="module")
def full_cycles(tmp_path_factory):
    out = tmp_path_factory.mktemp("full") / "out"
    assert main(["analyse", "--out", str(out)]) == 0
    return pd.read_csv(out / "cycles.csv")


def test_pressure_and_encoder_only_writes_cycles_pressure_and_imep(tmp_path, capsys, full_cycles):
    cmap = _demo_map(tmp_path, ("pressure", "encoder", "index"))
    out = tmp_path / "out"
    assert main(["analyse", str(DEMO / "demo.tdms"), "--channels", str(cmap), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert err.count("no vibration channel") == 1
    cyc = pd.read_csv(out / "cycles.csv")
    cols = ["cycle", "mean_rpm", "peak_pressure_pa", "peak_pressure_deg", "imep_gross_pa", "imep_net_pa"]
    pd.testing.assert_frame_equal(cyc[cols], full_cycles[cols])  # the same as with every channel
    assert (cyc["events_total"] == 0).all()
    ev = pd.read_csv(out / "events.csv")
    assert ev.empty and list(ev.columns[:10]) == [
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
    assert pd.read_csv(out / "detections.csv").empty and pd.read_csv(out / "clusters.csv").empty
    s = json.loads((out / "summary.json").read_text())
    assert s["events"]["total"] == 0 and s["figures"] == [] and s["settings"]["channels_used"] == []
    assert "no vibration channel" in (out / "report.html").read_text()


def test_without_firing_tdc_there_are_no_valve_labels_said_once(tmp_path, capsys):
    # no tdc_offset_deg and no pressure: TDC unknown, angle 0 is the index pulse
    cmap = _demo_map(tmp_path, ("acc_ts", "acc_ats", "encoder", "index"), drop_keys=("tdc_offset_deg",))
    out = tmp_path / "out"
    assert main(["analyse", str(DEMO / "demo.tdms"), "--channels", str(cmap), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert err.count("no valve labels") == 1
    s = json.loads((out / "summary.json").read_text())
    assert s["crank_angle"]["tdc_source"] == "unknown"
    assert s["events"]["total"] > 50 and s["events"]["per_label"] == {"slap": s["events"]["total"]}
    assert s["settings"]["valves_deg"] == {}
    assert pd.read_csv(out / "events.csv")["valve"].isna().all()
