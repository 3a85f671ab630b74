import pickle
import warnings

import numpy as np
import pytest
from conftest import real_file
from io_helpers import read_quietly, write_tdms

import slapsig
from slapsig.errors import ChannelError, FileFormatError
from slapsig.io import tdms as tdms_mod
from slapsig.io.tdms import TdmsSource, read_tdms


@pytest.fixture
def two_groups(tmp_path):
    x = np.arange(1000, dtype=np.float64) * 0.001
    y = np.linspace(-1, 1, 250).astype(np.float32)
    start = np.datetime64("2024-01-01T12:00:00.000000")
    groups = {
        "Fast": {
            "a": (x, {"wf_increment": 1 / 51200, "wf_start_offset": 0.25, "unit_string": "g", "wf_start_time": start}),
            "dup": (x[:100], {"wf_increment": 0.001, "wf_start_time": start}),
        },
        "Slow": {
            "b": (y, {"wf_increment": 0.004, "unit_string": "bar", "wf_start_time": start + np.timedelta64(2, "s")}),
            "dup": (x[:50], {"wf_increment": 0.01}),
            "one": (np.ones(1), {"wf_increment": 60.0}),
            "notime": (np.ones(20), {}),
        },
    }
    return write_tdms(tmp_path / "two.tdms", groups, file_props={"author": "test", "speed_rpm": 1234.0}), x, y


def test_exact_values_rates_offsets_groups(two_groups):
    path, x, y = two_groups
    with pytest.warns(UserWarning) as w:
        rec = slapsig.read(path)
    msgs = " | ".join(str(m.message) for m in w)
    assert "'Slow/one' skipped: it holds 1 sample" in msgs
    assert "'Slow/notime' skipped: it has no valid wf_increment" in msgs
    assert rec.names == ["a", "Fast/dup", "b", "Slow/dup"]
    a = rec["a"]
    assert a.fs == 51200.0 and a.t0 == pytest.approx(0.25)
    assert a.role == "acceleration" and a.unit == "m/s^2"
    np.testing.assert_allclose(a.data, x * 9.80665, rtol=1e-15)
    b = rec["b"]
    assert b.fs == 250.0 and b.t0 == pytest.approx(2.0)  # wf_start_time 2 s after the earliest
    assert b.role == "cylinder_pressure"
    np.testing.assert_allclose(b.data, y.astype(np.float64) * 1e5, rtol=1e-7)
    assert rec["Slow/dup"].fs == 100.0 and rec["Slow/dup"].n == 50
    assert rec.meta.speed_rpm == 1234.0 and rec.meta.extra["file_properties"]["author"] == "test"
    assert rec.meta.extra["channel_properties"]["a"]["wf_start_time"].startswith("2024-01-01T12:00:00")
    assert set(rec.meta.extra["skipped"]) == {"Slow/one", "Slow/notime"}
    assert len(rec.meta.sha256) == 64 and rec.meta.source_file == str(path)
    import hashlib

    assert rec.meta.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()


def test_map_sources_group_and_bare_names(two_groups):
    path, x, _ = two_groups
    rec = slapsig.read(
        path,
        {
            "channels": {
                "acc": {"source": "a", "role": "acceleration", "side": "ATS"},
                "d": {"source": "Slow/dup", "role": "other"},
            }
        },
    )
    assert rec.names == ["acc", "d"] and rec["acc"].side == "ATS"
    assert sorted(rec.meta.extra["unmapped"]) == ["Fast/dup", "Slow/b"]
    from slapsig.errors import ChannelMapError

    with pytest.raises(ChannelMapError, match=r"source = 'dup' matches several channels.*'Fast/dup', 'Slow/dup'"):
        slapsig.read(path, {"channels": {"d": {"source": "dup", "role": "other"}}})
    with pytest.raises(ChannelError, match=r"source 'notime'.*no valid wf_increment"):
        slapsig.read(path, {"channels": {"d": {"source": "notime", "role": "other"}}})


