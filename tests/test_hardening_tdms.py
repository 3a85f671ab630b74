"""TDMS files that npTDMS trips over, or that lose data without saying so."""

from __future__ import annotations

import struct
import warnings

import numpy as np
import pytest
from io_helpers import write_tdms

import slapsig
from slapsig.errors import DataWarning, FileFormatError


def _segment_ends(data: bytes) -> list[int]:
    """Byte offsets where the segments of a TDMS file end (lead-in: 'TDSm', toc, version, next offset)."""
    pos, ends = 0, []
    while pos < len(data):
        assert data[pos : pos + 4] == b"TDSm"
        pos += 28 + struct.unpack("<Q", data[pos + 12 : pos + 20])[0]
        ends.append(pos)
    return ends


def _read(path, **kw):
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        rec = slapsig.read(path, **kw)
    return rec, [str(m.message) for m in w if issubclass(m.category, DataWarning)]


def test_a_garbled_scaling_skips_the_channel_with_the_reason(tmp_path):
    # a flipped byte in a scaling property: the scale refers to a DAQmx scaler the file does not hold,
    # and npTDMS raises KeyError from ch.dtype
    good = {"wf_increment": 1e-3}
    bad = {
        "wf_increment": 1e-3,
        "NI_Number_Of_Scales": 2,
        "NI_Scale[1]_Scale_Type": "Linear",
        "NI_Scale[1]_Linear_Slope": 2.0,
        "NI_Scale[1]_Linear_Y_Intercept": 0.0,
        "NI_Scale[1]_Linear_Input_Source": 0,
    }
    path = write_tdms(tmp_path / "s.tdms", {"G": {"ok": (np.arange(50.0), good), "bad": (np.arange(50.0), bad)}})
    rec, notes = _read(path)
    assert rec.names == ["ok"]
    assert any("lost to a damaged file ('G/bad'): npTDMS cannot read its values (KeyError" in n for n in notes)
    with pytest.raises(slapsig.errors.ChannelError, match=r"'G/bad'.*cannot be used: npTDMS cannot"):
        slapsig.read(path, {"channels": {"b": {"source": "G/bad", "role": "other"}}})


def test_an_unsupported_scale_type_is_not_read_unscaled(tmp_path):
    props = {"wf_increment": 1e-3, "NI_Number_Of_Scales": 1, "NI_Scale[0]_Scale_Type": "Lineas"}
    path = write_tdms(
        tmp_path / "s.tdms", {"G": {"ok": (np.arange(50.0), {"wf_increment": 1e-3}), "x": (np.ones(50), props)}}
    )
    rec, notes = _read(path)
    assert rec.names == ["ok"]
    assert any("'G/x' skipped: its scaling cannot be applied" in n and "Lineas" in n for n in notes)


@pytest.mark.parametrize(
    "props",
    [
        {"NI_Number_Of_Scales": 2**30},  # npTDMS would build a list of 2^30 scalings
        {"NI_Scale[99999999]_Scale_Type": "Linear"},
    ],
)
def test_a_corrupt_scaling_count_is_refused_not_looped_over(tmp_path, props):
    path = write_tdms(
        tmp_path / "n.tdms",
        {"G": {"ok": (np.arange(50.0), {"wf_increment": 1e-3}), "x": (np.ones(50), {"wf_increment": 1e-3, **props})}},
    )
    rec, notes = _read(path)
    assert rec.names == ["ok"] and any("damaged file ('G/x')" in n and "scaling" in n for n in notes)


def _per_channel_segments(path, n_rounds: int = 2, n: int = 100, index_file: bool = False):
    """Three channels written channel by channel, ``n_rounds`` segments each (as a DAQ loop writes them)."""
    from nptdms import ChannelObject, TdmsWriter

    with TdmsWriter(str(path), index_file=index_file) as w:
        for k in range(n_rounds):
            for j in range(3):
                props = {"wf_increment": 1e-3} if k == 0 else {}
                w.write_segment([ChannelObject("G", f"c{j}", np.arange(n) + k * n, properties=props)])
    return path


def test_a_file_cut_at_a_segment_boundary_warns_of_the_short_channels(tmp_path):
    path = _per_channel_segments(tmp_path / "full.tdms")
    data = path.read_bytes()
    cut = tmp_path / "cut.tdms"
    cut.write_bytes(data[: _segment_ends(data)[3]])  # c0 has both its segments, c1 and c2 one each
    rec, notes = _read(cut)
    assert [c.n for c in rec] == [200, 100, 100]
    assert any("'G/c1' (100), 'G/c2' (100) hold fewer samples" in n and "truncated" in n for n in notes)
    rec, notes = _read(path)  # the whole file: no warning
    assert [c.n for c in rec] == [200, 200, 200] and not notes


def test_channels_lost_at_a_segment_boundary_are_found_through_the_index_file(tmp_path):
    # cut after the first channel's segment: the data file alone is a valid TDMS file of one channel;
    # the .tdms_index a DAQ writes beside it still lists all three, and the cut is refused
    path = _per_channel_segments(tmp_path / "run.tdms", n_rounds=1, index_file=True)
    data = path.read_bytes()
    path.write_bytes(data[: _segment_ends(data)[0]])
    with pytest.raises(FileFormatError, match=r"run.tdms: truncated TDMS file.*--allow-truncated"):
        slapsig.read(path)
    rec, _ = _read(path, allow_truncated=True)
    assert rec.names == ["c0"]
