import sys
import warnings

import numpy as np
import pytest
from conftest import real_file
from io_helpers import read_quietly

import slapsig
from slapsig.errors import ChannelError, FileFormatError, MissingDependencyError

asammdf = pytest.importorskip("asammdf", reason="asammdf (extra slapsig[mdf]) is not installed")


@pytest.fixture
def mdf_file(tmp_path):
    from asammdf import MDF, Signal

    m = MDF(version="4.10")
    t_fast = 0.5 + np.arange(2000) / 1000.0
    acc = np.sin(2 * np.pi * 5 * t_fast)
    m.append(
        [Signal(acc, t_fast, name="acc_ts", unit="g"), Signal(acc * 2, t_fast, name="force", unit="kN")], comment="fast"
    )
    t_slow = 0.5 + np.arange(20) * 0.1
    m.append(
        [
            Signal(np.arange(20.0), t_slow, name="speed", unit="rpm"),
            Signal(np.arange(20.0), t_slow, name="force", unit="N"),
        ],
        comment="slow",
    )
    t_bad = np.cumsum(np.r_[0.0, np.full(9, 0.01), 0.05, np.full(9, 0.01)])
    m.append([Signal(np.arange(20.0), t_bad, name="jittery", unit="V")], comment="bad")
    p = tmp_path / "rec.mf4"
    m.save(p, overwrite=True)
    m.close()
    return p, t_fast, acc


def test_groups_rates_values(mdf_file):
    p, t_fast, acc = mdf_file
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        rec = slapsig.read(p)
    assert any("'2/jittery' skipped: its group is not uniformly sampled" in str(m.message) for m in w)
    a = rec["acc_ts"]
    assert a.fs == 1000.0 and a.t0 == pytest.approx(0.5) and a.role == "acceleration"
    np.testing.assert_allclose(a.data, acc * 9.80665, rtol=1e-12)
    np.testing.assert_allclose(a.read(1500, 1510), acc[1500:1510] * 9.80665, rtol=1e-12)
    # "force" exists in two groups: sources carry the group
    assert {"0/force", "1/force"} <= set(rec.names)
    assert rec["0/force"].role == "force"
    np.testing.assert_allclose(rec["0/force"].data, acc * 2000.0, rtol=1e-12)
    assert rec["1/force"].fs == pytest.approx(10.0)
    assert rec["speed"].unit == "rpm" and rec["speed"].n == 20


def test_nonuniform_group_resampled_on_request(mdf_file):
    p, _, _ = mdf_file
    with pytest.raises(ChannelError, match=r"source 'jittery'.*not uniformly sampled.*resample_hz"):
        read_quietly(p, {"channels": {"j": {"source": "jittery", "role": "other"}}})
    rec = read_quietly(p, {"channels": {"j": {"source": "jittery", "role": "other"}}}, resample_hz=100.0)
    j = rec["j"]
    assert j.fs == 100.0 and j.n == 24  # 0 .. 0.23 s
    t_bad = np.cumsum(np.r_[0.0, np.full(9, 0.01), 0.05, np.full(9, 0.01)])
    np.testing.assert_allclose(j.data, np.interp(np.arange(24) / 100.0, t_bad, np.arange(20.0)))


def test_garbage_and_missing_dependency(tmp_path, monkeypatch):
    g = tmp_path / "g.mf4"
    g.write_bytes(b"not an mdf file" * 50)
    with pytest.raises(FileFormatError, match=r"g.mf4: not a readable MDF file \(asammdf: .*not a valid ASAM MDF"):
        slapsig.read(g)
    import slapsig.io.mdf as mdfmod
    from slapsig.io.raw import OpenFiles

    monkeypatch.setitem(sys.modules, "asammdf", None)
    monkeypatch.setattr(mdfmod, "_files", OpenFiles(mdfmod._open_mdf))  # nothing open from before
    with pytest.raises(MissingDependencyError, match=r"pip install 'slapsig\[mdf\]'"):
        slapsig.read(g)


@pytest.mark.real
def test_real_mdf4_rasters_and_value_tables():
    path = real_file("mdf", "ASAP2_Demo_V171.mf4")
    # a hyperbolic conversion divides by zero: the default refuses, naming channel and time
    with pytest.raises(ChannelError, match=r"'ASAM.M.SCALAR.UBYTE.HYPERBOLIC'.*50 non-finite.*t = 2.133"):
        read_quietly(path)
    rec = read_quietly(path, nonfinite="keep")
    from slapsig.io import quality

    assert quality(rec["ASAM.M.SCALAR.UBYTE.HYPERBOLIC"]).n_nan == 50
    from asammdf import MDF

    m = MDF(path)
    rates = sorted({round(c.fs, 3) for c in rec})
    assert {10.0, 100.0, 1000.0} <= set(rates)
    skipped = rec.meta.extra["skipped"]
    assert len(rec) + len(skipped) == 45 - 7  # 45 channels, 7 of them time masters
    assert all("text" in why for why in skipped.values())
    c = rec["ASAM.M.SCALAR.UBYTE.FORM_X_PLUS_4"]
    assert c.fs == 100.0 and c.n == 1240 and c.unit == "rpm"
    phys = m.get("ASAM.M.SCALAR.UBYTE.FORM_X_PLUS_4").samples
    raw = m.get("ASAM.M.SCALAR.UBYTE.FORM_X_PLUS_4", raw=True).samples
    np.testing.assert_allclose(c.data, phys)
    np.testing.assert_allclose(c.data, raw.astype(float) + 4.0)  # the conversion x + 4
    assert c.t0 == pytest.approx(m.get_master(1)[0])
    rec_raw = read_quietly(path, text_channels="raw", nonfinite="keep")
    v = rec_raw["ASAM.M.SCALAR.UBYTE.VTAB_RANGE_DEFAULT_VALUE"]
    np.testing.assert_array_equal(v.data, m.get("ASAM.M.SCALAR.UBYTE.VTAB_RANGE_DEFAULT_VALUE", raw=True).samples)
    m.close()