def test_lazy_reading_reads_slices_only(tmp_path, monkeypatch):
    n = 200_000
    x = np.sin(np.arange(n) * 0.01).astype(np.float64)
    path = write_tdms(
        tmp_path / "big.tdms", {"G": {"acc_ts": (x, {"wf_increment": 1e-4, "unit_string": "m/s^2"})}}, segments=7
    )
    from nptdms import TdmsFile

    def no_full_read(*a, **k):
        raise AssertionError("lazy reading must not load the whole file")

    monkeypatch.setattr(TdmsFile, "read", staticmethod(no_full_read))
    monkeypatch.setattr(tdms_mod, "LAZY_BYTES", 1000)  # this file counts as big
    calls = []
    orig = TdmsSource.read

    def spy(self, start, stop):
        calls.append((start, stop))
        return orig(self, start, stop)

    monkeypatch.setattr(TdmsSource, "read", spy)
    rec = read_quietly(path)
    ch = rec["acc_ts"]
    assert isinstance(ch.source, TdmsSource) and ch.n == n
    # a slice across segment boundaries (segments are ~28571 samples)
    np.testing.assert_array_equal(ch.read(28_000, 60_000), x[28_000:60_000])
    assert calls[-1] == (28_000, 60_000)
    c = ch.crop(10.0, 10.5)
    np.testing.assert_array_equal(c.data, x[100_000:105_000])
    blocks = list(ch.iter_blocks(65_536))
    assert all(len(b) <= 65_536 for _, b in blocks)
    np.testing.assert_array_equal(np.concatenate([b for _, b in blocks]), x)
    # the source pickles without the open file (for parallel batch work)
    src2 = pickle.loads(pickle.dumps(ch.source))
    np.testing.assert_array_equal(src2.read(5, 9), x[5:9])


def test_large_one_segment_file_is_read_lazily_with_bounded_memory(tmp_path, monkeypatch):
    # 16 MB of samples written in ONE segment: npTDMS reads a whole chunk for any slice of it,
    # so the slices must be read at their byte offsets
    import tracemalloc

    from slapsig.io import raw as raw_mod

    n = 2_000_000
    x = np.sin(np.arange(n) * 1e-3)
    y = (np.arange(n) % 1000).astype(np.int16)
    path = write_tdms(
        tmp_path / "big.tdms",
        {"G": {"acc_ts": (x, {"wf_increment": 1e-5, "unit_string": "m/s^2"}), "code": (y, {"wf_increment": 1e-5})}},
    )
    assert path.stat().st_size > x.nbytes + y.nbytes
    monkeypatch.setattr(tdms_mod, "LAZY_BYTES", 8 * 2**20)  # this file counts as large by default
    monkeypatch.setattr(raw_mod, "BLOCK", 1 << 16)  # the NaN check's blocks
    tracemalloc.start()
    try:
        rec = read_quietly(path)  # reads metadata, and every sample once for the NaN check
        peak_open = tracemalloc.get_traced_memory()[1]
        tracemalloc.reset_peak()
        ch = rec["acc_ts"]
        part = ch.read(1_234_567, 1_244_567)
        peak_slice = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert isinstance(ch.source, TdmsSource) and "data" not in ch.__dict__
    np.testing.assert_array_equal(part, x[1_234_567:1_244_567])
    # bounded by the blocks (0.5 MB), the 1 MB chunks of the sha256 and the metadata: ~2.1 MB measured,
    # where reading through npTDMS's chunks held the whole channel (> 16 MB)
    assert peak_open < 0.2 * x.nbytes, peak_open
    assert peak_slice < 0.05 * x.nbytes, peak_slice  # ~0.7 MB measured: the slice and its bookkeeping
    np.testing.assert_array_equal(rec["code"].read(1999_990, 2_000_000), y[-10:])
    assert rec["code"].read(5, 8).dtype == np.float64  # calibrated samples are float64
    np.testing.assert_array_equal(rec["acc_ts"].crop(10.0, 10.001).data, x[1_000_000:1_000_100])


