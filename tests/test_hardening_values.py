"""Values that used to crash deep inside (tdc_offset_deg = 1e20, --rpm inf) or
pass silently (--rpm 0, pulses_per_rev 1e12): refused with the value and the range."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from slapsig.cli import main
from slapsig.crank.angle import crank_angle
from slapsig.errors import ChannelMapError, SignalError
from slapsig.io.channelmap import channel_map_from_dict
from slapsig.io.recording import Channel, EncoderInfo, Recording, RecordingMeta

ENC = {"source": "e", "role": "encoder", "pulses_per_rev": 60}


def _map(channel: dict, recording: dict | None = None) -> dict:
    return {"recording": recording or {}, "channels": {"x": channel}}


@pytest.mark.parametrize(
    "channel, recording, match",
    [
        ({**ENC, "tdc_offset_deg": 1e20}, None, r"tdc_offset_deg = 1e\+20: expected -720 to 720 deg"),
        ({**ENC, "pulses_per_rev": 10**12}, None, r"pulses_per_rev = 1000000000000: expected 1 to 100000"),
        (
            {"source": "a", "role": "other"},
            {"speed_rpm": 1e12},
            r"speed_rpm = 1000000000000.0: expected 10 to 30000 rpm",
        ),
        ({"source": "a", "role": "other"}, {"speed_rpm": 0}, r"speed_rpm = 0: expected 10 to 30000 rpm"),
    ],
)
def test_implausible_map_values_are_refused(channel, recording, match):
    with pytest.raises(ChannelMapError, match=match):
        channel_map_from_dict(_map(channel, recording))


def _square_encoder(tdc_offset_deg: float | None, seconds: float = 0.2, fs: float = 20000.0) -> Recording:
    t = np.arange(int(seconds * fs)) / fs
    teeth = 60 * 3000 / 60.0 * t  # 60 pulses per rev at 3000 rpm
    enc = np.where((teeth % 1.0) < 0.5, 5.0, 0.0)
    gap = np.where(np.floor(teeth) % 60 >= 58, 0.0, enc)  # a 60-2 wheel: the gap is the reference mark
    ch = Channel.from_array(gap, fs, "enc", role="encoder", unit="V", encoder=EncoderInfo(60, 2, tdc_offset_deg))
    return Recording((ch,), RecordingMeta(source_file="synthetic"))


def test_a_huge_tdc_offset_from_the_api_is_a_signal_error():
    rec = _square_encoder(None)
    with pytest.warns(UserWarning):
        ca = crank_angle(rec, tdc_offset_deg=36.0)
    assert ca.tdc_offset_deg == pytest.approx(36.0)
    with pytest.raises(SignalError, match=r"tdc_offset_deg 1e\+20 is not an angle within -720 to 720 deg"):
        crank_angle(rec, tdc_offset_deg=1e20)
    with pytest.raises(SignalError, match=r"tdc_offset_deg 1e\+20"):
        crank_angle(_square_encoder(1e20))


@pytest.mark.parametrize("rpm", [float("inf"), float("nan"), 0.0, -100.0, 1e12])
def test_nominal_speed_must_be_a_crank_speed(rpm):
    rec = Recording((Channel.from_array(np.zeros(1000), 1000.0, "a", role="acceleration"),), RecordingMeta())
    with pytest.raises(SignalError, match=r"nominal speed .* rpm is not a crank speed; expected 10 to 30000 rpm"):
        crank_angle(rec, speed_rpm=rpm)


@pytest.mark.parametrize("command", ["info", "analyse"])
@pytest.mark.parametrize("value", ["inf", "nan", "0", "-100", "1e12", "fast"])
def test_cli_rpm_is_validated(capsys, command, value):
    with pytest.raises(SystemExit) as e:
        main([command, f"--rpm={value}"])
    err = capsys.readouterr().err.strip().splitlines()
    assert e.value.code == 2 and len(err) == 1
    assert err[0].startswith(f"error: slapsig {command}: argument --rpm:") and value in err[0]


def test_analyse_takes_rpm_for_a_recording_without_encoder(tmp_path, capsys):
    fs = 20000.0
    t = np.arange(int(0.25 * fs)) / fs
    rng = np.random.default_rng(1)
    pd.DataFrame({"time": t, "acc [m/s^2]": rng.normal(0, 1, t.size)}).to_csv(tmp_path / "a.csv", index=False)
    out = tmp_path / "out"
    assert main(["analyse", str(tmp_path / "a.csv"), "--rpm", "3000", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["crank_angle"]["method"] == "nominal"
    assert s["crank_angle"]["mean_rpm"] == pytest.approx(3000.0)
