import os
import stat

import pytest

from slapsig.errors import SlapsigError
from slapsig.output import atomic_dir, write_json


def test_success_renames_into_place_with_umask_permissions(tmp_path):
    out = tmp_path / "run"
    with atomic_dir(out) as tmp:
        write_json(tmp / "summary.json", {"x": float("nan"), "n": 3})
        assert not out.exists()
    assert (out / "summary.json").read_text().strip().startswith("{")
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o777 & ~umask


def test_failure_leaves_old_output_and_no_temporary(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "old.txt").write_text("keep")
    with pytest.raises(RuntimeError), atomic_dir(out) as tmp:
        (tmp / "partial.csv").write_text("x")
        raise RuntimeError("boom")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    assert (out / "old.txt").read_text() == "keep"


def test_output_holding_an_input_is_refused(tmp_path):
    inp = tmp_path / "data" / "rec.tdms"
    inp.parent.mkdir()
    inp.write_bytes(b"x")
    with pytest.raises(SlapsigError, match="holds the input"), atomic_dir(tmp_path / "data", inputs=(inp,)):
        pass
    assert inp.read_bytes() == b"x"
