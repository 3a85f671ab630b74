import sys
import warnings

import numpy as np
import pytest
from conftest import real_file
from io_helpers import read_quietly

import slapsig
from slapsig.errors import FileFormatError, MissingDependencyError

pyuff = pytest.importorskip("pyuff", reason="pyuff (extra slapsig[uff]) is not installed")


def _record(name, data, inc, func_type=1, unit="m/s^2", binary=0):
    """A complete dataset-58 dict (the fields pyuff writes)."""
    complex_ = np.iscomplexobj(data)
    return {
        "type": 58,
        "binary": binary,
        "id1": name,
        "id2": "NONE",
        "id3": "NONE",
        "id4": "NONE",
        "id5": "NONE",
        "func_type": func_type,
        "func_id": 0,
        "ver_num": 0,
        "load_case_id": 0,
        "rsp_ent_name": name,
        "rsp_node": 1,
        "rsp_dir": 3,
        "ref_ent_name": "NONE",
        "ref_node": 0,
        "ref_dir": 0,
        "ord_data_type": 6 if complex_ else 4,
        "num_pts": len(data),
        "abscissa_spacing": 1,
        "abscissa_min": 0.0,
        "abscissa_inc": inc,
        "z_axis_value": 0.0,
        "abscissa_spec_data_type": 17 if func_type == 1 else 18,
        "abscissa_len_unit_exp": 0,
        "abscissa_force_unit_exp": 0,
        "abscissa_temp_unit_exp": 0,
        "abscissa_axis_lab": "time" if func_type == 1 else "frequency",
        "abscissa_axis_units_lab": "s" if func_type == 1 else "Hz",
        "ordinate_spec_data_type": 12,
        "ordinate_len_unit_exp": 0,
        "ordinate_force_unit_exp": 0,
        "ordinate_temp_unit_exp": 0,
        "ordinate_axis_lab": "y",
        "ordinate_axis_units_lab": unit,
        "orddenom_spec_data_type": 0,
        "orddenom_len_unit_exp": 0,
        "orddenom_force_unit_exp": 0,
        "orddenom_temp_unit_exp": 0,
        "orddenom_axis_lab": "NONE",
        "orddenom_axis_units_lab": "NONE",
        "z_axis_spec_data_type": 0,
        "z_axis_len_unit_exp": 0,
        "z_axis_force_unit_exp": 0,
        "z_axis_temp_unit_exp": 0,
        "z_axis_axis_lab": "NONE",
        "z_axis_axis_units_lab": "NONE",
        "data": np.asarray(data),
        "x": np.arange(len(data)) * inc,
    }


def test_written_records(tmp_path):
    binary = 0  # pyuff 2.5 writes no data for binary 58b sets; the real 58b file is tested below
    fs = 2048.0
    acc = np.sin(np.arange(512) / 10.0)
    force = np.cos(np.arange(256) / 7.0)
    frf = (np.arange(64) + 1j * np.arange(64)) / 10.0
    p = tmp_path / ("r.uff" if not binary else "rb.uff")
    u = pyuff.UFF(str(p))
    u.write_sets(
        [
            _record("Accel TS", acc, 1 / fs, binary=binary),
            _record("Hammer", force, 1 / 1024.0, unit="N", binary=binary),
            _record("FRF", frf, 1.0, func_type=4, binary=binary),
        ],
        mode="overwrite",
    )
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        rec = slapsig.read(p)
    assert any("'FRF (3)' skipped: it is a frequency response function record" in str(m.message) for m in w)
    a = rec["Accel TS"]
    assert a.fs == 2048.0 and a.n == 512 and (a.role, a.side, a.unit) == ("acceleration", "TS", "m/s^2")
    np.testing.assert_allclose(a.data, acc, rtol=1e-12 if binary else 1e-5, atol=0 if binary else 1e-6)
    h = rec["Hammer"]
    assert h.fs == 1024.0 and h.role == "force"
    np.testing.assert_allclose(h.data, force, rtol=1e-12 if binary else 1e-5, atol=0 if binary else 1e-6)


def test_bad_uff(tmp_path, monkeypatch):
    g = tmp_path / "g.uff"
    g.write_text("this is not a universal file\n" * 5)
    with pytest.raises(FileFormatError, match=r"g.uff: (not a readable UFF file|no UFF datasets)"):
        slapsig.read(g)
    monkeypatch.setitem(sys.modules, "pyuff", None)
    with pytest.raises(MissingDependencyError, match=r"pip install 'slapsig\[uff\]'"):
        slapsig.read(g)


@pytest.mark.real
def test_real_ascii_and_binary_records_agree():
    a = read_quietly(real_file("uff", "Sample_UFF58_ascii.uff"))
    b = read_quietly(real_file("uff", "Sample_UFF58b_bin.uff"))
    ma, mb = a["Mic 01"], b["Mic 01"]
    for m in (ma, mb):
        assert m.fs == 65536.0 and m.n == 79292 and m.duration == pytest.approx(1.21, abs=0.001)
        assert (m.role, m.unit) == ("sound_pressure", "Pa")
    # the ASCII file prints 6 significant digits: agreement to that precision
    np.testing.assert_allclose(ma.data, mb.data, rtol=5e-6, atol=1e-9)
    assert np.abs(ma.data - mb.data).max() < 1e-6
    # the impulsive events start after about 0.53 s
    x = mb.data
    first = np.flatnonzero(np.abs(x - np.median(x)) > 0.5 * np.abs(x - np.median(x)).max())[0] / mb.fs
    assert 0.5 < first < 0.56


@pytest.mark.real
def test_real_frf_text_is_not_a_recording():
    with pytest.raises(FileFormatError, match=r"meas_point_1.txt: .*complex"):
        slapsig.read(real_file("uff", "meas_point_1.txt"))
