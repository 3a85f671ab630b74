"""Property-based fuzzing of the readers: valid files of every format (TDMS,
CSV, WAV, MDF4, UFF), mutated byte by byte, truncated, zeroed, spliced.

Whatever comes in, ``slapsig.read`` (and reading every channel's samples and
their quality) either works or raises a :class:`~slapsig.errors.SlapsigError`;
no other exception and no warning that is not slapsig's own comes out.  On
the command line, ``slapsig info`` exits 0, or 2 with one ``error: ...``
line.

A few examples per format run by default (seconds); ``pytest -m fuzz`` runs
hundreds (minutes).
"""

from __future__ import annotations

import contextlib
import functools
import gc
import io
import os
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from io_helpers import write_tdms

import slapsig
from slapsig.cli import main
from slapsig.errors import SlapsigError, SlapsigWarning
from slapsig.io import quality

FAST = settings(max_examples=12, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
LONG = settings(max_examples=300, deadline=None, suppress_health_check=list(HealthCheck))


# ------------------------------------------------------------------ seed files
def _tdms(d: Path) -> Path:
    t = np.arange(400)
    return write_tdms(
        d / "seed.tdms",
        {
            "Block": {
                "Accel TS": (np.sin(t / 7.0), {"wf_increment": 1e-4, "unit_string": "m/s^2"}),
                "Scaled": (
                    t.astype(np.int16),
                    {
                        "wf_increment": 1e-4,
                        "NI_Number_Of_Scales": 1,
                        "NI_Scale[0]_Scale_Type": "Linear",
                        "NI_Scale[0]_Linear_Slope": 2.0,
                        "NI_Scale[0]_Linear_Y_Intercept": 0.5,
                        "unit_string": "V",
                        "NI_ChannelName": "Scaled",
                    },
                ),
            },
            "Cylinder": {
                "Pcyl": (1e5 + t * 10.0, {"wf_increment": 1e-4, "unit_string": "bar", "wf_start_offset": 0.0})
            },
        },
        file_props={"name": "seed", "speed_rpm": 3000.0},
        segments=2,
    )


def _csv(d: Path) -> Path:
    t = np.arange(300) / 1000.0
    lines = ["# seed export", "time [s],acc_ts [m/s^2],force_N,p_bar"]
    lines += [f"{a:.4f},{np.sin(a * 50):.5f},{np.cos(a * 30):.5f},{1 + a:.4f}" for a in t]
    p = d / "seed.csv"
    p.write_text("\n".join(lines) + "\n")
    return p


def _wav(d: Path) -> Path:
    from scipy.io import wavfile

    p = d / "seed.wav"
    x = (np.sin(np.arange(2000)[:, None] / np.array([[9.0, 13.0]])) * 20000).astype(np.int16)
    wavfile.write(p, 48000, x)
    return p


def _mdf(d: Path) -> Path:
    asammdf = pytest.importorskip("asammdf", reason="asammdf (extra slapsig[mdf]) is not installed")
    m = asammdf.MDF(version="4.10")
    t = np.arange(200) / 1000.0
    m.append([asammdf.Signal(np.sin(t), t, name="acc_ts", unit="g"), asammdf.Signal(t, t, name="n", unit="rpm")])
    m.append([asammdf.Signal(np.cos(t[::10]), t[::10], name="slow", unit="V")])
    p = d / "seed.mf4"
    m.save(p, overwrite=True)
    m.close()
    return p


def _uff(d: Path) -> Path:
    pyuff = pytest.importorskip("pyuff", reason="pyuff (extra slapsig[uff]) is not installed")
    from test_io_uff import _record

    p = d / "seed.uff"
    u = pyuff.UFF(str(p))
    u.write_sets([_record("Accel TS", np.sin(np.arange(256) / 5.0), 1 / 2048.0)], mode="overwrite")
    return p


SEEDS = {"tdms": _tdms, "csv": _csv, "wav": _wav, "mf4": _mdf, "uff": _uff}


@functools.cache
def _seed(fmt: str) -> tuple[bytes, str]:
    d = Path(tempfile.mkdtemp(prefix="slapsig-fuzz-seed-"))
    p = SEEDS[fmt](d)
    slapsig.read(p) if fmt != "wav" else None  # the seed itself is valid
    return p.read_bytes(), p.suffix


# ------------------------------------------------------------------ mutations
_where = st.floats(0.0, 1.0, exclude_max=True)
MUTATION = st.one_of(
    st.tuples(st.just("flip"), st.lists(st.tuples(_where, st.integers(0, 255)), min_size=1, max_size=8)),
    st.tuples(st.just("truncate"), _where),
    st.tuples(st.just("insert"), _where, st.binary(min_size=1, max_size=24)),
    st.tuples(st.just("zero"), _where, st.integers(1, 2048)),
    st.tuples(st.just("splice"), _where, _where, st.integers(1, 512)),
)


def mutate(data: bytes, mutations: list) -> bytes:
    b = bytearray(data)
    for m in mutations:
        kind = m[0]
        if not b:
            break
        if kind == "flip":
            for where, value in m[1]:
                b[int(where * len(b))] = value
        elif kind == "truncate":
            b = b[: int(m[1] * len(b))]
        elif kind == "insert":
            i = int(m[1] * len(b))
            b[i:i] = m[2]
        elif kind == "zero":
            i = int(m[1] * len(b))
            b[i : i + m[2]] = bytes(len(b[i : i + m[2]]))
        else:  # splice: a copy of one part written over another (a duplicated block)
            i, j, n = int(m[1] * len(b)), int(m[2] * len(b)), m[3]
            part = b[i : i + n]
            b[j : j + len(part)] = part
    return bytes(b)


MUTATIONS = st.lists(MUTATION, min_size=1, max_size=3)


def _read_everything(path: Path) -> None:
    """Read the file, every channel's samples and their quality: only SlapsigError may come out."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            rec = slapsig.read(path, nonfinite="keep")
            for c in rec:
                c.read(0, min(c.n, 1 << 16))
                quality(c)
            _ = rec.duration
        except SlapsigError:
            pass
    # ResourceWarning (asammdf's temporary files of a file it gave up on, collected at random) is hidden
    # by Python's default filters: not something a user sees
    foreign = [w for w in caught if not issubclass(w.category, (SlapsigWarning, ResourceWarning))]
    assert not foreign, f"{foreign[0].category.__name__}: {foreign[0].message}"


def _check_file(fmt: str, mutations: list) -> None:
    data, suffix = _seed(fmt)
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / f"mutated{suffix}"
        p.write_bytes(mutate(data, mutations))
        _read_everything(p)


def _check_cli(fmt: str, mutations: list) -> None:
    data, suffix = _seed(fmt)
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / f"mutated{suffix}"
        p.write_bytes(mutate(data, mutations))
        err, out = io.StringIO(), io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            code = main(["info", str(p), "--no-progress", "--rpm", "3000"])
            gc.collect()  # what a half-made reader object prints when collected counts as output too
        lines = err.getvalue().strip().splitlines()
        assert code in (0, 2), (code, err.getvalue())
        if code == 2:
            assert len(lines) == 1 and lines[0].startswith("error: "), err.getvalue()


# ------------------------------------------------------------------ tests
@pytest.mark.parametrize("fmt", list(SEEDS))
@FAST
@given(mutations=MUTATIONS)
def test_mutated_files_give_only_slapsig_errors(fmt, mutations):
    _check_file(fmt, mutations)


@pytest.mark.parametrize("fmt", ["tdms", "csv", "mf4"])
@settings(FAST, max_examples=5)
@given(mutations=MUTATIONS)
def test_mutated_files_on_the_command_line_exit_2_with_one_line(fmt, mutations):
    _check_cli(fmt, mutations)


@pytest.mark.fuzz
@pytest.mark.parametrize("fmt", list(SEEDS))
@LONG
@given(mutations=MUTATIONS)
def test_fuzz_mutated_files(fmt, mutations):
    _check_file(fmt, mutations)


@pytest.mark.fuzz
@pytest.mark.parametrize("fmt", list(SEEDS))
@settings(LONG, max_examples=60)
@given(mutations=MUTATIONS)
def test_fuzz_mutated_files_on_the_command_line(fmt, mutations):
    _check_cli(fmt, mutations)


def test_mutate_is_what_it_says():
    data = bytes(range(100))
    assert mutate(data, [("truncate", 0.5)]) == data[:50]
    assert mutate(data, [("flip", [(0.0, 255)])])[0] == 255
    assert mutate(data, [("zero", 0.1, 5)])[10:15] == bytes(5)
    assert mutate(data, [("insert", 0.0, b"ab")])[:2] == b"ab"
    assert mutate(data, [("splice", 0.0, 0.5, 3)])[50:53] == data[:3]
    assert os.path.basename(_seed("csv")[1]) == ".csv"