def test_direct_slices_equal_nptdms_across_segments_types_and_scaling(tmp_path):
    from nptdms import ChannelObject, RootObject, TdmsFile, TdmsWriter

    rng = np.random.default_rng(0)
    a = rng.normal(size=30000)
    b = (rng.normal(size=7000) * 1000).astype(np.int16)
    c = rng.normal(size=5000).astype(np.float32)
    lin = {
        "NI_Number_Of_Scales": 1,
        "NI_Scale[0]_Scale_Type": "Linear",
        "NI_Scaling_Status": "unscaled",
        "NI_Scale[0]_Linear_Slope": 2.0,
        "NI_Scale[0]_Linear_Y_Intercept": 0.5,
    }
    inc = {"wf_increment": 1e-3}
    path = tmp_path / "mix.tdms"
    with TdmsWriter(str(path)) as w:  # segments with different channel sets and orders
        w.write_segment(
            [
                RootObject({}),
                ChannelObject("G", "a", a[:10000], inc),
                ChannelObject("G", "b", b[:3000], inc),
                ChannelObject("H", "c", c[:2500], inc),
                ChannelObject("H", "s", b[:100], {**inc, **lin}),
            ]
        )
        w.write_segment([ChannelObject("G", "a", a[10000:20000])])
        w.write_segment(
            [
                ChannelObject("H", "c", c[2500:]),
                ChannelObject("G", "b", b[3000:]),
                ChannelObject("G", "a", a[20000:]),
                ChannelObject("H", "s", b[100:200]),
            ]
        )
    ref = {
        k: v[:] for k, v in ((f"{g.name}/{ch.name}", ch) for g in TdmsFile.read(path).groups() for ch in g.channels())
    }
    np.testing.assert_array_equal(ref["H/s"], b[:200] * 2.0 + 0.5)  # npTDMS applies the scaling
    assert tdms_mod._layout(tdms_mod._files.get(path), "H", "s") is None  # so scaled channels go through it
    lay = tdms_mod._layout(tdms_mod._files.get(path), "G", "a")
    assert lay.first.tolist() == [0, 10000, 20000] and lay.dtype == np.dtype("<f8")
    for src, arr in ref.items():
        g, name = src.split("/")
        s = TdmsSource(str(path), g, name, arr.size)
        for _ in range(100):
            i, j = sorted(rng.integers(0, arr.size + 1, 2))
            got = s.read(i, j)
            np.testing.assert_array_equal(got, arr[i:j])
            assert j == i or got.dtype == arr.dtype


def test_lazy_file_rewritten_on_disk_is_read_afresh(tmp_path):
    from slapsig.io.raw import OpenFiles

    path = tmp_path / "r.tdms"
    write_tdms(path, {"G": {"a": (np.arange(1000.0), {"wf_increment": 1e-3})}})
    first = read_quietly(path, lazy=True)["a"]
    np.testing.assert_array_equal(first.read(10, 13), [10.0, 11.0, 12.0])
    write_tdms(path, {"G": {"a": (-np.arange(2000.0), {"wf_increment": 1e-3})}})  # new size: new handle, new layout
    again = read_quietly(path, lazy=True)["a"]
    assert again.n == 2000
    np.testing.assert_array_equal(again.read(1990, 1993), [-1990.0, -1991.0, -1992.0])
    # the cache keeps `limit` files open, least recently used first out, with what was derived from them
    closed = []

    class Handle:
        def __init__(self, p):
            self.p = p

        def close(self):
            closed.append(self.p)

    files = OpenFiles(Handle, limit=2)
    names = []
    for k in range(3):
        (tmp_path / f"f{k}").write_bytes(b"x")
        names.append(str(tmp_path / f"f{k}"))
    files.memo(names[0])["layout"] = 1
    h0 = files.get(names[0])
    assert files.get(names[0]) is h0 and files.memo(names[0]) == {"layout": 1}
    files.get(names[1])
    files.get(names[2])  # a third file: the least recently used one is closed
    assert closed == [names[0]]
    assert files.memo(names[0]) == {} and closed == [names[0], names[1]]  # reopened afresh, evicting f1
    assert files.get(names[0]) is not h0
    files.close_all()
    assert sorted(closed) == sorted([names[0], names[1], names[2], names[0]])


def test_lazy_false_loads(two_groups):
    path, x, _ = two_groups
    raw = read_tdms(path, lazy=False)
    assert not isinstance(raw.channels[0].data, TdmsSource)
    raw2 = read_tdms(path, lazy=True)
    assert isinstance(raw2.channels[0].data, TdmsSource)
    np.testing.assert_array_equal(raw2.channels[0].data.read(0, 1000), raw.channels[0].data.read(0, 1000))


