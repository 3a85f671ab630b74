"""Guards: what the detector reaches on generated cases of issue 9's matrix,
by the independent generator (slapsig.synthetic, written from the physics
by another developer) and by tests/synth_engine.py, so that it cannot slip
back.  Thresholds are the measured values less a margin; issue 9's targets
are not reached (module notes of slapsig.events.detection: the gap and its
cause)."""

from __future__ import annotations

import numpy as np
import pytest
from synth_engine import busy_engine, random_plan

from model.spec import load_engine
from slapsig.crank.angle import crank_angle
from slapsig.events import detect
from slapsig.events.schema import to_events_table
from slapsig.validate.match import match_events

SPEC = load_engine("honda-crf450r")

#: cases of slapsig.synthetic.case_matrix(12, seed=7, cycles=10) with a median SNR of 10 dB or more
MATRIX_CASES = (2, 4, 8, 10)


@pytest.fixture(scope="module")
def matrix_scores(tmp_path_factory):
    import slapsig
    from slapsig.synthetic import case_matrix, generate, write_case
    from slapsig.validate.reference import read_events

    specs = list(case_matrix(12, seed=7, cycles=10))
    out = {}
    for i in MATRIX_CASES:
        name, sp = specs[i]
        d = tmp_path_factory.mktemp(f"case{i}")
        write_case(generate(sp), d)
        rec = slapsig.read(d / "recording.tdms", d / "channels.toml")
        ca = crank_angle(rec, spec=SPEC)
        res = detect(rec, ca, spec=SPEC, on_step=lambda: None)
        out[name] = match_events(res.events, read_events(d / "truth.json"), min_snr_db=12.0).metrics
    return out


def test_independent_generator_matrix_does_not_slip_back(matrix_scores):
    for name, k in matrix_scores.items():
        print(f"\n{name}: recall {k['recall']:.3f} precision {k['precision']:.3f} median {k['error_deg_median']:.2f}")
    r = np.mean([k["recall"] for k in matrix_scores.values()])
    p = np.mean([k["precision"] for k in matrix_scores.values()])
    med = np.median([k["error_deg_median"] for k in matrix_scores.values()])
    side = np.mean([k["side_agreement"] for k in matrix_scores.values()])
    # measured: recall 0.65, precision 0.76, median of the medians 1.1 deg, side 0.87
    assert r >= 0.6 and p >= 0.7 and med <= 1.6 and side >= 0.8


def test_own_generator_does_not_slip_back():
    rs, ps = [], []
    for seed in (1, 2, 3, 8):
        plan = random_plan(seed, n_cycles=10)
        rec, truth, _ = busy_engine(plan)
        res = detect(rec, crank_angle(rec), spec=SPEC, on_step=lambda: None)
        k = match_events(res.events, to_events_table(truth, "reference"), min_snr_db=12.0).metrics
        rs.append(k["recall"])
        ps.append(k["precision"])
    print(f"\nown generator: recall {np.round(rs, 2)} precision {np.round(ps, 2)}")
    # measured: mean recall 0.54, mean precision 0.62 (seed 1, 11 dB at 3800 rpm: none)
    assert np.mean(rs) >= 0.45 and np.mean(ps) >= 0.55
