import warnings

import numpy as np
import pytest
from io_helpers import write_tdms, write_toml

import slapsig
from slapsig.errors import ChannelError, ChannelMapError, SlapsigError
from slapsig.io.channelmap import channel_map_from_dict, load_channel_map
from slapsig.io.guess import guess_role, name_tokens

MAP = """
[recording]
engine = "honda-crf450r"
speed_rpm = 3500
torque_nm = 40

[channels.acc_ts]
source = "Block/Accel TS"
role = "acceleration"
side = "TS"
sensitivity = 10.2
sensitivity_unit = "mV/(m/s^2)"

[channels.p]
source = "Block/Pcyl"
role = "cylinder_pressure"
sensitivity = 20
sensitivity_unit = "pC/bar"
charge_gain = 10
charge_gain_unit = "mV/pC"
offset = 0.5

[channels.encoder]
source = "Encoder A"
role = "encoder"
pulses_per_rev = 60
missing_teeth = 2
tdc_offset_deg = 12.5
"""


def _file(tmp_path, **extra):
    fs = 1000.0
    t = np.arange(200) / fs
    volts = 0.0102 * 3.0 * np.sin(2 * np.pi * 50 * t)  # 3 m/s^2 at 10.2 mV/(m/s^2)
    chans = {
        "Accel TS": (volts, {"wf_increment": 1 / fs, "unit_string": "V"}),
        "Pcyl": (0.5 + 0.2 * np.ones(200), {"wf_increment": 1 / fs, "unit_string": "Volts"}),
        "Encoder A": ((np.sin(2 * np.pi * 60 * t) > 0) * 5.0, {"wf_increment": 1 / fs, "unit_string": "V"}),
    }
    chans.update(extra)
    return write_tdms(tmp_path / "rec.tdms", {"Block": chans}), volts


def test_map_calibrates_and_fills_meta(tmp_path):
    path, volts = _file(tmp_path)
    cmap = write_toml(tmp_path / "map.toml", MAP)
    rec = slapsig.read(path, cmap)
    assert rec.names == ["acc_ts", "p", "encoder"]
    acc = rec["acc_ts"]
    assert (acc.role, acc.side, acc.unit) == ("acceleration", "TS", "m/s^2")
    np.testing.assert_allclose(acc.data, volts / 10.2e-3, rtol=1e-12)
    assert np.max(np.abs(acc.data)) == pytest.approx(3.0, rel=1e-3)
    # (0.7 V - 0.5 V offset) / (20 pC/bar * 10 mV/pC = 0.2 V/bar) = 1 bar
    np.testing.assert_allclose(rec["p"].data, 1e5, rtol=1e-12)
    assert rec["p"].info.calibration.raw_unit == "Volts"
    enc = rec["encoder"].info.encoder
    assert (enc.pulses_per_rev, enc.missing_teeth, enc.tdc_offset_deg) == (60, 2, 12.5)
    assert rec["encoder"].unit == "V"
    assert rec.meta.engine == "honda-crf450r" and rec.meta.speed_rpm == 3500 and rec.meta.torque_nm == 40
    assert rec.meta.channel_map == str(cmap)
    assert all(c.info.guessed == "" for c in rec)
    # the same map as a dict and as a ChannelMap give the same recording
    import tomllib

    d = tomllib.loads(MAP)
    rec2 = slapsig.read(path, d)
    np.testing.assert_array_equal(rec2["acc_ts"].data, acc.data)
    rec3 = slapsig.read(path, load_channel_map(cmap))
    np.testing.assert_array_equal(rec3["p"].data, rec["p"].data)


def test_map_takes_unit_when_file_has_none_and_file_in_mV(tmp_path):
    fs = 100.0
    path = write_tdms(
        tmp_path / "r.tdms",
        {
            "G": {
                "a": (np.full(10, 200.0), {"wf_increment": 1 / fs}),  # no unit: map says mV
                "b": (np.full(10, 200.0), {"wf_increment": 1 / fs, "unit_string": "mV"}),
                "c": (np.full(10, 2.0), {"wf_increment": 1 / fs, "unit_string": "g"}),
            }
        },
    )
    rec = slapsig.read(
        path,
        {
            "channels": {
                "a": {
                    "source": "a",
                    "role": "acceleration",
                    "unit": "mV",
                    "sensitivity": 100,
                    "sensitivity_unit": "mV/g",
                },
                "b": {"source": "G/b", "role": "acceleration", "sensitivity": 100, "sensitivity_unit": "mV/g"},
                "c": {"source": "c", "role": "acceleration"},
            }
        },
    )
    np.testing.assert_allclose(rec["a"].data, 2 * 9.80665)
    np.testing.assert_allclose(rec["b"].data, 2 * 9.80665)
    np.testing.assert_allclose(rec["c"].data, 2 * 9.80665)


