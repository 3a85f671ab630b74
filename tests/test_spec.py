"""Engine specs: loading, provenance, overrides and validation errors."""

import math
from pathlib import Path

import pytest

from model.data import path as dataset_path
from model.errors import SpecError
from model.spec import apply_overrides, list_engines, load_engine, parse_override

BUNDLED = ["honda-crf450r", "ricardo-hydra", "hartz-243", "gupta-table-4-2"]
HONDA = dataset_path("engines/honda-crf450r.toml")


def test_list_engines_has_the_bundled_four():
    names = list_engines()
    for n in BUNDLED:
        if (dataset_path("engines") / f"{n}.toml").exists():
            assert n in names
    assert "honda-crf450r" in names


@pytest.mark.parametrize("name", list_engines())
def test_every_bundled_engine_loads_with_provenance_for_every_file_value(name):
    import tomllib

    spec = load_engine(name)
    raw = tomllib.loads((dataset_path("engines") / f"{name}.toml").read_text())
    n = 0
    for table, entries in raw.items():
        if not isinstance(entries, dict):
            continue
        for key in entries:
            src = spec.provenance[f"{table}.{key}"]
            assert src and not src.startswith("default"), (table, key)
            n += 1
    assert n > 40
    g = spec.geometry
    assert g.conrod_length > g.crank_radius and g.displacement > 0
    assert spec.name == name


def test_honda_values_from_seed_004_table_1_in_si():
    s = load_engine("honda-crf450r")
    assert s.geometry.bore == pytest.approx(0.096)
    assert s.geometry.stroke == pytest.approx(0.0621)
    assert s.structure.liner_wave_speed == pytest.approx(5042)
    assert s.structure.block_diameter == pytest.approx(0.1385)
    assert s.piston.mass == pytest.approx(0.28)  # "gram" read as mass
    assert s.lubricant.t0 == pytest.approx(373.15)  # degC converted with its offset
    assert s.operating.peak_pressure == pytest.approx(60e5)
    assert s.geometry.displacement == pytest.approx(math.pi / 4 * 0.096**2 * 0.0621, rel=1e-12)
    assert "seed 004 Table 1" in s.provenance["geometry.bore"]
    assert s.provenance["piston.mass"].startswith("assumed:")


def test_overrides_by_dotted_key_si_and_with_units():
    s = load_engine("honda-crf450r", {"piston.clearance": 20e-6, "operating.speed_rpm": 4250})
    assert s.piston.clearance == 20e-6 and s.operating.speed_rpm == 4250
    s2 = load_engine("honda-crf450r", {"piston.clearance": "20 um", "geometry.pin_offset": "0.5 mm"})
    assert s2.piston.clearance == pytest.approx(20e-6) and s2.geometry.offset == pytest.approx(5e-4)
    assert s2.provenance["piston.clearance"].startswith("override")
    s3 = apply_overrides(s, {"lumped.contact_stiffness": 1e9})
    assert s3.lumped.contact_stiffness == 1e9 and s3.piston.clearance == 20e-6
    assert s.lumped.contact_stiffness != 1e9  # the original is untouched
    assert parse_override("piston.clearance=20um") == ("piston.clearance", "20um")
    # speeds stay in rpm without round-off (rpm -> Hz -> rpm gave 2000.0000000000002)
    assert [load_engine(n).operating.speed_rpm for n in ("hartz-243", "ricardo-hydra", "gupta-table-4-2")] == [
        2000.0,
        2000.0,
        2000.0,
    ]
    assert load_engine("honda-crf450r", {"operating.speed_rpm": "70 Hz"}).operating.speed_rpm == pytest.approx(4200.0)


@pytest.mark.parametrize(
    "override, key",
    [
        ({"piston.clearance": 0.0}, "piston.clearance"),
        ({"piston.mass": -0.1}, "piston.mass"),
        ({"valves.ivo": 720.0}, "valves.ivo"),
        ({"nonsense.key": 1.0}, "nonsense.key"),
        ({"piston.clearance": "20 kg"}, "piston.clearance"),
        ({"geometry.conrod_length": 0.03}, "geometry.conrod_length"),
    ],
)
def test_bad_overrides_name_the_key(override, key):
    with pytest.raises(SpecError, match=key.replace(".", r"\.")):
        load_engine("honda-crf450r", override)


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "engine.toml"
    p.write_text(text)
    return p


BASE = HONDA.read_text()


@pytest.mark.parametrize(
    "old, new, key",
    [
        ('bore = { value = 96, unit = "mm", source = "seed 004 Table 1" }\n', "", "geometry.bore"),
        ('bore = { value = 96, unit = "mm",', 'bore = { value = 96, unit = "kg",', "geometry.bore"),
        (
            'bore = { value = 96, unit = "mm", source = "seed 004 Table 1" }',
            'bore = { value = 96, unit = "mm" }',
            "geometry.bore",
        ),
        ('bore = { value = 96, unit = "mm", source = "seed 004 Table 1" }', "bore = 96", "geometry.bore"),
        ("[geometry]\n", '[geometry]\nbroe = { value = 1, unit = "mm", source = "typo" }\n', "geometry.broe"),
        ('clearance = { value = 50, unit = "um",', 'clearance = { value = 0, unit = "um",', "piston.clearance"),
        ('mass = { value = 280, unit = "gram",', 'mass = { value = -280, unit = "gram",', "piston.mass"),
        ("ivo = { value = 345,", "ivo = { value = 100,", "valves.ivo"),
        ("ivc = { value = 590,", "ivc = { value = 725,", "valves.ivc"),
        ("evo = { value = 125,", "evo = { value = 390,", "valves.evo"),
        ("strokes = { value = 4,", "strokes = { value = 2,", "geometry.strokes"),
        ('eta0 = { value = 0.0115, unit = "Pa s"', 'eta0 = { value = 0.0115, unit = "bananas"', "lubricant.eta0"),
        ('t0 = { value = 100, unit = "degC"', 't0 = { value = 100, unit = "m"', "lubricant.t0"),
        ("[valves]\n", "[valvez]\n", "valvez"),
    ],
)
def test_bad_spec_files_give_one_line_naming_file_and_key(tmp_path, old, new, key):
    assert old in BASE
    p = _write(tmp_path, BASE.replace(old, new, 1))
    with pytest.raises(SpecError) as info:
        load_engine(p)
    msg = str(info.value)
    assert "\n" not in msg
    assert str(p) in msg and key in msg


def test_missing_table_syntax_error_and_unknown_name(tmp_path):
    start = BASE.index("[lumped]")
    end = BASE.index("[valves]")
    p = _write(tmp_path, BASE[:start] + BASE[end:])
    with pytest.raises(SpecError, match=r"missing table \[lumped\]"):
        load_engine(p)
    p = _write(tmp_path, BASE + "\n[broken\n")
    with pytest.raises(SpecError, match="TOML syntax"):
        load_engine(p)
    with pytest.raises(SpecError, match="honda-crf450r"):
        load_engine("no-such-engine")
    with pytest.raises(SpecError, match="not found"):
        load_engine(tmp_path / "absent.toml")


def test_optional_combustion_table_and_defaults(tmp_path):
    start = BASE.index("[combustion]")
    p = _write(tmp_path, BASE[:start])
    s = load_engine(p)
    assert s.combustion.polytropic_exponent == pytest.approx(1.32)
    assert s.provenance["combustion.start_deg"].startswith("default")
