"""Property-based fuzzing of the settings files: channel maps and engine specs,
as mutated text and as arbitrary TOML-shaped content.

Only :class:`~slapsig.errors.SlapsigError` (ChannelMapError, SpecError ...)
may come out of ``load_channel_map``, ``channel_map_from_dict``,
``load_engine`` and ``slapsig.read`` with such a map.  A few examples run by
default; ``pytest -m fuzz`` runs hundreds.
"""

from __future__ import annotations

import math
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from io_helpers import write_tdms
from test_fuzz_readers import MUTATIONS, mutate

import slapsig
from model.spec import engine_path, load_engine
from slapsig import datasets
from slapsig.errors import SlapsigError
from slapsig.io.channelmap import _CHANNEL_KEYS, _RECORDING_KEYS, channel_map_from_dict, load_channel_map

FAST = settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
LONG = settings(max_examples=500, deadline=None, suppress_health_check=list(HealthCheck))

MAP_TEXT = (datasets.path("demo") / "demo_channels.toml").read_bytes()
ENGINE_TEXT = engine_path("honda-crf450r").read_bytes()

# TOML-shaped values: what a user (or a slip) can put behind a key
SCALARS = st.one_of(
    st.booleans(),
    st.integers(-(2**63), 2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, 1, -1, 1e-300, 1e300, 1e20, 60, 720, 2, 3500.0, -0.0]),
    st.text(max_size=12),
    st.sampled_from(["TS", "ATS", "acceleration", "encoder", "mV/(m/s^2)", "pC/bar", "mV/pC", "V", "g", "intake"]),
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=6,
)
CHANNEL = st.dictionaries(st.sampled_from(_CHANNEL_KEYS + ("bogus",)), VALUES, max_size=8)
MAP = st.fixed_dictionaries(
    {},
    optional={
        "recording": st.dictionaries(st.sampled_from(_RECORDING_KEYS + ("bogus",)), VALUES, max_size=5),
        "channels": st.dictionaries(st.text(min_size=1, max_size=8), CHANNEL | VALUES, max_size=4),
    },
)


def _only_slapsig_errors(fn, *args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return fn(*args, **kw)
        except SlapsigError:
            return None


def _seed_tdms() -> Path:
    d = Path(tempfile.mkdtemp(prefix="slapsig-fuzz-map-"))
    t = np.arange(2000) / 10000.0
    return write_tdms(
        d / "r.tdms",
        {
            "Block": {"Accel TS": (np.sin(t * 900), {"wf_increment": 1e-4, "unit_string": "V"})},
            "Crank": {"Encoder A": (np.where((t * 3000) % 1 < 0.5, 5.0, 0.0), {"wf_increment": 1e-4})},
        },
    )


SEED_FILE = None


def _check_map_text(mutations):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "map.toml"
        p.write_bytes(mutate(MAP_TEXT, mutations))
        _only_slapsig_errors(load_channel_map, p)


def _check_engine_text(mutations):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "engine.toml"
        p.write_bytes(mutate(ENGINE_TEXT, mutations))
        _only_slapsig_errors(load_engine, p)


def _check_map_content(content):
    global SEED_FILE
    cm = _only_slapsig_errors(channel_map_from_dict, content)
    if cm is not None:
        SEED_FILE = SEED_FILE or _seed_tdms()
        _only_slapsig_errors(slapsig.read, SEED_FILE, cm)


BASE_MAP = {
    "recording": {"engine": "honda-crf450r", "speed_rpm": 3000},
    "channels": {
        "acc_ts": {
            "source": "Block/Accel TS",
            "role": "acceleration",
            "side": "TS",
            "sensitivity": 10.0,
            "sensitivity_unit": "mV/(m/s^2)",
        },
        "encoder": {"source": "Crank/Encoder A", "role": "encoder", "pulses_per_rev": 60, "tdc_offset_deg": 0.0},
    },
}
#: The valid map above with one or two of its values replaced (or keys added): maps that get past most checks.
EDITS = st.lists(
    st.tuples(
        st.sampled_from(["recording", "acc_ts", "encoder"]),
        st.sampled_from(_CHANNEL_KEYS + _RECORDING_KEYS),
        VALUES,
    ),
    min_size=1,
    max_size=2,
)


def _edited(edits) -> dict:
    import copy

    m = copy.deepcopy(BASE_MAP)
    for where, key, value in edits:
        table = m["recording"] if where == "recording" else m["channels"][where]
        table[key] = value
    return m


OVERRIDES = st.dictionaries(
    st.sampled_from(
        ["piston.clearance", "geometry.bore", "operating.speed_rpm", "lubricant.eta0", "valves.ivo", "nope.key", "x"]
    ),
    st.one_of(SCALARS, st.sampled_from(["20 um", "1 m", "abc", "nan", "-5 mm"])),
    min_size=1,
    max_size=3,
)


@FAST
@given(mutations=MUTATIONS)
def test_mutated_channel_maps(mutations):
    _check_map_text(mutations)


@FAST
@given(mutations=MUTATIONS)
def test_mutated_engine_specs(mutations):
    _check_engine_text(mutations)


@FAST
@given(content=MAP)
def test_arbitrary_channel_map_content(content):
    _check_map_content(content)


@FAST
@given(edits=EDITS)
def test_valid_maps_with_a_value_replaced(edits):
    _check_map_content(_edited(edits))


@pytest.mark.fuzz
@LONG
@given(edits=EDITS)
def test_fuzz_maps_with_values_replaced(edits):
    _check_map_content(_edited(edits))


@FAST
@given(overrides=OVERRIDES)
def test_arbitrary_engine_overrides(overrides):
    _only_slapsig_errors(load_engine, "honda-crf450r", overrides)


@pytest.mark.fuzz
@LONG
@given(mutations=MUTATIONS)
def test_fuzz_channel_maps(mutations):
    _check_map_text(mutations)


@pytest.mark.fuzz
@LONG
@given(mutations=MUTATIONS)
def test_fuzz_engine_specs(mutations):
    _check_engine_text(mutations)


@pytest.mark.fuzz
@LONG
@given(content=MAP)
def test_fuzz_channel_map_content(content):
    _check_map_content(content)


@pytest.mark.fuzz
@LONG
@given(overrides=OVERRIDES)
def test_fuzz_engine_overrides(overrides):
    _only_slapsig_errors(load_engine, "honda-crf450r", overrides)


def test_the_strategies_make_valid_maps_too():
    # the property above is not vacuous: valid maps come through it
    cm = channel_map_from_dict({"channels": {"a": {"source": "Block/Accel TS", "role": "other"}}})
    assert _only_slapsig_errors(slapsig.read, _seed_tdms(), cm).names == ["a"]
    assert _only_slapsig_errors(slapsig.read, _seed_tdms(), _edited([])).names == ["acc_ts", "encoder"]
    assert math.isfinite(load_engine("honda-crf450r").geometry.bore)