@pytest.mark.parametrize(
    "text, match",
    [
        ("[channels.a\nsource = 1", r"TOML syntax error.*line 1"),
        ("[recording]\nspeed = 3500\n[channels.a]\nsource='x'\nrole='other'", r"\[recording\]: unknown key 'speed'"),
        (
            "[channels.a]\nsource='x'\nrole='other'\nsensitvity=1",
            r"\[channels.a\]: unknown key 'sensitvity'.*sensitivity",
        ),
        ("[chanels.a]\nsource='x'", r"unknown key 'chanels'"),
        ("[channels.a]\nsource='x'\nrole='accel'", r"\[channels.a\] role = 'accel'.*acceleration"),
        ("[channels.a]\nsource='x'\nrole='acceleration'\nside='left'", r"side = 'left'.*TS"),
        (
            "[channels.a]\nsource='x'\nrole='acceleration'\nsensitivity=0\nsensitivity_unit='mV/g'",
            r"sensitivity = 0.*positive",
        ),
        (
            "[channels.a]\nsource='x'\nrole='acceleration'\nsensitivity=-5\nsensitivity_unit='mV/g'",
            r"sensitivity = -5.*positive",
        ),
        (
            "[channels.a]\nsource='x'\nrole='acceleration'\nsensitivity=5\nsensitivity_unit='mV/gee'",
            r"\[channels.a\]: sensitivity unit 'mV/gee': unknown unit 'gee'.*accepted",
        ),
        ("[channels.a]\nsource='x'\nrole='acceleration'\nsensitivity=5", r"sensitivity and sensitivity_unit together"),
        (
            "[channels.a]\nsource='x'\nrole='acceleration'\nsensitivity=5\nsensitivity_unit='mV/Pa'",
            r"measures Pa.*acceleration is in m/s\^2",
        ),
        (
            "[channels.a]\nsource='x'\nrole='acceleration'\nsensitivity=true\nsensitivity_unit='mV/g'",
            r"sensitivity = True: expected a number",
        ),
        ("[channels.a]\nsource='x'\nrole='encoder'", r"encoder needs pulses_per_rev"),
        ("[channels.a]\nsource='x'\nrole='encoder'\npulses_per_rev=60\nmissing_teeth=60", r"missing_teeth = 60"),
        (
            "[channels.a]\nsource='x'\nrole='encoder'\npulses_per_rev=60.5",
            r"pulses_per_rev = 60.5: expected an integer",
        ),
        ("[channels.a]\nsource='x'\nrole='other'\npulses_per_rev=60", r"only apply to role = \"encoder\""),
        ("[channels.a]\nsource='x'\nrole='cylinder_pressure'\nside='TS'", r"role cylinder_pressure has no side"),
        ("[channels.a]\nrole='other'", r"\[channels.a\]: missing source"),
        ("[channels.a]\nsource=0\nrole='other'", r"source = 0: must be at least 1"),
        ("[channels.a]\nsource='x'", r"missing role"),
        (
            "[recording]\ntime=1\nsample_rate_hz=100\n[channels.a]\nsource='x'\nrole='other'",
            r"either time.*or sample_rate_hz",
        ),
        (
            "[recording]\nspeed_rpm=-1\n[channels.a]\nsource='x'\nrole='other'",
            r"speed_rpm = -1: expected 10 to 30000 rpm",
        ),
        ("[recording]\nengine='x'", r"no \[channels.<name>\] tables"),
        (
            "[channels.a]\nsource='x'\nrole='cylinder_pressure'\nsensitivity=2\nsensitivity_unit='mV/bar'\ncharge_gain=1\ncharge_gain_unit='mV/pC'",
            r"not a charge per quantity",
        ),
        ("[channels.a]\nsource='x'\nrole='other'\nunit='furlong'", r"\[channels.a\] unit: unknown unit 'furlong'"),
    ],
)
def test_bad_maps_name_file_and_key(tmp_path, text, match):
    p = write_toml(tmp_path / "bad.toml", text)
    with pytest.raises(ChannelMapError, match=match) as ei:
        load_channel_map(p)
    msg = str(ei.value)
    assert str(p) in msg and "\n" not in msg
    assert isinstance(ei.value, SlapsigError)


def test_missing_map_file(tmp_path):
    with pytest.raises(ChannelMapError, match="nope.toml does not exist"):
        load_channel_map(tmp_path / "nope.toml")


