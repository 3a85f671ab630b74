import warnings
import wave

import numpy as np
import pytest
from scipy.io import wavfile

import slapsig
from slapsig.errors import ChannelMapError, FileFormatError
from slapsig.io import quality


def _write24(path, codes, fs, n_ch=1):
    codes = np.asarray(codes, dtype=np.int64).reshape(-1, n_ch)
    b = b"".join(int(v & 0xFFFFFF).to_bytes(3, "little") for v in codes.ravel())
    with wave.open(str(path), "wb") as w:
        w.setnchannels(n_ch)
        w.setsampwidth(3)
        w.setframerate(fs)
        w.writeframes(b)
    return path


def test_int16_stereo_calibrated_by_map(tmp_path):
    codes = np.array([[0, 100], [16384, -16384], [-32768, 32767], [8192, 0]], dtype=np.int16)
    p = tmp_path / "s.wav"
    wavfile.write(p, 48000, codes)
    cm = {
        "channels": {
            "acc_ts": {
                "source": 1,
                "role": "acceleration",
                "side": "TS",
                "full_scale": 2.0,
                "sensitivity": 100,
                "sensitivity_unit": "mV/g",
            },
            "mic": {
                "source": "2",
                "role": "sound_pressure",
                "full_scale": 10.0,
                "sensitivity": 50,
                "sensitivity_unit": "mV/Pa",
            },
        }
    }
    rec = slapsig.read(p, cm)
    a = rec["acc_ts"]
    assert a.fs == 48000.0 and a.unit == "m/s^2"
    # code / 32768 * 2 V / (0.1 V/g) * g
    np.testing.assert_allclose(a.data, codes[:, 0] / 32768 * 2.0 / 0.1 * 9.80665, rtol=1e-12)
    np.testing.assert_allclose(rec["mic"].data, codes[:, 1] / 32768 * 10.0 / 0.05, rtol=1e-12)
    assert "full scale = 2 V" in a.info.calibration.description


def test_int24_float32_uint8_int32_normalisation(tmp_path):
    p24 = _write24(tmp_path / "a.wav", [0, 2**22, -(2**23), 2**23 - 1, 1], 8000)
    p32 = tmp_path / "b.wav"
    wavfile.write(p32, 8000, np.array([0, 2**30, -(2**31)], dtype=np.int32))
    pf = tmp_path / "c.wav"
    x = np.random.default_rng(0).uniform(-1, 1, size=(50, 3)).astype(np.float32)
    wavfile.write(pf, 8000, x)
    pu = tmp_path / "d.wav"
    wavfile.write(pu, 8000, np.array([0, 128, 255, 192], dtype=np.uint8))
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        r24, r32, rf, ru = (slapsig.read(q) for q in (p24, p32, pf, pu))
    assert any("WAV samples carry no units" in str(m.message) for m in w)
    c = r24["ch1"]
    assert (c.role, c.unit) == ("other", "FS")
    np.testing.assert_allclose(c.data, np.array([0, 2**22, -(2**23), 2**23 - 1, 1]) / 2**23, rtol=1e-12)
    np.testing.assert_allclose(r32["ch1"].data, [0, 0.5, -1.0])
    assert rf.names == ["ch1", "ch2", "ch3"]
    np.testing.assert_array_equal(rf["ch3"].data, x[:, 2].astype(np.float64))
    np.testing.assert_allclose(ru["ch1"].data, [-1.0, 0.0, 127 / 128, 0.5])


def test_full_scale_clipping_is_flagged(tmp_path):
    codes = (np.sin(np.linspace(0, 20, 2000)) * 40000).clip(-32768, 32767).astype(np.int16)
    p = tmp_path / "clip.wav"
    wavfile.write(p, 10000, codes)
    rec = slapsig.read(
        p, {"channels": {"a": {"source": 1, "role": "acceleration", "sensitivity": 1, "sensitivity_unit": "V/(m/s^2)"}}}
    )
    q = quality(rec["a"])
    n_expected = int(np.sum(codes == 32767) + np.sum(codes == -32768))
    assert q.n_clipped == n_expected and q.n_clipped > 100
    assert q.daq_range == pytest.approx((-1.0, 32767 / 32768))


@pytest.mark.filterwarnings("ignore::scipy.io.wavfile.WavFileWarning")
def test_bad_wav(tmp_path):
    g = tmp_path / "g.wav"
    g.write_bytes(b"RIFF....WAVEjunkjunkjunk" * 3)
    with pytest.raises(FileFormatError, match=r"g.wav: not a readable WAV file"):
        slapsig.read(g)
    p = tmp_path / "ok.wav"
    wavfile.write(p, 1000, np.zeros(100, dtype=np.int16))
    t = tmp_path / "t.wav"
    t.write_bytes(p.read_bytes()[:30])
    with pytest.raises(FileFormatError, match=r"t.wav: not a readable WAV file"):
        slapsig.read(t)
    with pytest.raises(ChannelMapError, match=r"WAV samples are fractions of digital full scale"):
        slapsig.read(p, {"channels": {"a": {"source": 1, "role": "acceleration"}}})
    with pytest.raises(ChannelMapError, match=r"source = 3 is not a channel.*available: '1'"):
        slapsig.read(p, {"channels": {"a": {"source": 3, "role": "other"}}})
