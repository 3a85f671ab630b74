import numpy as np
import pandas as pd
import pytest
from io_helpers import read_quietly

import slapsig
from slapsig.errors import ChannelMapError, FileFormatError
from slapsig.io.delimited import read_delimited, sniff


def test_header_units_decimal_comma_semicolon(tmp_path):
    p = tmp_path / "a.csv"
    p.write_text(
        "# SYNTHETIC export\ntime [ms];acc_ts [g];mic (Pa);p_cyl [bar]\n"
        "0,0;1,5;0,1;1\n0,5;2,5;0,2;2\n1,0;3,5;0,3;3\n1,5;4,5;0,4;4\n",
        encoding="utf-8",
    )
    lay = sniff(p)
    assert (lay.delimiter, lay.decimal) == (";", ",")
    rec = read_quietly(p)
    acc = rec["acc_ts"]
    assert acc.fs == 2000.0 and acc.t0 == 0.0  # 0.5 ms steps
    np.testing.assert_allclose(acc.data, np.array([1.5, 2.5, 3.5, 4.5]) * 9.80665)
    assert (acc.role, acc.side) == ("acceleration", "TS")
    assert rec["mic"].role == "sound_pressure"
    np.testing.assert_allclose(rec["p_cyl"].data, [1e5, 2e5, 3e5, 4e5])
    assert rec.meta.extra["file_properties"]["comments"] == ["# SYNTHETIC export"]


def test_units_row_and_tab(tmp_path):
    p = tmp_path / "b.tsv"
    p.write_text("t\tacc_ats\tforce\ns\tm/s²\tkN\n0.1\t1\t2\n0.2\t2\t3\n0.3\t3\t4\n")
    rec = read_quietly(p)
    assert rec["acc_ats"].fs == 10.0 and rec["acc_ats"].t0 == pytest.approx(0.1)
    np.testing.assert_allclose(rec["force"].data, [2e3, 3e3, 4e3])
    assert rec["force"].role == "force"


def test_headerless_columns_by_number(tmp_path):
    p = tmp_path / "c.csv"
    x = np.linspace(0, 1, 50)
    np.savetxt(p, np.column_stack([x * 0.01, 2 * x, 3 * x]), delimiter=",", fmt="%.10g")
    cm = {
        "recording": {"time": 1},
        "channels": {
            "acc_ts": {
                "source": 3,
                "role": "acceleration",
                "side": "TS",
                "sensitivity": 100,
                "sensitivity_unit": "mV/(m/s^2)",
            }
        },
    }
    rec = slapsig.read(p, cm)
    assert rec.names == ["acc_ts"]
    a = rec["acc_ts"]
    assert a.fs == pytest.approx(4900.0) and a.info.source == "3"
    np.testing.assert_allclose(a.data, 3 * x / 0.1)
    # with a sample rate instead of a time column; column 1 is then a channel too
    cm2 = {
        "recording": {"sample_rate_hz": 1000},
        "channels": {"a": {"source": 1, "role": "other"}, "b": {"source": 2, "role": "other"}},
    }
    rec2 = slapsig.read(p, cm2)
    assert rec2["a"].fs == 1000.0
    np.testing.assert_allclose(rec2["b"].data, 2 * x)
    with pytest.raises(FileFormatError, match=r"c.csv: no time column found.*\[recording\] time"):
        slapsig.read(p)
    rec3 = read_quietly(p, sample_rate_hz=500.0)
    assert rec3.names == ["col1", "col2", "col3"]
    with pytest.raises(ChannelMapError, match=r"source = 7 is not a channel of .*c.csv; available: '1', '2', '3'"):
        slapsig.read(p, {"recording": {"sample_rate_hz": 10}, "channels": {"a": {"source": 7, "role": "other"}}})


def test_whitespace_and_trailing_delimiter(tmp_path):
    p = tmp_path / "w.txt"
    p.write_text("time acc_ts\n0.0 1.0\n0.1 2.0\n0.2 3.0\n")
    rec = read_quietly(p)
    assert rec["acc_ts"].fs == 10.0
    q = tmp_path / "trail.csv"
    q.write_text("time,a,\n0,1,\n1,2,\n2,3,\n")
    rec = read_quietly(q)
    assert rec.names == ["a"]