def test_unknown_source_lists_available(tmp_path):
    path, _ = _file(tmp_path)
    with pytest.raises(ChannelMapError) as ei:
        slapsig.read(path, {"channels": {"acc_ats": {"source": "Block/Accel ATS", "role": "acceleration"}}})
    msg = str(ei.value)
    assert "[channels.acc_ats]" in msg and "'Block/Accel ATS'" in msg and str(path) in msg
    assert "'Block/Accel TS'" in msg and "'Block/Encoder A'" in msg


def test_calibrated_file_with_sensitivity_is_refused(tmp_path):
    path = write_tdms(tmp_path / "g.tdms", {"G": {"a": (np.ones(5), {"wf_increment": 0.01, "unit_string": "g"})}})
    with pytest.raises(ChannelMapError, match=r"stored in 'g', already m/s\^2; drop sensitivity"):
        slapsig.read(
            path,
            {
                "channels": {
                    "a": {"source": "a", "role": "acceleration", "sensitivity": 100, "sensitivity_unit": "mV/g"}
                }
            },
        )


def test_charge_sensitivity_on_volts_needs_gain(tmp_path):
    path, _ = _file(tmp_path)
    with pytest.raises(ChannelMapError, match=r"expects C \(a charge amplifier: add charge_gain"):
        slapsig.read(
            path,
            {
                "channels": {
                    "p": {
                        "source": "Pcyl",
                        "role": "cylinder_pressure",
                        "sensitivity": 20,
                        "sensitivity_unit": "pC/bar",
                    }
                }
            },
        )


def test_volts_without_sensitivity_is_refused_with_a_map(tmp_path):
    path, _ = _file(tmp_path)
    with pytest.raises(ChannelMapError, match=r"\[channels.a\].*'Block/Accel TS' cannot be calibrated to m/s\^2"):
        slapsig.read(path, {"channels": {"a": {"source": "Accel TS", "role": "acceleration"}}})


def test_skipped_source_asked_for_gives_reason(tmp_path):
    path, _ = _file(tmp_path, one=(np.ones(1), {"wf_increment": 0.001}))
    with pytest.raises(ChannelError, match=r"\[channels.x\] source 'one'.*holds 1 sample"):
        slapsig.read(path, {"channels": {"x": {"source": "one", "role": "other"}}})


@pytest.mark.parametrize(
    "name, unit, role, side",
    [
        ("Accel TS", "V", "acceleration", "TS"),
        ("acc_ats", "g", "acceleration", "ATS"),
        ("AccelATS", "m/s²", "acceleration", "ATS"),
        ("Block anti-thrust accelerometer", "", "acceleration", "ATS"),
        ("Thrust side vib", "m/s^2", "acceleration", "TS"),
        ("Mic", "Pa", "sound_pressure", None),
        ("Mic TS", "Pa", "sound_pressure", "TS"),
        ("mic_ats", "V", "sound_pressure", "ATS"),
        ("Cyl pressure", "bar", "cylinder_pressure", None),
        ("P_cyl", "Pa", "cylinder_pressure", None),
        ("Pressure", "bar", "cylinder_pressure", None),
        ("oil pressure", "bar", "other", None),
        ("Pressure", "Volts", "cylinder_pressure", None),
        ("pressure", "hPa", "other", None),
        ("Encoder", "V", "encoder", None),
        ("Encoder A", "", "encoder", None),
        ("Encoder Z", "V", "encoder_index", None),
        ("Index", "V", "encoder_index", None),
        ("TDC trigger", "", "encoder_index", None),
        ("Hammer force", "N", "force", None),
        ("ch3", "g", "acceleration", None),
        ("ch4", "kN", "force", None),
        ("ch5", "mm/s", "velocity", None),
        ("ch6", "mPa", "sound_pressure", None),
        ("ch7", "MPa", "cylinder_pressure", None),
        ("temperature air", "C", "other", None),
        ("Dev1_port3_line7 - line 0", "", "other", None),
    ],
)
def test_guess_role(name, unit, role, side):
    g = guess_role(name, unit)
    assert (g.role, g.side) == (role, side), g.reason
    assert g.reason


def test_name_tokens():
    assert name_tokens("AccelTS_2") == ["accel", "ts", "2"]
    assert name_tokens("TP_ACC_LAT19_315deg_X") == ["tp", "acc", "lat", "19", "315", "deg", "x"]
    assert "ats" in name_tokens("Non-thrust side")