@pytest.mark.parametrize("lazy", [False, True])
def test_selecting_cropping_and_dataframes_never_change_the_original(tmp_path, lazy):
    x = np.arange(1000.0)
    y = -np.arange(1000.0)
    path = write_tdms(
        tmp_path / "r.tdms",
        {
            "G": {
                "acc_ts": (x, {"wf_increment": 1e-3, "unit_string": "m/s^2"}),
                "mic_ts": (y, {"wf_increment": 1e-3, "unit_string": "Pa"}),
            }
        },
    )
    before = path.read_bytes()
    rec = read_quietly(path, lazy=lazy)
    names, history = rec.names, rec.history
    picked = rec.pick(role="acceleration")
    cropped = rec.crop(0.2, 0.3)
    df = rec.to_dataframe()
    df.iloc[:, :] = 7.0  # writing into the frame ...
    cdf = cropped.to_dataframe()
    cdf["acc_ts"] += 1.0
    assert picked.names == ["acc_ts"] and cropped["acc_ts"].n == 100
    np.testing.assert_array_equal(cdf["acc_ts"].to_numpy(), x[200:300] + 1.0)
    # ... and selecting or cropping leaves the recording, its channels and the file as they were
    assert rec.names == names and rec.history == history and len(picked.history) == len(history) + 1
    assert rec["acc_ts"].n == 1000 and rec["acc_ts"].t0 == 0.0
    np.testing.assert_array_equal(rec["acc_ts"].data, x)
    np.testing.assert_array_equal(rec["mic_ts"].data, y)
    np.testing.assert_array_equal(cropped["acc_ts"].data, x[200:300])
    np.testing.assert_allclose(df.index.to_numpy(), np.arange(1000) * 1e-3)
    assert df.attrs["units"] == {"acc_ts": "m/s^2", "mic_ts": "Pa"}
    with pytest.raises(ValueError):
        rec["acc_ts"].data[0] = 1.0  # channel samples are read-only
    assert path.read_bytes() == before


def test_garbage_truncated_empty_missing(tmp_path, two_groups):
    path, _, _ = two_groups
    g = tmp_path / "garbage.tdms"
    g.write_bytes(b"this is not a TDMS file at all" * 20)
    with pytest.raises(
        FileFormatError, match=r"garbage.tdms: not a readable TDMS file \(npTDMS: Segment does not start with b'TDSm'"
    ):
        slapsig.read(g)
    data = path.read_bytes()
    for cut, what in ((len(data) - 7, "truncated"), (30, "truncated|holds no channels")):
        t = tmp_path / f"cut{cut}.tdms"
        t.write_bytes(data[:cut])
        with pytest.raises(FileFormatError, match=rf"cut{cut}.tdms: .*({what})"):
            slapsig.read(t)
    t = tmp_path / f"cut{len(data) - 7}.tdms"
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        rec = slapsig.read(t, allow_truncated=True)
    assert any("truncated TDMS file, reading what is there" in str(m.message) for m in w)
    assert rec.names[0] == "a"
    e = tmp_path / "empty.tdms"
    e.write_bytes(b"")
    with pytest.raises(FileFormatError, match=r"empty.tdms is empty \(0 bytes\)"):
        slapsig.read(e)
    with pytest.raises(FileFormatError, match=r"missing.tdms does not exist"):
        slapsig.read(tmp_path / "missing.tdms")
    with pytest.raises(FileFormatError, match=r"unknown file type '.xyz'.*\.tdms"):
        (tmp_path / "a.xyz").write_text("1,2")
        slapsig.read(tmp_path / "a.xyz")


def test_nan_handling(tmp_path):
    x = np.arange(100, dtype=np.float64)
    x[[10, 11, 40]] = np.nan
    x[70] = np.inf
    path = write_tdms(tmp_path / "nan.tdms", {"G": {"p": (x, {"wf_increment": 0.01, "wf_start_offset": 1.0})}})
    cm = {"channels": {"v": {"source": "p", "role": "other"}}}
    with pytest.raises(
        ChannelError, match=r"channel 'v' \(G/p in .*nan.tdms\): 4 non-finite samples.*first at t = 1.1 s"
    ):
        slapsig.read(path, cm)
    with pytest.raises(ChannelError, match=r"run of 2 non-finite samples at t = 1.1 s is longer than max_gap = 1"):
        slapsig.read(path, cm, nonfinite="interpolate", max_gap=1)
    rec = slapsig.read(path, cm, nonfinite="interpolate", max_gap=2)
    np.testing.assert_allclose(rec["v"].data, np.arange(100.0))
    np.testing.assert_allclose(rec["v"].read(9, 13), [9, 10, 11, 12])
    kept = slapsig.read(path, cm, nonfinite="keep")
    assert np.isnan(kept["v"].data[10])
    from slapsig.io import quality

    q = quality(kept["v"])
    assert q.n_nan == 4 and q.min == 0 and q.max == 99
    y = np.arange(10.0)
    y[0] = np.nan
    p2 = write_tdms(tmp_path / "edge.tdms", {"G": {"p": (y, {"wf_increment": 0.01})}})
    with pytest.raises(ChannelError, match="at the start"):
        slapsig.read(p2, cm, nonfinite="interpolate", max_gap=5)
    with pytest.raises(ChannelError, match="nonfinite='drop'"):
        slapsig.read(p2, cm, nonfinite="drop")


