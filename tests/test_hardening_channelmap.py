"""Channel maps that used to be accepted silently: one source mapped twice,
sides that cannot be meant, sensitivities and offsets no transducer has."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from io_helpers import write_tdms

import slapsig
from slapsig import datasets
from slapsig.errors import ChannelMapError, DataWarning
from slapsig.io.channelmap import channel_map_from_dict, load_channel_map

ACC = {"role": "acceleration", "sensitivity": 10.2, "sensitivity_unit": "mV/(m/s^2)"}


def _file(tmp_path: Path) -> Path:
    v = {"wf_increment": 1e-4, "unit_string": "V"}
    return write_tdms(tmp_path / "r.tdms", {"Block": {"Accel TS": (np.zeros(100), v), "Accel ATS": (np.zeros(100), v)}})


def test_one_source_mapped_twice_is_refused(tmp_path):
    with pytest.raises(ChannelMapError, match=r"\[channels.a\] and \[channels.b\] both have source = 'Block/Accel TS'"):
        channel_map_from_dict(
            {"channels": {"a": {"source": "Block/Accel TS", **ACC}, "b": {"source": "Block/Accel TS", **ACC}}}
        )
    # the same channel under two spellings (full source and bare name) is found once the file is read
    cm = {"channels": {"a": {"source": "Block/Accel TS", **ACC}, "b": {"source": "Accel TS", **ACC}}}
    with pytest.raises(
        ChannelMapError, match=r"\[channels.b\] source = 'Accel TS' is 'Block/Accel TS' .* maps already"
    ):
        slapsig.read(_file(tmp_path), cm)


def test_sides_that_cannot_be_meant_are_warned():
    both_ts = {
        "acc_ts": {"source": "Block/Accel TS", **ACC, "side": "TS"},
        "acc_ats": {"source": "Block/Accel ATS", **ACC, "side": "TS"},
    }
    with pytest.warns(DataWarning) as w:
        channel_map_from_dict({"channels": both_ts})
    text = [str(m.message) for m in w]
    assert any(
        "[channels.acc_ts], [channels.acc_ats] (acceleration) are all on side TS, none on ATS" in t for t in text
    )
    assert any("[channels.acc_ats] has side = 'TS', but its name says ATS" in t for t in text)
    # two accelerometers on the thrust side and one on the other: positions along the liner, fine
    fine = {**both_ts, "acc_ts2": {"source": "c", **ACC, "side": "TS"}}
    fine["acc_ats"] = {**fine["acc_ats"], "side": "ATS"}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        channel_map_from_dict({"channels": fine})


@pytest.mark.parametrize(
    "channel, match",
    [
        (
            {**ACC, "sensitivity": 1e-300},
            r"sensitivity = 1e-300 mV/\(m/s\^2\) is 1e-303 V/\(m/s\^2\); .* 1e-09 to 1000",
        ),
        ({**ACC, "sensitivity": 1e300}, r"sensitivity = 1e\+300 mV/\(m/s\^2\) is 1e\+297 V/\(m/s\^2\)"),
        ({**ACC, "sensitivity": 1e-320}, r"sensitivity [0-9.e-]+ mV/\(m/s\^2\) is .* outside what a float can scale"),
        (
            {"role": "cylinder_pressure", "sensitivity": 16, "sensitivity_unit": "uC/bar"},
            r"is 1.6e-10 C/\(Pa\); a cylinder_pressure transducer has 1e-21 to 1e-11 C/\(Pa\)",
        ),
    ],
)
def test_implausible_sensitivities_are_refused_with_the_value_and_the_range(channel, match):
    with pytest.raises(ChannelMapError, match=match):
        channel_map_from_dict({"channels": {"acc": {"source": "a", **channel}}})


def test_an_offset_far_beyond_any_value_is_refused(tmp_path):
    f = _file(tmp_path)
    cm = {"channels": {"acc": {"source": "Block/Accel TS", **ACC, "offset": 1e300}}}
    with pytest.raises(ChannelMapError, match=r"offset = 1e\+300 V is 9.8e\+301 m/s\^2 once calibrated; .* \+-1e\+07"):
        slapsig.read(f, cm)
    cm["channels"]["acc"]["offset"] = 0.15  # a charge amplifier's output offset
    rec = slapsig.read(f, cm)
    np.testing.assert_allclose(rec["acc"].data, -0.15 / 10.2e-3)


def _maps() -> list[Path]:
    from conftest import REAL

    return [datasets.path("demo") / "demo_channels.toml", *sorted((REAL.parent / "cases").glob("*/channels.toml"))]


def test_real_world_maps_pass_without_a_word():
    # the bundled demo's map, and the benchmark cases' where they are found beside the checkout
    for m in _maps():
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            load_channel_map(m)