def test_guesses_are_reported(tmp_path):
    fs = 100.0
    path = write_tdms(
        tmp_path / "g.tdms",
        {
            "Block": {
                "Accel TS": (np.ones(10), {"wf_increment": 1 / fs, "unit_string": "g"}),
                "Accel ATS": (np.ones(10), {"wf_increment": 1 / fs, "unit_string": "V"}),
                "Mic": (np.ones(10), {"wf_increment": 1 / fs, "unit_string": "Pa"}),
            }
        },
    )
    with pytest.warns(UserWarning) as rec_w:
        rec = slapsig.read(path)
    msgs = [str(w.message) for w in rec_w]
    assert any("'Accel TS' guessed: role acceleration" in m for m in msgs)
    ts = rec["Accel TS"]
    assert (ts.role, ts.side, ts.unit) == ("acceleration", "TS", "m/s^2")
    np.testing.assert_allclose(ts.data, 9.80665)
    assert "side TS" in ts.info.guessed and "g -> m/s^2" in ts.info.guessed
    ats = rec["Accel ATS"]  # volts cannot be calibrated without a sensitivity
    assert (ats.role, ats.unit) == ("other", "V")
    assert "needs a sensitivity" in ats.info.guessed
    assert rec["Mic"].role == "sound_pressure"


def test_ambiguous_guess_says_how_to_write_the_map(tmp_path):
    fs = 100.0
    path = write_tdms(
        tmp_path / "amb.tdms",
        {
            "Block": {
                "Accel TS 1": (np.ones(10), {"wf_increment": 1 / fs, "unit_string": "g"}),
                "Accel TS 2": (np.ones(10), {"wf_increment": 1 / fs, "unit_string": "g"}),
            }
        },
    )
    with pytest.raises(ChannelMapError) as ei, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        slapsig.read(path)
    msg = str(ei.value)
    assert "'Block/Accel TS 1'" in msg and "'Block/Accel TS 2'" in msg and "acceleration TS" in msg
    assert '[channels.acc_ts] source = "Block/Accel TS 1"' in msg and str(path) in msg


def test_encoder_guess_needs_pulses_per_rev(tmp_path):
    fs = 100.0
    sq = np.tile([0.0, 5.0], 5)
    path = write_tdms(tmp_path / "enc.tdms", {"G": {"Encoder": (sq, {"wf_increment": 1 / fs, "unit_string": "V"})}})
    with pytest.raises(ChannelMapError, match=r"'G/Encoder' looks like a shaft encoder.*pulses_per_rev = <N>"):
        slapsig.read(path)
    path2 = write_tdms(
        tmp_path / "enc2.tdms",
        {"G": {"Encoder": (sq, {"wf_increment": 1 / fs, "unit_string": "V", "pulses_per_rev": 60})}},
    )
    with pytest.warns(UserWarning, match="pulses_per_rev 60 from file properties"):
        rec = slapsig.read(path2)
    assert rec["Encoder"].info.encoder.pulses_per_rev == 60


def test_channel_map_from_dict_origin():
    with pytest.raises(ChannelMapError, match=r"channel map <dict>: \[channels.a\]"):
        channel_map_from_dict({"channels": {"a": {"source": "x", "role": "nope"}}})
    cm = channel_map_from_dict({"recording": {"time": "t"}, "channels": {"a": {"source": 2, "role": "other"}}})
    assert cm.time == "t" and cm["a"].source == 2 and cm.names == ["a"]


def test_unknown_stored_unit_and_time_keys_outside_csv(tmp_path):
    path = write_tdms(
        tmp_path / "u.tdms", {"G": {"a": (np.ones(5), {"wf_increment": 0.01, "unit_string": "furlongs"})}}
    )
    with pytest.raises(
        ChannelMapError, match=r"\[channels.a\]: 'G/a' cannot be calibrated to m/s\^2.*unit 'furlongs' is unknown"
    ):
        slapsig.read(path, {"channels": {"a": {"source": "a", "role": "acceleration"}}})
    with pytest.raises(ChannelMapError, match=r"stored unit 'furlongs' of 'G/a' is unknown; say what it is with unit"):
        slapsig.read(
            path,
            {"channels": {"a": {"source": "a", "role": "acceleration", "sensitivity": 1, "sensitivity_unit": "V/g"}}},
        )
    rec = slapsig.read(
        path,
        {
            "channels": {
                "a": {"source": "a", "role": "acceleration", "unit": "mV", "sensitivity": 1, "sensitivity_unit": "mV/g"}
            }
        },
    )
    np.testing.assert_allclose(rec["a"].data, 9.80665)
    with pytest.warns(UserWarning, match="apply to CSV files only"):
        slapsig.read(path, {"recording": {"sample_rate_hz": 10.0}, "channels": {"a": {"source": "a", "role": "other"}}})