# -- the real files in ../shared/real/tdms -----------------------------------


@pytest.mark.real
def test_real_good_tdms_1():
    path = real_file("tdms", "good_tdms_1.tdms")
    rec = read_quietly(path)
    from nptdms import TdmsFile

    tf = TdmsFile.read(path)
    assert len(rec) == 8
    for ch in rec:
        assert ch.fs == 30.0 and ch.n == 18000 and ch.duration == pytest.approx(600.0)
        assert ch.role == "acceleration" and ch.unit == "m/s^2" and ch.side is None
        ref = tf["acceleration"][ch.name][:].astype(np.float64) * 9.80665
        np.testing.assert_allclose(ch.data, ref, rtol=1e-15)
    assert rec.meta.extra["file_properties"]["Author"] == "BB-C01-DAQ"


@pytest.mark.real
def test_real_good_tdms_2_mixed_rates():
    path = real_file("tdms", "good_tdms_2.tdms")
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        rec = slapsig.read(path)
    assert any("skipped: it holds 1 sample" in str(m.message) for m in w)
    acc = rec.pick(role="acceleration")
    assert len(acc) == 8 and {c.fs for c in acc} == {250.0} and {c.n for c in acc} == {15000}
    wind = rec["wind speed avg"]
    assert wind.fs == 1.0 and wind.n == 60
    rain = rec["precepitation rain"]
    assert rain.fs == pytest.approx(1 / 15) and rain.n == 4 and rain.unit == "mm"
    # role other keeps the stored unit; the file stores "°" mis-encoded (UTF-8 read as Latin-1: "Â°")
    assert rec["displacement max"].unit == "°"
    assert set(rec.meta.extra["skipped"]) == {"ambient/temperature air", "ambient/pressure", "ambient/humidity"}


@pytest.mark.real
def test_real_faulty_tdms():
    path = real_file("tdms", "faulty_tdms_01.tdms")
    with pytest.raises(FileFormatError, match=r"faulty_tdms_01.tdms: not a readable TDMS file.*TDSm"):
        slapsig.read(path)


@pytest.mark.real
def test_real_daqmx_raw_scaling():
    path = real_file("tdms", "raw1.tdms")
    rec = read_quietly(path, lazy=True)
    from nptdms import TdmsFile

    with TdmsFile.open(path) as tf:
        ch0 = tf["Layer Data"]["First  Channel"]
        raw = ch0.read_data(scaled=False)
        raw_codes = np.asarray(next(iter(raw.values())), dtype=np.float64)
        slope = ch0.properties["NI_Scale[1]_Linear_Slope"]
        icpt = ch0.properties["NI_Scale[1]_Linear_Y_Intercept"]
    assert len(rec) == 7
    c = rec["First  Channel"]
    assert c.fs == 50000.0 and c.n == 2000 and c.info.calibration.raw_unit == "Volts"
    np.testing.assert_allclose(c.data, raw_codes * slope + icpt, rtol=1e-12)
    assert np.abs(c.data).max() < 10.0  # a +-10 V DAQ range


@pytest.mark.real
def test_real_digital_input():
    path = real_file("tdms", "Digital_Input.tdms")
    rec = read_quietly(path)
    assert len(rec) == 3
    full = [c for c in rec if c.fs == 2000.0]
    assert len(full) == 1 and full[0].n == 20000 and full[0].duration == pytest.approx(10.0)
    assert set(np.unique(full[0].data)) == {0.0, 1.0}
    assert sorted(c.fs for c in rec) == [0.8, 40.0, 2000.0]
