"""Guards: what the detector reaches on the shared detection cases
(../shared/cases: synthetic recordings by a generator outside this
repository, with ground truth), so that it cannot slip back.

The cases are found through ``SLAPSIG_CASES`` or ``../shared/cases`` beside
the checkout (or one level further up, for a worktree inside a folder of
checkouts); without them the tests are skipped with that reason.  The
thresholds are the measured values less a margin; issue 9's targets (recall
and precision 0.95, median onset error 0.5 deg) are not reached, see the
module notes of slapsig.events.detection for the gap and its cause.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _cases_dir() -> Path | None:
    env = os.environ.get("SLAPSIG_CASES")
    cands = [Path(env)] if env else []
    cands += [ROOT.parent / "shared" / "cases", ROOT.parent.parent / "shared" / "cases"]
    for c in cands:
        if (c / "dense3000" / "truth.json").is_file():
            return c
    return None


CASES = _cases_dir()
pytestmark = pytest.mark.skipif(
    CASES is None, reason="shared detection cases not found (set SLAPSIG_CASES or put them in ../shared/cases)"
)

#: per case: recall (events >= 12 dB), precision, median |onset error| (deg), side agreement,
#: valve-label agreement, as measured (recall / precision / median / side / label):
#: dense3000 0.66 / 0.77 / 0.59 / 1.0 / 1.0; knock4000 0.08 / 0.06 / 0.08 / 1.0 / 1.0;
#: gap2500 0.66 / 0.66 / 0.74 / 1.0 / 1.0
GUARDS = {
    "dense3000": dict(recall=0.60, precision=0.70, median=0.8, side=0.95, label=0.95),
    "knock4000": dict(recall=0.05, precision=0.03, median=1.5, side=None, label=None),
    "gap2500": dict(recall=0.60, precision=0.60, median=0.9, side=0.95, label=0.95),
}


@pytest.fixture(scope="module")
def scores():
    import slapsig
    from model.spec import load_engine
    from slapsig.crank.angle import crank_angle
    from slapsig.events import detect
    from slapsig.validate.match import match_events
    from slapsig.validate.reference import read_events

    out = {}
    for case in GUARDS:
        d = CASES / case
        rec = slapsig.read(d / "recording.tdms", d / "channels.toml")
        spec = load_engine(rec.meta.engine)
        ca = crank_angle(rec, spec=spec)
        res = detect(rec, ca, spec=spec, on_step=lambda: None)
        out[case] = match_events(res.events, read_events(d / "truth.json"), min_snr_db=12.0).metrics
    return out


@pytest.mark.parametrize("case", list(GUARDS))
def test_shared_case_does_not_slip_back(scores, case):
    k, g = scores[case], GUARDS[case]
    print(
        f"\n{case}: recall {k['recall']:.3f} precision {k['precision']:.3f} median {k['error_deg_median']:.2f} deg "
        f"side {k['side_agreement']} label {k['label_agreement']}"
    )
    assert k["recall"] >= g["recall"] and k["precision"] >= g["precision"]
    assert k["error_deg_median"] <= g["median"]
    if g["side"] is not None:
        assert k["side_agreement"] >= g["side"]
    if g["label"] is not None:
        assert k["label_agreement"] >= g["label"]
