"""Settings files nested absurdly deep: one clear error, not a RecursionError."""

from __future__ import annotations

import pytest

from model.data import MAX_TOML_DEPTH
from model.errors import SpecError
from model.spec import load_engine
from slapsig.cli import main
from slapsig.errors import ChannelMapError
from slapsig.io.channelmap import load_channel_map


def _nested(n: int, kind: str) -> str:
    if kind == "array":
        return "x = " + "[" * n + "]" * n + "\n"
    return "x = " + "{a = " * n + "1" + "}" * n + "\n"


@pytest.mark.parametrize("n", [40, 5000])
@pytest.mark.parametrize("kind", ["array", "table"])
def test_deeply_nested_channel_map_and_engine_spec_are_refused(tmp_path, n, kind):
    p = tmp_path / "deep.toml"
    p.write_text("[recording]\n" + _nested(n, kind))
    with pytest.raises(ChannelMapError, match=rf"channel map .*deep.toml: .*nested.*{MAX_TOML_DEPTH}"):
        load_channel_map(p)
    p.write_text(_nested(n, kind))
    with pytest.raises(SpecError, match=rf"deep.toml: .*nested.*{MAX_TOML_DEPTH}"):
        load_engine(p)


def test_deep_nesting_on_the_command_line_is_one_error_line(tmp_path, capsys):
    p = tmp_path / "deep.toml"
    p.write_text(_nested(5000, "array"))
    assert main(["info", "--channels", str(p)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: channel map") and "nested" in err[0]
