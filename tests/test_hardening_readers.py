"""Readers that used to accept damaged files silently: a WAV at 4.29e9 Hz, an
MDF with a zeroed data block, values that overflow once calibrated."""

from __future__ import annotations

import re
import struct
import warnings

import numpy as np
import pytest
from io_helpers import write_tdms

import slapsig
from slapsig.cli import main
from slapsig.errors import ChannelError, DataWarning, FileFormatError
from slapsig.io import quality


def _wav(path, fs_header: int):
    from scipy.io import wavfile

    # 8-bit mono: one byte per frame, so that the header's byte rate can agree with any sample rate
    wavfile.write(path, 48000, (128 + np.sin(np.arange(4800) / 10) * 100).astype(np.uint8))
    data = bytearray(path.read_bytes())
    data[24:32] = struct.pack("<II", fs_header, fs_header)  # the fmt chunk's sample rate and byte rate
    path.write_bytes(bytes(data))
    return path


def test_a_wav_with_an_impossible_sample_rate_is_refused(tmp_path):
    p = _wav(tmp_path / "x.wav", 4294967295)
    with pytest.raises(FileFormatError, match=r"x.wav: no channel .*sample rate 4.295e\+09 Hz is not a rate a DAQ"):
        slapsig.read(p)
    with pytest.raises(ChannelError, match=r"source 1 in .*cannot be used: its sample rate 4.295e\+09 Hz"):
        slapsig.read(p, {"channels": {"mic": {"source": 1, "role": "other"}}})
    rec = slapsig.read(_wav(tmp_path / "ok.wav", 48000), {"channels": {"mic": {"source": 1, "role": "other"}}})
    assert rec["mic"].fs == 48000.0


def _zero_first_data_block(path) -> None:
    """Overwrite the first ##DT block of an MDF4 file (header and samples) with zeros."""
    data = bytearray(path.read_bytes())
    off = re.search(rb"##DT", data).start()
    length = struct.unpack("<Q", data[off + 8 : off + 16])[0]
    data[off : off + length] = bytes(length)
    path.write_bytes(bytes(data))


@pytest.fixture
def damaged_mdf(tmp_path):
    asammdf = pytest.importorskip("asammdf", reason="asammdf (extra slapsig[mdf]) is not installed")
    m = asammdf.MDF(version="4.10")
    t = np.arange(1000) / 1000.0
    m.append([asammdf.Signal(np.sin(t), t, name=f"a{k}", unit="V") for k in range(3)], comment="fast")
    m.append([asammdf.Signal(np.cos(t[::10]), t[::10], name="slow", unit="V")], comment="slow")
    p = tmp_path / "rec.mf4"
    m.save(p, overwrite=True)
    m.close()
    _zero_first_data_block(p)
    return p


def test_an_mdf_with_a_zeroed_data_block_names_the_lost_channels(damaged_mdf):
    cm = {"channels": {"s": {"source": "slow", "role": "other"}}}
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        rec = slapsig.read(damaged_mdf, cm)  # a map that asks only for the channel that survived
    assert rec.names == ["s"]
    lost = [str(m.message) for m in w if issubclass(m.category, DataWarning)]
    assert len(lost) == 1
    assert "3 channels lost to a damaged file ('0/a0', '0/a1', '0/a2')" in lost[0]
    assert "declares 1000 records but 0 time stamps can be read" in lost[0] and "data block is damaged" in lost[0]
    # resampling cannot make up time stamps that are garbage
    with pytest.raises(ChannelError, match=r"source 'a0' .*cannot be used: its group declares 1000 records"):
        slapsig.read(damaged_mdf, {"channels": {"a": {"source": "a0", "role": "other"}}}, resample_hz=1000.0)


def _huge(tmp_path):
    x = np.zeros(200)
    x[50] = 1e308  # a garbled float64 sample; times a sensitivity's scale it is beyond the float range
    props = {"wf_increment": 1e-3, "unit_string": "V"}
    return write_tdms(tmp_path / "h.tdms", {"G": {"acc": (x, props)}})


CAL = {"channels": {"acc": {"source": "acc", "role": "acceleration", "sensitivity": 1.0, "sensitivity_unit": "mV/g"}}}


def test_values_that_overflow_once_calibrated_are_non_finite_samples_not_numpy_warnings(tmp_path):
    p = _huge(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.raises(ChannelError, match=r"channel 'acc'.*1 non-finite sample \(NaN/inf, or beyond the float"):
            slapsig.read(p, CAL)
        rec = slapsig.read(p, CAL, nonfinite="keep")
        q = quality(rec["acc"])
        assert q.n_nan == 1 and q.max == 0.0
        rec = slapsig.read(p, CAL, nonfinite="interpolate", max_gap=1)
        assert np.isfinite(rec["acc"].data).all()


def test_info_on_overflowing_values_prints_no_numpy_warning(tmp_path, capsys):
    p = _huge(tmp_path)
    (tmp_path / "m.toml").write_text(
        '[channels.acc]\nsource = "acc"\nrole = "acceleration"\nsensitivity = 1.0\nsensitivity_unit = "mV/g"\n'
    )
    assert main(["info", str(p), "--channels", str(tmp_path / "m.toml")]) == 0
    captured = capsys.readouterr()
    assert "overflow" not in captured.err and "RuntimeWarning" not in captured.err
    assert re.search(r"acc +acceleration .* 0 +1 ", captured.out)  # one NaN/inf sample in the table


def test_the_real_mdf4_with_a_zeroed_data_block_says_what_it_lost(tmp_path):
    from conftest import real_file

    pytest.importorskip("asammdf", reason="asammdf (extra slapsig[mdf]) is not installed")
    p = tmp_path / "demo.mf4"
    p.write_bytes(real_file("mdf", "ASAP2_Demo_V171.mf4").read_bytes())
    _zero_first_data_block(p)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        rec = slapsig.read(p)
    lost = [str(m.message) for m in w if "lost to a damaged file" in str(m.message)]
    assert len(rec) == 14 and len(lost) == 1
    assert lost[0].startswith("demo.mf4: 23 channels lost to a damaged file ('Engine_1/ASAM.M.SCALAR")
    assert "declares 12402 records but 6702 time stamps can be read" in lost[0]
