"""benchmarks/bench_detect.py: its matcher-based scores are consistent, and
its peer detectors find the events of an easy generated case."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from slapsig.synthetic import EngineSignalSpec, generate, write_case

pytest.importorskip("obspy", reason="the benchmark's peers are ObsPy's STA/LTA triggers (pip install obspy)")

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_detect.py"
_spec = importlib.util.spec_from_file_location("bench_detect", _PATH)
bench = importlib.util.module_from_spec(_spec)
sys.modules.setdefault("bench_detect", bench)  # dataclasses look their module up while it loads
_spec.loader.exec_module(bench)


@pytest.fixture(scope="module")
def easy(tmp_path_factory):
    """Four slaps and two valve closures per cycle, far apart, well damped, 25 dB, no tones."""
    spec = EngineSignalSpec(
        duration_s=0.5,
        rpm=2000.0,
        seed=3,
        n_slaps=4,
        valves=("EVC", "IVC"),
        min_gap_s=8e-3,
        damping=(0.05, 0.06),
        snr_db=25.0,
        class_spread_db=4.0,
        tones=(),
        combustion_noise=0.0,
    )
    paths = write_case(generate(spec), tmp_path_factory.mktemp("bench") / "easy")
    case = bench.Case("easy", paths["recording"], paths["channels"], paths["truth"], "generated")
    return bench.prepare(case)


def test_truth_as_detections_scores_one_and_shifted_scores_zero(easy):
    truth = easy.truth
    s = bench.score(truth.copy(), truth)
    assert s["headline"] == {"recall": 1.0, "precision": 1.0, "f1": 1.0}
    assert s["bins"]["all"]["median_err_deg"] == 0.0
    assert sum(s["bins"][b]["n"] for b, _, _ in bench.BINS) == len(truth) == s["bins"]["all"]["n"]
    shifted = truth.assign(crank_deg_unwrapped=truth["crank_deg_unwrapped"] + 4.0)
    s4 = bench.score(shifted, truth)
    assert s4["headline"]["recall"] == 0.0 and s4["headline"]["precision"] == 0.0
    assert all(s4["bins"][b]["tp"] == 0 for b in s4["bins"])
    near = truth.assign(crank_deg_unwrapped=truth["crank_deg_unwrapped"] + 2.0)
    s2 = bench.score(near, truth)
    assert s2["headline"]["recall"] == 1.0 and s2["bins"]["all"]["median_err_deg"] == pytest.approx(2.0)
    # half the truth found: recall 1/2, precision 1
    half = truth.iloc[::2]
    sh = bench.score(half, truth)
    assert sh["bins"]["all"]["recall"] == pytest.approx(len(half) / len(truth)) and sh["headline"]["precision"] == 1.0


def test_fuse_takes_the_first_side_within_the_coincidence_window():
    ev = bench.fuse([(0.0102, "ATS"), (0.0100, "TS"), (0.0130, "ATS"), (0.01302, "TS")])
    assert list(ev["side"]) == ["TS", "ATS"]
    np.testing.assert_allclose(ev["time_s"], [0.0100, 0.0130])
    assert len(bench.fuse([])) == 0


@pytest.mark.parametrize("detector", ["classic-stalta", "recursive-stalta", "ar-envelope"])
def test_peers_find_the_events_of_an_easy_case(easy, detector):
    settings = bench.settings_grid(detector, quick=True)
    best = max((bench.score(bench.peer_detect(easy, detector, st), easy.truth) for st in settings),
               key=lambda s: s["headline"]["recall"])  # fmt: skip
    det = bench.peer_detect(easy, detector, settings[0])
    assert set(det["side"]) <= {"TS", "ATS"} and det["crank_deg"].between(0, 720).all()
    assert (det["source"] == "detected").all()
    assert best["headline"]["recall"] >= 0.7  # onsets within 3 deg (0.25 ms at 2000 rpm)
    assert 0.0 < best["headline"]["precision"] <= 1.0


def test_cases_are_found_and_bad_folders_refused(easy, tmp_path):
    found = bench.find_cases([easy.case.recording.parent.parent])
    assert [c.name for c in found] == ["easy"]
    with pytest.raises(SystemExit, match="does not exist"):
        bench.find_cases([tmp_path / "nowhere"])
    with pytest.raises(SystemExit, match="no case"):
        bench.find_cases([tmp_path])
