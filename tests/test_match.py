"""The one-to-one event matcher (slapsig.validate.match) and `slapsig score`."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pandas as pd
import pytest

from slapsig.cli import main
from slapsig.errors import SignalError
from slapsig.events.schema import SCHEMA_COLUMNS, stroke_of, to_events_table
from slapsig.validate import match_events, read_events


def _ev(angles, sides=None, **cols):
    a = np.asarray(angles, dtype=float)
    d = {"cycle": np.floor(a / 720).astype(int), "crank_deg": np.mod(a, 720.0)}
    if sides is not None:
        d["side"] = sides
    d.update(cols)
    return pd.DataFrame(d)


def test_optimal_not_greedy():
    # nearest-first pairs 11.9-11.0 (0.9 deg) and leaves 10.0 and 13.3 unmatched; the optimum pairs both
    a, b = _ev([10.0, 11.9]), _ev([11.0, 13.3])
    r = match_events(a, b, tolerance_deg=1.5)
    assert r.metrics["tp"] == 2 and r.metrics["fp"] == 0 and r.metrics["fn"] == 0
    assert sorted(zip(r.pairs.index_a, r.pairs.index_b, strict=True)) == [(0, 0), (1, 1)]
    np.testing.assert_allclose(sorted(r.pairs.error_deg), [-1.4, -1.0])


def test_pairs_across_the_cycle_boundary():
    r = match_events(_ev([719.5]), _ev([720.5]), tolerance_deg=3)
    assert r.metrics["tp"] == 1 and r.pairs.error_deg.iloc[0] == pytest.approx(-1.0)
    assert r.pairs.cycle.iloc[0] == 1 and r.pairs.crank_deg_a.iloc[0] == pytest.approx(719.5)


def _brute(a, b, tol):
    """Most pairs, then the smallest total error, by trying every assignment."""
    best = (0, 0.0)
    n, m = len(a), len(b)
    for k in range(min(n, m), 0, -1):
        for ia in itertools.combinations(range(n), k):
            for ib in itertools.permutations(range(m), k):
                d = [abs(a[i] - b[j]) for i, j in zip(ia, ib, strict=True)]
                if max(d) <= tol and (k > best[0] or (k == best[0] and sum(d) < best[1] - 1e-12)):
                    best = (k, sum(d))
        if best[0] == k:
            return best
    return best


@pytest.mark.parametrize("seed", range(25))
def test_equals_exhaustive_search(seed):
    rng = np.random.default_rng(seed)
    a = np.sort(rng.uniform(0, 20, rng.integers(0, 6)))
    b = np.sort(rng.uniform(0, 20, rng.integers(0, 6)))
    r = match_events(_ev(a), _ev(b), tolerance_deg=2.0)
    k, total = _brute(list(a), list(b), 2.0)
    assert r.metrics["tp"] == k
    assert np.abs(r.pairs.error_deg).sum() == pytest.approx(total, abs=1e-9)


def test_metrics_sides_labels_strokes_and_ms():
    # reference: 4 slaps at 10 (TS), 200 (ATS), 400 (TS), 600 (ATS) and one valve at 125 (both)
    ref = _ev(
        [10, 125, 200, 400, 600],
        ["TS", "both", "ATS", "TS", "ATS"],
        kind=["slap", "valve", "slap", "slap", "slap"],
        snr_db=[20, 20, 5, 20, 20],
        time_s=np.array([10, 125, 200, 400, 600]) / 21000.0,  # 3500 rpm: 21000 deg/s
    )
    # detected: 10.5 (TS), 124 (valve label), 201 (TS: wrong side), 480 (false), none near 400 or 600
    det = _ev(
        [10.5, 124, 201, 480],
        ["TS", "", "TS", "ATS"],
        label=["slap", "valve-coincident", "slap", "slap"],
        time_s=np.array([10.5, 124, 201, 480]) / 21000.0,
    )
    m = match_events(det, ref, tolerance_deg=3).metrics
    assert (m["tp"], m["fp"], m["fn"]) == (3, 1, 2)
    assert m["precision"] == pytest.approx(3 / 4) and m["recall"] == pytest.approx(3 / 5)
    assert m["f1"] == pytest.approx(2 * 0.75 * 0.6 / 1.35)
    assert m["error_deg_mean"] == pytest.approx((0.5 + 1 + 1) / 3) and m["error_deg_max"] == pytest.approx(1.0)
    assert m["error_ms_max"] == pytest.approx(1e3 / 21000.0)
    assert m["side_agreement"] == pytest.approx(1 / 2)  # 10.5 TS=TS; 201 TS vs ATS; the valve's "both" not counted
    assert m["label_agreement"] == pytest.approx(1.0)
    assert m["per_stroke"]["power"] == {"n": 2, "matched": 2, "recall": 1.0}
    assert m["per_stroke"]["intake"]["recall"] == 0.0
    # side-aware: 201 TS may not pair with 200 ATS
    ms = match_events(det, ref, tolerance_deg=3, by_side=True).metrics
    assert (ms["tp"], ms["fp"], ms["fn"]) == (2, 2, 3)
    # recall over the strong reference events only; precision still counts the weak one's match
    mw = match_events(det, ref, tolerance_deg=3, min_snr_db=12).metrics
    assert mw["recall"] == pytest.approx(2 / 4) and mw["precision"] == pytest.approx(3 / 4)


def test_empty_tables_and_bad_input():
    r = match_events(_ev([]), _ev([5.0]))
    assert (r.metrics["tp"], r.metrics["fn"], r.metrics["recall"], r.metrics["precision"]) == (0, 1, 0.0, None)
    with pytest.raises(SignalError, match="tolerance"):
        match_events(_ev([1.0]), _ev([1.0]), tolerance_deg=0)
    with pytest.raises(SignalError, match="cycle and crank_deg"):
        match_events(pd.DataFrame({"time_s": [1.0]}), _ev([1.0]))
    with pytest.raises(SignalError, match="snr_db"):
        match_events(_ev([1.0]), _ev([1.0]), min_snr_db=3)


def test_schema_wraps_unwrapped_angles_without_changing_the_input():
    raw = pd.DataFrame({"crank_deg": [364.5, 1450.0], "side": ["TS", None], "extra": [1, 2]})
    ev = to_events_table(raw, "detected")
    assert list(ev.columns[: len(SCHEMA_COLUMNS)]) == list(SCHEMA_COLUMNS) and "extra" in ev.columns
    np.testing.assert_allclose(ev.crank_deg, [364.5, 10.0])
    assert list(ev.cycle) == [0, 2] and list(ev.side) == ["TS", ""] and set(ev.source) == {"detected"}
    assert raw.crank_deg.tolist() == [364.5, 1450.0] and "cycle" not in raw
    assert list(stroke_of([0, 179.9, 180, 365, 719.9, 720])) == [
        "power",
        "power",
        "exhaust",
        "intake",
        "compression",
        "power",
    ]
    with pytest.raises(SignalError, match="source"):
        to_events_table(raw, "guessed")


def test_score_cli(tmp_path, capsys):
    truth = {
        "events": [
            {"cycle": 0, "crank_deg": 10.0, "time_s": 0.01, "side": "TS", "kind": "slap", "snr_db": 20},
            {"cycle": 1, "crank_deg": 365.0, "time_s": 0.05, "side": "both", "kind": "valve", "snr_db": 20},
        ]
    }
    (tmp_path / "truth.json").write_text(json.dumps(truth))
    _ev([11.0, 720 + 364.0, 800.0], ["TS", "", "ATS"]).to_csv(tmp_path / "events.csv", index=False)
    out = tmp_path / "s"
    assert main(["score", str(tmp_path / "events.csv"), str(tmp_path / "truth.json"), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "2 matched, 1 false, 0 missed within 3 deg CA" in printed and "recall 1.000" in printed
    s = json.loads((out / "score.json").read_text())
    assert s["metrics"]["tp"] == 2 and s["metrics"]["precision"] == pytest.approx(2 / 3)
    assert len(pd.read_csv(out / "matches.csv")) == 2
    ref = read_events(tmp_path / "truth.json")
    assert list(ref.label) == ["slap", "valve-coincident"] and list(ref.source) == ["reference"] * 2
    # bad input: one line, exit 2, nothing written
    assert main(["score", str(tmp_path / "nope.csv"), str(tmp_path / "truth.json"), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and not (tmp_path / "x").exists()