@pytest.mark.parametrize(
    "content, match",
    [
        ("time,a\n", r"no numeric rows"),
        ("# only a comment\n", r"no rows of data \(only comments\)"),
        ("time,a\nx,y\nz,w\n", r"no numeric rows in column 'time'"),
        ("time,a\n0,1\n1,oops\n2,3\n", r"row 3, column 'a': 'oops' is not a number"),
        ("time,a\n0,1\n2,2\n1,3\n", r"time column 'time': time is not increasing at sample 3 \(2 s then 1 s\)"),
        (
            "time,a\n0,1\n1,2\n2,3\n5,4\n6,5\n",
            r"time column 'time': sampling is not uniform: 3 s from sample 3 \(2 s\) to 4 \(5 s\), the typical "
            r"interval is 1 s \(1 Hz\); resample it, or give sample_rate_hz",
        ),
        ("time,a\n0,1\nnan,2\n2,3\n", r"time column 'time': time stamp 2 is nan; times must be finite"),
        ("time,a\n0,1\n0,2\n", r"not increasing at sample 2"),
        ("time,a\n0,1\n", r"needs at least two time stamps"),
        ("x [kg],a\n0,1\n1,2\n", r"no time column found"),
    ],
)
def test_bad_csv(tmp_path, content, match):
    p = tmp_path / "bad.csv"
    p.write_text(content)
    with pytest.raises(FileFormatError, match=match) as ei:
        read_quietly(p)
    msg = str(ei.value)
    assert str(p) in msg and "\n" not in msg and "np." not in msg  # plain numbers, one line


def test_time_column_with_wrong_unit(tmp_path):
    p = tmp_path / "t.csv"
    p.write_text("time [V],a\n0,1\n1,2\n")
    with pytest.raises(FileFormatError, match=r"time column 'time' is in 'V', not a unit of time"):
        read_quietly(p)


def test_empty_and_binary(tmp_path):
    e = tmp_path / "e.csv"
    e.write_bytes(b"")
    with pytest.raises(FileFormatError, match=r"e.csv is empty"):
        slapsig.read(e)
    b = tmp_path / "b.csv"
    b.write_bytes(b"\x00\x01\x02garbage" * 10)
    with pytest.raises(FileFormatError, match=r"b.csv: binary content"):
        slapsig.read(b)


def test_nan_cells_follow_nonfinite_policy(tmp_path):
    p = tmp_path / "n.csv"
    p.write_text("time,a\n0,1\n1,\n2,3\n3,4\n")
    with pytest.raises(Exception, match=r"channel 'a'.*1 non-finite sample.*t = 1 s"):
        read_quietly(p)
    rec = read_quietly(p, nonfinite="interpolate", max_gap=1)
    np.testing.assert_allclose(rec["a"].data, [1, 2, 3, 4])


def test_large_file_matches_pandas(tmp_path):
    n = 50_000
    rng = np.random.default_rng(0)
    df = pd.DataFrame(
        {"time [s]": np.arange(n) / 51200, "acc_ts [m/s^2]": rng.normal(size=n), "acc_ats [m/s^2]": rng.normal(size=n)}
    )
    p = tmp_path / "big.csv"
    df.to_csv(p, index=False, float_format="%.17g")
    raw = read_delimited(p, usecols=["acc_ats"])
    assert [c.source for c in raw] == ["acc_ats"]  # only the wanted column (and time) is parsed
    assert raw[0].fs == 51200.0
    np.testing.assert_array_equal(raw[0].data.read(0, n), df["acc_ats [m/s^2]"].to_numpy())


def test_unit_suffixes_in_column_names(tmp_path):
    import warnings

    t = np.arange(200) / 1000.0
    df = pd.DataFrame(
        {
            "t_ms": t * 1e3,
            "force_N": np.sin(t),
            "accel_ms2": np.cos(t),
            "p_bar": 1.0 + t,
            "mic_Pa": t,
            "vel_mm_s": t,
            "acc_ts": t,  # thrust side, not a unit
        }
    )
    p = tmp_path / "u.csv"
    df.to_csv(p, index=False)
    raw = read_delimited(p)
    assert raw.properties["time_column"] == "t_ms"  # a time column in ms
    assert raw[0].fs == pytest.approx(1000.0)
    units = {c.source: c.unit for c in raw}
    assert units == {
        "force_N": "N",
        "accel_ms2": "m/s^2",
        "p_bar": "bar",
        "mic_Pa": "Pa",
        "vel_mm_s": "mm/s",
        "acc_ts": "",
    }
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        rec = slapsig.read(p)
    roles = {c.name: (c.role, c.unit) for c in rec}
    assert roles["force_N"] == ("force", "N") and roles["accel_ms2"] == ("acceleration", "m/s^2")
    assert roles["p_bar"] == ("cylinder_pressure", "Pa") and roles["mic_Pa"] == ("sound_pressure", "Pa")
    np.testing.assert_allclose(rec["p_bar"].data, (1.0 + t) * 1e5)
    np.testing.assert_allclose(rec["vel_mm_s"].data, t * 1e-3)
    # a column without a unit: the guess says how to give one
    hint = next(str(m.message) for m in w if "'acc_ts'" in str(m.message))
    assert "kept as role other" in hint and "'acc_ts [unit]', or a suffix such as acc_ts_ms2" in hint
    # a channel map names the column as written
    rec = slapsig.read(p, {"channels": {"f": {"source": "force_N", "role": "force"}}})
    np.testing.assert_allclose(rec["f"].data, np.sin(t))
