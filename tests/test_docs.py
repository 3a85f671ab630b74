"""The contracts in docs/ stay true to the code: every engine-spec field and
every channel-map key is documented, and the documents the README points to
exist."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

import model.spec as spec
from slapsig.io import channelmap

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

TABLES = {
    "geometry": spec.Geometry,
    "piston": spec.Piston,
    "lubricant": spec.Lubricant,
    "structure": spec.Structure,
    "lumped": spec.Lumped,
    "valves": spec.Valves,
    "operating": spec.Operating,
    "combustion": spec.Combustion,
}


def _section(text: str, heading: str) -> str:
    m = re.search(rf"^## `\[{heading}\]`.*?(?=^## |\Z)", text, re.S | re.M)
    assert m, f"docs/engine-spec.md has no section for [{heading}]"
    return m.group(0)


@pytest.mark.parametrize("table", sorted(TABLES))
def test_every_engine_spec_field_is_documented(table):
    sec = _section((DOCS / "engine-spec.md").read_text(encoding="utf-8"), table)
    documented = set(re.findall(r"`([a-z0-9_]+)`", sec))
    missing = [f.name for f in dataclasses.fields(TABLES[table]) if f.name not in documented]
    assert not missing, f"[{table}] fields missing from docs/engine-spec.md: {missing}"


def test_every_channel_map_key_is_documented():
    text = (DOCS / "channel-map.md").read_text(encoding="utf-8")
    first_cells = re.findall(r"^\| ([^|]+)\|", text, re.M)
    documented = {name for cell in first_cells for name in re.findall(r"`([a-z_]+)`", cell)}
    keys = set(channelmap._RECORDING_KEYS) | set(channelmap._CHANNEL_KEYS)
    assert keys - documented == set(), f"channel-map keys missing from docs/channel-map.md: {keys - documented}"


def test_readme_points_to_docs_that_exist():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    linked = re.findall(r"\]\((docs/[^)#]+)", readme)
    assert linked, "the README points to no document in docs/"
    for rel in linked:
        assert (ROOT / rel).is_file(), f"README links {rel}, which does not exist"
